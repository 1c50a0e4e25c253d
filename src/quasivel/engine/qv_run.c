/* qv_run.c: one closed-loop run of the compiled engine, in C (quasivel.engine.run_c).
 *
 * The C transcription of the numba single-run entry (quasivel.engine._kernel: _run_v, advance and the
 * blocks they call), the same operations in the same order on the same arrays: the plant (1)-(2) with a
 * current (Fossen 2011, eq. 10.1; _kernel_plant.py), the law (28)/(34) with the robust term of (37) and
 * the baselines (_kernel_law.py), the reference and current tables, the thrusters, the sensors
 * (_kernel_blocks.py, _kernel.py) and the guidance's outer loop (guidance/kernel.py), integrated by
 * classical RK4 with the law held over its control period. Every variant (H3, V3, E6, Q6) and every
 * feature is a branch taken at run time: one build serves every scenario.
 *
 * The argument structure qv_run_args and the offsets of the law array and of a log row are written
 * by run_c.py from quasivel.engine.layout (prepended to this text), and the thrust allocation is
 * qv_alloc.c's, through quasivel_allocate (prepended too, quasivel.model.allocation_c). Why C: gcc
 * builds this unit in about a second where numba took 17-27 s to compile the same loop on first use
 * (benchmarks/README.md, "The single run in C"); the numba entry stays the batch's engine.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

enum { QV_H3 = 0, QV_V3 = 1, QV_E6 = 2, QV_Q6 = 3 };
enum { QV_OK = 0, QV_NONFINITE = 1, QV_SINGULAR = 2, QV_BOUND = 3 };
enum { QV_LAW28 = 0, QV_PID = 1, QV_COMPUTED_TORQUE = 2, QV_SMC = 3 };
#define QV_BLOCK 1024       /* steps per block of the reference and current tables (_kernel_blocks.BLOCK) */
#define QV_NMAX 6
#define QV_MMAX 19          /* the longest state: 7 + 2 * 6 */
#define QV_KMAX 32          /* thrusters (allocation_c.K_MAX) */
#define QV_PI 3.14159265358979323846

/* Python's max(a, b), min(a, b) and min(max(v, lo), hi) of floats, NaN and signed zeros included */
static inline double qv_max(double a, double b) { return (a >= b || a != a) ? a : b; }
static inline double qv_min(double a, double b) { return (a <= b || a != a) ? a : b; }
static inline double qv_sat(double v, double lo, double hi) { return qv_min(qv_max(v, lo), hi); }

/* ------------------------------------------------------------------------------------------------ model terms */
/* out[:n] = C(nu) v (Fossen 2011, Thm. 3.2) for M; a scratch (= M nu); vert: the vertical plane */
static void coriolis_times(const double *M, const double *nu, const double *v, double *out, double *a, int n,
                           int vert)
{
    for (int i = 0; i < n; i++) {
        double acc = 0.0;
        for (int j = 0; j < n; j++)
            acc += M[i * n + j] * nu[j];
        a[i] = acc;
    }
    if (n == 6) {
        out[0] = v[4] * a[2] - v[5] * a[1];
        out[1] = v[5] * a[0] - v[3] * a[2];
        out[2] = v[3] * a[1] - v[4] * a[0];
        out[3] = v[1] * a[2] - v[2] * a[1] + v[4] * a[5] - v[5] * a[4];
        out[4] = v[2] * a[0] - v[0] * a[2] + v[5] * a[3] - v[3] * a[5];
        out[5] = v[0] * a[1] - v[1] * a[0] + v[3] * a[4] - v[4] * a[3];
    } else if (vert) {
        out[0] = a[1] * v[2];
        out[1] = -a[0] * v[2];
        out[2] = a[0] * v[1] - a[1] * v[0];
    } else {
        out[0] = -a[1] * v[2];
        out[1] = a[0] * v[2];
        out[2] = a[1] * v[0] - a[0] * v[1];
    }
}

/* out[:n] += D(nu) v, D[i, j] = D_lin[i, j] + D_quad[i, j] |nu_j| */
static void add_damping_times(const double *Dl, const double *Dq, const double *nu, const double *v, double *out,
                              int n)
{
    for (int i = 0; i < n; i++) {
        double acc = 0.0;
        for (int j = 0; j < n; j++)
            acc += (Dl[i * n + j] + Dq[i * n + j] * fabs(nu[j])) * v[j];
        out[i] += acc;
    }
}

/* out[i] += c |nu_k|^p v_j for each row [i, j, k, p, c] of terms */
static void add_damping_terms(const double *terms, long long rows, const double *nu, const double *v, double *out)
{
    for (long long r = 0; r < rows; r++) {
        const double *t = terms + 5 * r;
        int i = (int)t[0], j = (int)t[1], k = (int)t[2];
        double mag = fabs(nu[k]);
        if (t[3] == 2.0)
            mag = mag * mag;
        out[i] += t[4] * mag * v[j];
    }
}

/* out[:6] += g(eta) (Fossen 2011, eq. 4.6), h = [W, B, r_g, r_b] */
static void add_restoring(const double *h, double sphi, double cphi, double sth, double cth, double *out)
{
    double W = h[0], B = h[1], xg = h[2], yg = h[3], zg = h[4], xb = h[5], yb = h[6], zb = h[7];
    double WB = W - B;
    out[0] += WB * sth;
    out[1] += -WB * cth * sphi;
    out[2] += -WB * cth * cphi;
    out[3] += -(yg * W - yb * B) * cth * cphi + (zg * W - zb * B) * cth * sphi;
    out[4] += (zg * W - zb * B) * sth + (xg * W - xb * B) * cth * cphi;
    out[5] += -(xg * W - xb * B) * cth * sphi - (yg * W - yb * B) * sth;
}

/* out[:3] += g of the vertical plane: rows (u, w, q) of eq. 4.6 with phi = 0 */
static void add_restoring_vertical(const double *h, double sth, double cth, double *out)
{
    double W = h[0], B = h[1], WB = W - B;
    out[0] += WB * sth;
    out[1] += -WB * cth;
    out[2] += (h[4] * W - h[7] * B) * sth + (h[2] * W - h[5] * B) * cth;
}

/* out[:6] += g from the rotation matrix (Fossen 2011, eq. 4.5), k = the third row of R */
static void add_restoring_R(const double *h, const double *R, double *out)
{
    double W = h[0], B = h[1], k1 = R[6], k2 = R[7], k3 = R[8], WB = W - B;
    double ax = W * h[2] - B * h[5], ay = W * h[3] - B * h[6], az = W * h[4] - B * h[7];
    out[0] += -WB * k1;
    out[1] += -WB * k2;
    out[2] += -WB * k3;
    out[3] += -(ay * k3 - az * k2);
    out[4] += -(az * k1 - ax * k3);
    out[5] += -(ax * k2 - ay * k1);
}

/* R = Rzyx(phi, theta, psi) (Fossen 2011, eq. 2.18), row-major */
static void rotation_euler(double phi, double theta, double psi, double *R)
{
    double sphi = sin(phi), cphi = cos(phi), sth = sin(theta), cth = cos(theta), spsi = sin(psi), cpsi = cos(psi);
    R[0] = cpsi * cth;
    R[1] = -spsi * cphi + cpsi * sth * sphi;
    R[2] = spsi * sphi + cpsi * cphi * sth;
    R[3] = spsi * cth;
    R[4] = cpsi * cphi + sphi * sth * spsi;
    R[5] = -cpsi * sphi + sth * spsi * cphi;
    R[6] = -sth;
    R[7] = cth * sphi;
    R[8] = cth * cphi;
}

/* R = R(q) (Fossen 2011, eq. 2.72) of the unit quaternion q[0:4] (scalar first) */
static void rotation_quat(const double *q, double *R)
{
    double w = q[0], e1 = q[1], e2 = q[2], e3 = q[3];
    R[0] = 1.0 - 2.0 * (e2 * e2 + e3 * e3);
    R[1] = 2.0 * (e1 * e2 - e3 * w);
    R[2] = 2.0 * (e1 * e3 + e2 * w);
    R[3] = 2.0 * (e1 * e2 + e3 * w);
    R[4] = 1.0 - 2.0 * (e1 * e1 + e3 * e3);
    R[5] = 2.0 * (e2 * e3 - e1 * w);
    R[6] = 2.0 * (e1 * e3 - e2 * w);
    R[7] = 2.0 * (e2 * e3 + e1 * w);
    R[8] = 1.0 - 2.0 * (e1 * e1 + e2 * e2);
}

/* zyx Euler angles [phi, theta, psi] of R into out[0:3] */
static void euler_of_R(const double *R, double *out)
{
    out[0] = atan2(R[7], R[8]);
    out[1] = -asin(qv_sat(R[6], -1.0, 1.0));
    out[2] = atan2(R[3], R[0]);
}

/* nu_c and nu_c_dot (Fossen 2011, Sec. 10.3) of the NED current vc = [v_c (3), v_c_dot (3)] */
static void body_current(const double *vc, const double *R, int v, const double *nu, double *nuc, double *nucd,
                         int n)
{
    if (n == 6) {
        for (int i = 0; i < 3; i++) {
            double a = 0.0, b = 0.0;
            for (int j = 0; j < 3; j++) {
                a += R[3 * j + i] * vc[j];
                b += R[3 * j + i] * vc[3 + j];
            }
            nuc[i] = a;
            nucd[i] = b;
            nuc[3 + i] = 0.0;
            nucd[3 + i] = 0.0;
        }
        double p = nu[3], q = nu[4], r = nu[5], a1 = nuc[0], a2 = nuc[1], a3 = nuc[2];
        nucd[0] += -(q * a3 - r * a2);
        nucd[1] += -(r * a1 - p * a3);
        nucd[2] += -(p * a2 - q * a1);
    } else if (v == QV_V3) {
        double c = R[0], s = R[3], q = nu[2];
        nuc[0] = c * vc[0] - s * vc[2];
        nuc[1] = s * vc[0] + c * vc[2];
        nuc[2] = 0.0;
        nucd[0] = c * vc[3] - s * vc[5] - q * nuc[1];
        nucd[1] = s * vc[3] + c * vc[5] + q * nuc[0];
        nucd[2] = 0.0;
    } else {
        double c = R[0], s = R[3], r = nu[2];
        nuc[0] = c * vc[0] + s * vc[1];
        nuc[1] = -s * vc[0] + c * vc[1];
        nuc[2] = 0.0;
        nucd[0] = c * vc[3] + s * vc[4] + r * nuc[1];
        nucd[1] = -s * vc[3] + c * vc[4] - r * nuc[0];
        nucd[2] = 0.0;
    }
}

/* ------------------------------------------------------------------------------------------------ the plant */
/* dx = [eta_dot, nu_dot (1), z_dot (14)] with tau held; nud = nu_d at this stage; vc the current's row.
 * Returns QV_SINGULAR where |cos theta| < cos_min with Euler angles (dx then not written). */
static int derivatives_v(const qv_run_args *a, const double *x, const double *tau, const double *nud,
                         const double *vc, int current, double *dx, const double *cs, double cos_min, int discrete,
                         int v, int n, int ne)
{
    const double *nu = x + ne;
    double rhs[QV_NMAX], sc[QV_NMAX], R[9] = {0}, tmp[QV_NMAX];
    double sphi = 0, cphi = 0, sth = 0, cth = 0, spsi = 0, cpsi = 0;
    int status = QV_OK;
    if (v == QV_E6) {
        sphi = sin(x[3]); cphi = cos(x[3]);
        sth = sin(x[4]); cth = cos(x[4]);
        spsi = sin(x[5]); cpsi = cos(x[5]);
    }
    if (current) {
        double nuc[QV_NMAX], nucd[QV_NMAX], vr[QV_NMAX];
        if (v == QV_Q6)
            rotation_quat(x + 3, R);
        else if (v == QV_E6)
            rotation_euler(x[3], x[4], x[5], R);
        else {
            R[0] = cos(x[2]);
            R[3] = sin(x[2]);
        }
        body_current(vc, R, v, nu, nuc, nucd, n);
        for (int i = 0; i < n; i++)
            vr[i] = nu[i] - nuc[i];
        coriolis_times(a->M_RB, nu, nu, rhs, sc, n, v == QV_V3);
        coriolis_times(a->M_A, vr, vr, tmp, sc, n, v == QV_V3);
        for (int i = 0; i < n; i++) {
            double acc = 0.0;
            for (int j = 0; j < n; j++)
                acc += a->M_A[i * n + j] * nucd[j];
            rhs[i] += tmp[i] - acc;
        }
        add_damping_times(a->D_lin, a->D_quad, vr, vr, rhs, n);
        add_damping_terms(a->d_terms, a->n_d_terms, vr, vr, rhs);
    } else {
        coriolis_times(a->M, nu, nu, rhs, sc, n, v == QV_V3);
        add_damping_times(a->D_lin, a->D_quad, nu, nu, rhs, n);
        add_damping_terms(a->d_terms, a->n_d_terms, nu, nu, rhs);
    }
    if (v == QV_E6) {
        if (fabs(cth) < cos_min)
            status = QV_SINGULAR;
        else {
            add_restoring(a->restoring, sphi, cphi, sth, cth, rhs);
            double u = x[6], vv = x[7], w = x[8], pp = x[9], q = x[10], r = x[11];
            dx[0] = cpsi * cth * u + (-spsi * cphi + cpsi * sth * sphi) * vv + (spsi * sphi + cpsi * cphi * sth) * w;
            dx[1] = spsi * cth * u + (cpsi * cphi + sphi * sth * spsi) * vv + (-cpsi * sphi + sth * spsi * cphi) * w;
            dx[2] = -sth * u + cth * sphi * vv + cth * cphi * w;
            double icth = 1.0 / cth;
            dx[3] = pp + (sphi * q + cphi * r) * sth * icth;
            dx[4] = cphi * q - sphi * r;
            dx[5] = (sphi * q + cphi * r) * icth;
        }
    } else if (v == QV_Q6) {
        if (!current)
            rotation_quat(x + 3, R);
        add_restoring_R(a->restoring, R, rhs);
        for (int i = 0; i < 3; i++)
            dx[i] = R[3 * i] * x[7] + R[3 * i + 1] * x[8] + R[3 * i + 2] * x[9];
        double w = x[3], e1 = x[4], e2 = x[5], e3 = x[6], pp = x[10], q = x[11], r = x[12];
        dx[3] = 0.5 * (-e1 * pp - e2 * q - e3 * r);
        dx[4] = 0.5 * (w * pp - e3 * q + e2 * r);
        dx[5] = 0.5 * (e3 * pp + w * q - e1 * r);
        dx[6] = 0.5 * (-e2 * pp + e1 * q + w * r);
    } else if (v == QV_V3) {
        double s = sin(x[2]), c = cos(x[2]);
        add_restoring_vertical(a->restoring, s, c, rhs);
        dx[0] = c * x[3] + s * x[4];
        dx[1] = -s * x[3] + c * x[4];
        dx[2] = x[5];
    } else {
        double s = sin(x[2]), c = cos(x[2]);
        dx[0] = c * x[3] - s * x[4];
        dx[1] = s * x[3] + c * x[4];
        dx[2] = x[5];
    }
    for (int i = 0; i < n; i++) {
        double acc = 0.0;
        for (int j = 0; j < n; j++)
            acc += a->Minv[i * n + j] * (tau[j] - rhs[j]);
        dx[ne + i] = acc;
        dx[ne + n + i] = discrete ? 0.0 : cs[i] * (nud[i] - nu[i]);
    }
    return status;
}

/* ------------------------------------------------------------------------------------------------ the law */
/* One evaluation of the law packed in c (quasivel.engine._kernel_law.law_n); returns its quadratic L.
 * x = [eta, nu, z] (3n, Euler angles): what the controller knows; row = [nu_d, nu_d_dot]. */
static double law_n(const qv_run_args *a, const double *x, const double *row, int ff, const double *nuc,
                    double *tau_cmd, double *tau, double *cs, double h, int v, int n)
{
    const double *c = a->c;
    const long long *o = a->law_offsets;
    long long KD = o[0], H = o[1], KI = o[2], LAM = o[3], TMAX = o[4], KIND = o[5], G1 = o[6], G2 = o[7],
              G3 = o[8], ROB = o[9], BETA = o[10], PHI = o[11], UI = o[12];
    int nn = n * n, kind = (int)c[KIND], robust = c[ROB] > 0.0;
    double w[3 * QV_NMAX], s[QV_NMAX], sc[QV_NMAX], r[QV_NMAX];
    for (int i = 0; i < n; i++) {
        double e = row[i] - x[n + i], z = x[2 * n + i], lam = c[LAM + i];
        w[n + i] = kind == QV_COMPUTED_TORQUE ? row[n + i] + c[G1 + i] * e + c[G2 + i] * z : row[n + i] + lam * e;
        w[i] = kind == QV_LAW28 ? row[i] + lam * z : x[n + i];
        w[2 * n + i] = e + lam * z;
    }
    coriolis_times(c, x + n, w, tau_cmd, s, n, v == QV_V3);
    if (ff) {
        coriolis_times(a->lx_M_A, nuc, w, sc, s, n, v == QV_V3);
        for (int i = 0; i < n; i++) {
            tau_cmd[i] -= sc[i];
            sc[i] = x[n + i] - nuc[i];
        }
        add_damping_times(c + nn, c + 2 * nn, sc, w, tau_cmd, n);
        add_damping_terms(a->lx_d_terms, a->n_lx_d_terms, sc, w, tau_cmd);
    } else {
        add_damping_times(c + nn, c + 2 * nn, x + n, w, tau_cmd, n);
        add_damping_terms(a->lx_d_terms, a->n_lx_d_terms, x + n, w, tau_cmd);
    }
    if (n == 6)
        add_restoring(c + H, sin(x[3]), cos(x[3]), sin(x[4]), cos(x[4]), tau_cmd);
    else if (v == QV_V3)
        add_restoring_vertical(c + H, sin(x[2]), cos(x[2]), tau_cmd);
    if (robust) { /* r = beta o sat(s_xi / phi), s_xi = Upsilon^-1 s */
        for (int j = 0; j < n; j++) {
            double sx = 0.0;
            for (int k = 0; k < n; k++)
                sx += c[UI + j * n + k] * w[2 * n + k];
            double phi = c[PHI + j], q;
            if (phi > 0.0)
                q = qv_sat(sx / phi, -1.0, 1.0);
            else
                q = sx > 0.0 ? 1.0 : (sx < 0.0 ? -1.0 : 0.0);
            r[j] = c[BETA + j] * q;
        }
    }
    double L = 0.0;
    for (int i = 0; i < n; i++) {
        double z = x[2 * n + i], acc = c[KI + i] * z, Ms = 0.0;
        for (int j = 0; j < n; j++) {
            acc += c[i * n + j] * w[n + j] + c[KD + i * n + j] * w[2 * n + j];
            Ms += c[i * n + j] * w[2 * n + j];
        }
        tau_cmd[i] += acc;
        if (robust) { /* + [Upsilon^-T r]_i */
            double rt = 0.0;
            for (int j = 0; j < n; j++)
                rt += c[UI + j * n + i] * r[j];
            tau_cmd[i] += rt;
        }
        if (kind == QV_SMC) {
            double q = w[2 * n + i] / c[G2 + i];
            tau_cmd[i] += c[G1 + i] * qv_sat(q, -1.0, 1.0);
        } else if (kind == QV_PID) {
            double e = row[i] - x[n + i];
            if (cs[2 * n] > 0.0)
                tau_cmd[i] += c[G1 + i] * (e - cs[n + i]) / h;
            cs[n + i] = e;
        }
        L += 0.5 * (w[2 * n + i] * Ms + c[G3 + i] * z * z);
        double lim = c[TMAX + i];
        tau[i] = qv_sat(tau_cmd[i], -lim, lim);
        if (kind == QV_PID && c[G2 + i] > 0.0) {
            double e = row[i] - x[n + i];
            cs[i] = (tau[i] != tau_cmd[i] && e * tau_cmd[i] > 0.0) ? 0.0 : 1.0;
        }
    }
    if (kind == QV_PID)
        cs[2 * n] = 1.0;
    return L;
}

/* ------------------------------------------------------------------------------------------------ tables */
/* index j with times[j] <= t < times[j + 1]: numpy's searchsorted(times, t, side="right") - 1 */
static long long qv_interval(const double *times, long long m, double t)
{
    long long lo = 0, hi = m;
    while (lo < hi) {
        long long mid = lo + (hi - lo) / 2;
        if (times[mid] <= t)
            lo = mid + 1;
        else
            hi = mid;
    }
    return lo - 1;
}

/* out[0:2n] = [nu_d(t), nu_d_dot(t)] */
static void reference_row(const qv_run_args *a, double t, double *out, int n)
{
    for (int i = 0; i < n; i++) {
        out[i] = a->ref_offset[i];
        out[n + i] = 0.0;
    }
    for (long long k = 0; k < a->n_ref_terms; k++) {
        const double *tk = a->ref_terms + 4 * k;
        int axis = (int)tk[0];
        double A = tk[1], w = tk[2], ph = tk[3], arg = w * t + ph;
        out[axis] += A * sin(arg);
        out[n + axis] += A * w * cos(arg);
    }
    long long m = a->n_ref_times;
    const double *times = a->ref_times, *values = a->ref_values;
    if (m > 0) {
        if (t <= times[0])
            for (int i = 0; i < n; i++)
                out[i] += values[i];
        else if (t >= times[m - 1])
            for (int i = 0; i < n; i++)
                out[i] += values[(m - 1) * n + i];
        else {
            long long j = qv_interval(times, m, t);
            double hh = times[j + 1] - times[j], al = (t - times[j]) / hh;
            for (int i = 0; i < n; i++) {
                double dv = values[(j + 1) * n + i] - values[j * n + i];
                out[i] += values[j * n + i] + al * dv;
                out[n + i] += dv / hh;
            }
        }
    }
}

/* out[0:6] = [v_c(t), v_c_dot(t)] (NED, piecewise linear, constant beyond the table) */
static void current_row(const qv_run_args *a, double t, double *out)
{
    long long m = a->n_env_times;
    const double *times = a->env_times, *values = a->env_values;
    if (m == 1 || t <= times[0]) {
        for (int i = 0; i < 3; i++) {
            out[i] = values[i];
            out[3 + i] = 0.0;
        }
    } else if (t >= times[m - 1]) {
        for (int i = 0; i < 3; i++) {
            out[i] = values[(m - 1) * 3 + i];
            out[3 + i] = 0.0;
        }
    } else {
        long long j = qv_interval(times, m, t);
        double hh = times[j + 1] - times[j], al = (t - times[j]) / hh;
        for (int i = 0; i < 3; i++) {
            double dv = values[(j + 1) * 3 + i] - values[j * 3 + i];
            out[i] = values[j * 3 + i] + al * dv;
            out[3 + i] = dv / hh;
        }
    }
}

static void fill_tables(const qv_run_args *a, long long i0, long long i1, double *T, double *CT, int n)
{
    for (long long i = i0; i <= i1; i++) {
        double t = a->t0 + i * a->dt;
        reference_row(a, t, T + 2 * (i - i0) * 2 * n, n);
        if (i < i1)
            reference_row(a, t + 0.5 * a->dt, T + (2 * (i - i0) + 1) * 2 * n, n);
    }
    if (a->n_env_times > 0)
        for (long long i = i0; i <= i1; i++) {
            double t = a->t0 + i * a->dt;
            current_row(a, t, CT + 2 * (i - i0) * 6);
            if (i < i1)
                current_row(a, t + 0.5 * a->dt, CT + (2 * (i - i0) + 1) * 6);
        }
}

/* ------------------------------------------------------------------------------------------------ thrusters */
/* one step of the thruster dynamics (lag, rate limit, bounds), then tau = T f */
static void thrust_update(const qv_run_args *a, double *f, const double *f_cmd, double *tau, int n)
{
    long long k = a->k;
    for (long long j = 0; j < k; j++) {
        double target = f_cmd[j] + (f[j] - f_cmd[j]) * a->alpha[j];
        double step = qv_sat(target - f[j], -a->rate[j], a->rate[j]);
        f[j] = qv_sat(f[j] + step, a->f_min[j], a->f_max[j]);
    }
    for (int i = 0; i < n; i++) {
        double acc = 0.0;
        for (long long j = 0; j < k; j++)
            acc += a->T[i * k + j] * f[j];
        tau[i] = acc;
    }
}

/* ------------------------------------------------------------------------------------------------ sensors */
/* y[:3n] = [eta, nu, z] with Euler angles, from the quaternion state x (Q6) */
static void euler_view(const double *x, double *y, double *R, int n, int ne)
{
    rotation_quat(x + 3, R);
    for (int j = 0; j < 3; j++)
        y[j] = x[j];
    euler_of_R(R, y + 3);
    for (int j = 0; j < 2 * n; j++)
        y[n + j] = x[ne + j];
}

/* y = [eta, nu](t_i - delay) + noise row kk, and the controller's z (_kernel.measure) */
static void measure(const qv_run_args *a, const double *x, const double *x0, const double *ring, long long i,
                    long long kk, double *y, double *R, int v, int n, int ne)
{
    long long D = a->delay;
    const double *src = x0, *nz = a->noise + kk * 2 * n;
    if (i >= D)
        src = ring + ((i - D) % (D + 1)) * (ne + n);
    if (v == QV_Q6) {
        double hp = 0.5 * nz[3], ht = 0.5 * nz[4], hs = 0.5 * nz[5];
        double cp = cos(hp), sp = sin(hp), ct = cos(ht), st = sin(ht), cy = cos(hs), sy = sin(hs);
        double d0 = cp * ct * cy + sp * st * sy, d1 = sp * ct * cy - cp * st * sy;
        double d2 = cp * st * cy + sp * ct * sy, d3 = cp * ct * sy - sp * st * cy;
        double q0 = src[3], q1 = src[4], q2 = src[5], q3 = src[6], qm[4];
        qm[0] = q0 * d0 - q1 * d1 - q2 * d2 - q3 * d3;
        qm[1] = q0 * d1 + q1 * d0 + q2 * d3 - q3 * d2;
        qm[2] = q0 * d2 - q1 * d3 + q2 * d0 + q3 * d1;
        qm[3] = q0 * d3 + q1 * d2 - q2 * d1 + q3 * d0;
        rotation_quat(qm, R);
        for (int j = 0; j < 3; j++)
            y[j] = src[j] + nz[j];
        euler_of_R(R, y + 3);
        for (int j = 0; j < n; j++)
            y[n + j] = src[ne + j] + nz[n + j];
    } else {
        for (int j = 0; j < n; j++)
            y[j] = src[j];
        for (int j = 0; j < n; j++)
            y[n + j] = src[ne + j];
        for (int j = 0; j < 2 * n; j++)
            y[j] += nz[j];
    }
    for (int j = 0; j < n; j++)
        y[2 * n + j] = x[ne + n + j];
}

/* the body current the controller's feed-forward uses, from the NED current and its attitude y */
static void law_current(const double *y, const double *vc, double *lnuc, int v, int n)
{
    double R[9] = {0}, nucd[QV_NMAX];
    if (n == 6)
        rotation_euler(y[3], y[4], y[5], R);
    else {
        R[0] = cos(y[2]);
        R[3] = sin(y[2]);
    }
    body_current(vc, R, v, y + n, lnuc, nucd, n);
}

/* ------------------------------------------------------------------------------------------------ guidance */
static double qv_wrap(double a) /* (a + pi) % (2 pi) - pi, with Python's floored modulo */
{
    double w = 2.0 * QV_PI, r = fmod(a + QV_PI, w);
    if (r != 0.0) {
        if (r < 0.0)
            r += w;
    } else
        r = copysign(0.0, w);
    return r - QV_PI;
}

static void quat_of_euler(double phi, double theta, double psi, double *q)
{
    double hp = 0.5 * phi, ht = 0.5 * theta, hs = 0.5 * psi;
    double cp = cos(hp), sp = sin(hp), ct = cos(ht), st = sin(ht), cy = cos(hs), sy = sin(hs);
    q[0] = cp * ct * cy + sp * st * sy;
    q[1] = sp * ct * cy - cp * st * sy;
    q[2] = cp * st * cy + sp * ct * sy;
    q[3] = cp * ct * sy - sp * st * cy;
}

/* the angular rows (G1q)-(G2q) of guidance/kernel.py's _angular_quaternion */
static void angular_quaternion(const double *y, const double *pk, const double *K_p, double *T)
{
    double qb[4], qd[4];
    quat_of_euler(y[3], y[4], y[5], qb);
    double pd = pk[3], td = pk[4];
    quat_of_euler(pd, td, pk[5], qd);
    double q0 = qb[0], q1 = qb[1], q2 = qb[2], q3 = qb[3], d0 = qd[0], d1 = qd[1], d2 = qd[2], d3 = qd[3];
    double e0 = d0 * q0 + d1 * q1 + d2 * q2 + d3 * q3;
    double e1 = d0 * q1 - d1 * q0 - d2 * q3 + d3 * q2;
    double e2 = d0 * q2 + d1 * q3 - d2 * q0 - d3 * q1;
    double e3 = d0 * q3 - d1 * q2 + d2 * q1 - d3 * q0;
    double s = e0 >= 0.0 ? 1.0 : -1.0;
    double cf = cos(pd), sf = sin(pd), cth = cos(td), sth = sin(td);
    double a0 = pk[9], a1 = pk[10], a2 = pk[11], b0 = pk[15], b1 = pk[16], b2 = pk[17];
    double r0 = a0 - sth * a2, r1 = cf * a1 + cth * sf * a2, r2 = -sf * a1 + cth * cf * a2;
    double rd0 = -cth * a1 * a2 + b0 - sth * b2;
    double rd1 = -sf * a0 * a1 + (-sth * a1 * sf + cth * cf * a0) * a2 + cf * b1 + cth * sf * b2;
    double rd2 = -cf * a0 * a1 + (-sth * a1 * cf - cth * sf * a0) * a2 - sf * b1 + cth * cf * b2;
    double c0 = e2 * r2 - e3 * r1, c1 = e3 * r0 - e1 * r2, c2 = e1 * r1 - e2 * r0;
    b0 = r0 - 2.0 * e0 * c0 + 2.0 * (e2 * c2 - e3 * c1);
    b1 = r1 - 2.0 * e0 * c1 + 2.0 * (e3 * c0 - e1 * c2);
    b2 = r2 - 2.0 * e0 * c2 + 2.0 * (e1 * c1 - e2 * c0);
    c0 = e2 * rd2 - e3 * rd1;
    c1 = e3 * rd0 - e1 * rd2;
    c2 = e1 * rd1 - e2 * rd0;
    double g0 = rd0 - 2.0 * e0 * c0 + 2.0 * (e2 * c2 - e3 * c1);
    double g1 = rd1 - 2.0 * e0 * c1 + 2.0 * (e3 * c0 - e1 * c2);
    double g2 = rd2 - 2.0 * e0 * c2 + 2.0 * (e1 * c1 - e2 * c0);
    double p = y[9], q = y[10], r = y[11];
    double w0 = p - b0, w1 = q - b1, w2 = r - b2;
    double f0 = 0.5 * (e0 * w0 + e2 * w2 - e3 * w1);
    double f1 = 0.5 * (e0 * w1 + e3 * w0 - e1 * w2);
    double f2 = 0.5 * (e0 * w2 + e1 * w1 - e2 * w0);
    T[3] = b0 - 2.0 * K_p[3] * s * e1;
    T[4] = b1 - 2.0 * K_p[4] * s * e2;
    T[5] = b2 - 2.0 * K_p[5] * s * e3;
    T[9] = -(q * b2 - r * b1) + g0 - 2.0 * K_p[3] * s * f0;
    T[10] = -(r * b0 - p * b2) + g1 - 2.0 * K_p[4] * s * f1;
    T[11] = -(p * b1 - q * b0) + g2 - 2.0 * K_p[5] * s * f2;
}

/* T[0:2n] = [nu_d, nu_d_dot] of the kinematic outer loop (G1)-(G2) from y = [eta, nu, ...] and the pose row pk */
static void outer_loop_row(const double *y, const double *pk, const double *K_p, double *T, int vertical, int quat,
                           int n)
{
    if (n == 6) {
        double phi = y[3], th = y[4], psi = y[5];
        double cf = cos(phi), sf = sin(phi), ct = cos(th), st = sin(th), cp = cos(psi), sp = sin(psi);
        double R00 = cp * ct, R01 = -sp * cf + cp * st * sf, R02 = sp * sf + cp * cf * st;
        double R10 = sp * ct, R11 = cp * cf + sf * st * sp, R12 = -cp * sf + st * sp * cf;
        double R20 = -st, R21 = ct * sf, R22 = ct * cf;
        double u = y[6], v = y[7], w = y[8], p = y[9], q = y[10], r = y[11];
        double ed0 = R00 * u + R01 * v + R02 * w, ed1 = R10 * u + R11 * v + R12 * w, ed2 = R20 * u + R21 * v + R22 * w;
        double ed3 = 0.0, ed4 = 0.0, ed5 = 0.0;
        if (!quat) {
            double tt = st / ct;
            ed3 = p + sf * tt * q + cf * tt * r;
            ed4 = cf * q - sf * r;
            ed5 = sf / ct * q + cf / ct * r;
        }
        double e0 = y[0] - pk[0], e1 = y[1] - pk[1], e2 = y[2] - pk[2];
        double e3 = qv_wrap(y[3] - pk[3]), e4 = qv_wrap(y[4] - pk[4]), e5 = qv_wrap(y[5] - pk[5]);
        double w0 = pk[6] - K_p[0] * e0, w1 = pk[7] - K_p[1] * e1, w2 = pk[8] - K_p[2] * e2;
        double w3 = pk[9] - K_p[3] * e3, w4 = pk[10] - K_p[4] * e4, w5 = pk[11] - K_p[5] * e5;
        double wd0 = pk[12] - K_p[0] * (ed0 - pk[6]), wd1 = pk[13] - K_p[1] * (ed1 - pk[7]);
        double wd2 = pk[14] - K_p[2] * (ed2 - pk[8]), wd3 = pk[15] - K_p[3] * (ed3 - pk[9]);
        double wd4 = pk[16] - K_p[4] * (ed4 - pk[10]), wd5 = pk[17] - K_p[5] * (ed5 - pk[11]);
        double vd0 = R00 * w0 + R10 * w1 + R20 * w2, vd1 = R01 * w0 + R11 * w1 + R21 * w2;
        double vd2 = R02 * w0 + R12 * w1 + R22 * w2;
        T[0] = vd0;
        T[1] = vd1;
        T[2] = vd2;
        T[6] = -(q * vd2 - r * vd1) + R00 * wd0 + R10 * wd1 + R20 * wd2;
        T[7] = -(r * vd0 - p * vd2) + R01 * wd0 + R11 * wd1 + R21 * wd2;
        T[8] = -(p * vd1 - q * vd0) + R02 * wd0 + R12 * wd1 + R22 * wd2;
        if (quat) {
            angular_quaternion(y, pk, K_p, T);
            return;
        }
        T[3] = w3 - st * w5;
        T[4] = cf * w4 + ct * sf * w5;
        T[5] = -sf * w4 + ct * cf * w5;
        T[9] = -ct * ed4 * w5 + wd3 - st * wd5;
        T[10] = (-sf * ed3 * w4 + (-st * ed4 * sf + ct * cf * ed3) * w5 + cf * wd4 + ct * sf * wd5);
        T[11] = (-cf * ed3 * w4 + (-st * ed4 * cf - ct * sf * ed3) * w5 - sf * wd4 + ct * cf * wd5);
    } else {
        double an = y[2], c = cos(an), s = sin(an), u = y[3], v = y[4], r = y[5], ed0, ed1;
        if (vertical) {
            ed0 = c * u + s * v;
            ed1 = -s * u + c * v;
        } else {
            ed0 = c * u - s * v;
            ed1 = s * u + c * v;
        }
        double ed2 = r;
        double w0 = pk[3] - K_p[0] * (y[0] - pk[0]), w1 = pk[4] - K_p[1] * (y[1] - pk[1]);
        double w2 = pk[5] - K_p[2] * qv_wrap(y[2] - pk[2]);
        double wd0 = pk[6] - K_p[0] * (ed0 - pk[3]), wd1 = pk[7] - K_p[1] * (ed1 - pk[4]);
        double wd2 = pk[8] - K_p[2] * (ed2 - pk[5]);
        if (vertical) {
            T[0] = c * w0 - s * w1;
            T[1] = s * w0 + c * w1;
            T[3] = r * (-s * w0 - c * w1) + c * wd0 - s * wd1;
            T[4] = r * (c * w0 - s * w1) + s * wd0 + c * wd1;
        } else {
            T[0] = c * w0 + s * w1;
            T[1] = -s * w0 + c * w1;
            T[3] = r * (-s * w0 + c * w1) + c * wd0 + s * wd1;
            T[4] = r * (-c * w0 - s * w1) - s * wd0 + c * wd1;
        }
        T[2] = w2;
        T[5] = wd2;
    }
}

/* ------------------------------------------------------------------------------------------------ the loop */
/* first j < count with not |v[j]| <= lim[j] (NaN included): info = [q0 + j, v[j]] */
static int out_of_bounds(const double *v, const double *lim, double *info, long long q0, int count)
{
    int status = QV_OK;
    for (int j = 0; j < count; j++)
        if (status == QV_OK && !(fabs(v[j]) <= lim[j])) {
            status = isfinite(v[j]) ? QV_BOUND : QV_NONFINITE;
            info[0] = (double)(q0 + j);
            info[1] = v[j];
        }
    return status;
}

/* The run (the numba entry's _run_v and advance): x updated in place; returns the status, *steps_done and
 * *rows the rows written to the log. -1: out of memory for the tables. */
long long qv_run(const qv_run_args *a, long long *steps_done, long long *rows)
{
    const int v = (int)a->variant, n = (int)a->n, ne = (int)a->ne, m = ne + 2 * n;
    const long long n_steps = a->n_steps, hold = a->hold, log_every = a->log_every, kf = a->k;
    const double t0 = a->t0, dt = a->dt, h2 = 0.5 * dt, cos_min = a->lim[m + n];
    const double *lim = a->lim;
    const long long *lo = a->log_offsets; /* nu_d, tau_cmd, tau, lyapunov, thrust, thrust_cmd */
    const int guided = a->n_pose > 0, current = a->n_env_times > 0, thrusters = kf > 0, sensors = a->n_noise > 0;
    const int discrete = a->discrete != 0, ff = a->feedforward != 0;
    double *x = a->x, *info = a->info;
    double K[4 * QV_MMAX], xs[QV_MMAX], y[3 * QV_NMAX] = {0}, R[9] = {0}, x0[QV_MMAX];
    double tau_cmd[QV_NMAX] = {0}, tau[QV_NMAX] = {0}, L = 0.0, cs[2 * QV_NMAX + 1] = {0};
    double f[QV_KMAX] = {0}, f_cmd[QV_KMAX] = {0}, tau_app[QV_NMAX] = {0}, nud[2 * QV_NMAX] = {0};
    double lnuc[QV_NMAX] = {0};
    double *T = malloc(sizeof(double) * (2 * QV_BLOCK + 1) * 2 * n);
    double *CT = calloc((2 * QV_BLOCK + 1) * 6, sizeof(double));
    double *ring = calloc((size_t)(a->delay + 1) * (ne + n), sizeof(double));
    if (!T || !CT || !ring) {
        free(T), free(CT), free(ring);
        return -1;
    }
    for (int i = 0; i < n; i++)
        cs[i] = 1.0;
    for (int j = 0; j < ne + n; j++)
        x0[j] = x[j];
    long long k = 0, step = n_steps;
    int status = QV_OK;
    for (long long i0 = 0; i0 <= n_steps; i0 += QV_BLOCK) {
        long long i1 = i0 + QV_BLOCK < n_steps ? i0 + QV_BLOCK : n_steps;
        fill_tables(a, i0, i1, T, CT, n);
        step = i1;
        for (long long i = i0; i <= i1; i++) {
            if (i == i1 && i1 < n_steps)
                break;
            long long row = 2 * (i - i0);
            double *Tr = T + row * 2 * n;
            double t = t0 + i * dt;
            if (sensors) { /* the delay line: the true eta and nu at the start of step i */
                double *rr = ring + (i % (a->delay + 1)) * (ne + n);
                for (int j = 0; j < ne + n; j++)
                    rr[j] = x[j];
            }
            const double *yy = (sensors || v == QV_Q6) ? y : x;
            if (i % hold == 0) {
                if (sensors)
                    measure(a, x, x0, ring, i, i / hold, y, R, v, n, ne);
                else if (v == QV_Q6)
                    euler_view(x, y, R, n, ne);
                if (guided) {
                    outer_loop_row(yy, a->pose + (i / hold) * 3 * n, a->K_p, Tr, v == QV_V3, v == QV_Q6, n);
                    for (int j = 0; j < 2 * n; j++)
                        nud[j] = Tr[j];
                }
                if (ff)
                    law_current(yy, CT + row * 6, lnuc, v, n);
                L = law_n(a, yy, Tr, ff, lnuc, tau_cmd, tau, cs, hold * dt, v, n);
                int inside = 1;
                for (int j = 0; j < n; j++)
                    inside &= fabs(tau_cmd[j]) <= lim[m + j];
                if (!inside) {
                    status = out_of_bounds(tau_cmd, lim + m, info, m, n);
                    step = i;
                    break;
                }
                if (thrusters)
                    quasivel_allocate(n, kf, a->T, a->f_min, a->f_max, a->weights, a->method, tau, f_cmd);
            } else if (guided)
                for (int j = 0; j < 2 * n; j++)
                    Tr[j] = nud[j];
            const double *tau_use = tau;
            if (thrusters) {
                thrust_update(a, f, f_cmd, tau_app, n);
                tau_use = tau_app;
            }
            if (log_every > 0 && (i % log_every == 0 || i == n_steps)) {
                double *lr = a->log + k * a->log_width;
                a->log_t[k] = t;
                for (int j = 0; j < m; j++)
                    lr[j] = x[j];
                for (int j = 0; j < n; j++) {
                    lr[lo[0] + j] = Tr[j];
                    lr[lo[1] + j] = tau_cmd[j];
                    lr[lo[2] + j] = tau_use[j];
                }
                lr[lo[3]] = L;
                for (long long j = 0; j < kf; j++) {
                    lr[lo[4] + j] = f[j];
                    lr[lo[5] + j] = f_cmd[j];
                }
                k++;
            }
            if (i == n_steps)
                break;
            if (discrete && i % hold == 0) /* z_{k+1} = z_k + h (nu_d(t_k) - y_nu,k) */
                for (int j = 0; j < n; j++)
                    x[ne + n + j] += hold * dt * (cs[j] * (Tr[j] - yy[n + j]));
            /* classical RK4, tau held; stage s at xs with nu_d at t, t + dt/2, t + dt/2, t + dt */
            int st = QV_OK;
            for (int s = 0; s < 4; s++) {
                if (s == 0)
                    for (int j = 0; j < m; j++)
                        xs[j] = x[j];
                else {
                    double hs = s == 3 ? dt : h2;
                    for (int j = 0; j < m; j++)
                        xs[j] = x[j] + hs * K[(s - 1) * m + j];
                }
                long long rs = row + (s + 1) / 2;
                st |= derivatives_v(a, xs, tau_use, T + rs * 2 * n, CT + rs * 6, current, K + s * m, cs, cos_min,
                                    discrete, v, n, ne);
            }
            if (st != QV_OK) {
                status = st;
                step = i;
                info[0] = 4.0;
                info[1] = x[4];
                break;
            }
            int inside = 1;
            for (int j = 0; j < m; j++)
                x[j] += dt / 6.0 * (K[j] + 2.0 * K[m + j] + 2.0 * K[2 * m + j] + K[3 * m + j]);
            if (v == QV_Q6) { /* back onto the unit sphere */
                double nq = sqrt(x[3] * x[3] + x[4] * x[4] + x[5] * x[5] + x[6] * x[6]);
                for (int j = 3; j < 7; j++)
                    x[j] /= nq;
            }
            for (int j = 0; j < m; j++)
                inside &= fabs(x[j]) <= lim[j];
            if (!inside) {
                status = out_of_bounds(x, lim, info, 0, m);
                step = i + 1;
                break;
            }
            if (v == QV_E6 && fabs(cos(x[4])) < cos_min) {
                status = QV_SINGULAR;
                step = i + 1;
                info[0] = 4.0;
                info[1] = x[4];
                break;
            }
        }
        if (status != QV_OK || i1 == n_steps)
            break;
    }
    free(T), free(CT), free(ring);
    *steps_done = step;
    *rows = k;
    return status;
}
