/* qv_alloc.c: the thrust allocation in C, in two builds:
 * - pasted into qv_law.c by `quasivel codegen` (quasivel.codegen.c_alloc), after the constants it
 *   reads: QV_N, QV_K, QV_MM, the tolerances QV_*_RTOL, qv_T (QV_TM), qv_f_min, qv_f_max, qv_w and
 *   qv_alloc_method, the scenario's, baked in;
 * - the compiled engine's allocation (quasivel.model.allocation_c): QV_N, QV_K and the arrays given
 *   at each call, the scratch sized by QV_NS, QV_KS (default QV_N, QV_K) and QV_MM at their largest.
 * Not compiled alone.
 *
 * The transcription of quasivel/model/allocation_kernel.py: one C function per numba function, in
 * its order, with the same names (qv_ prefix) and the same floating-point operations in the same order.
 */
#ifndef QV_NS
#define QV_NS QV_N
#endif
#ifndef QV_KS
#define QV_KS QV_K
#endif
static double qv_maxd(double a, double b)  /* Python's max(a, b) */
{
    return b > a ? b : a;
}

static double qv_mind(double a, double b)  /* Python's min(a, b) */
{
    return b < a ? b : a;
}

/* Householder QR with column pivoting, A P = Q R, of the m x n matrix A stored by columns,
 * C[c][i] = A[i][c], in place; returns the numerical rank. Afterwards C[q][p] = R[p][q] (p <= q). */
static int qv_qr(double C[QV_MM][QV_MM], int m, int n, double V[QV_MM][QV_MM], double *beta, int *piv)
{
    int j, c, i, rank = 0;
    double r00 = 0.0;
    for (j = 0; j < n; ++j)
        piv[j] = j;
    for (j = 0; j < (m < n ? m : n); ++j) {
        double best = -1.0, norm, x0, alpha, v0, vv, bj;
        int bc = j;
        for (c = j; c < n; ++c) {
            double s = 0.0;
            for (i = j; i < m; ++i)
                s += C[c][i] * C[c][i];
            if (s > best) {
                best = s;
                bc = c;
            }
        }
        if (bc != j) {
            int t;
            for (i = 0; i < m; ++i) {
                const double u = C[j][i];
                C[j][i] = C[bc][i];
                C[bc][i] = u;
            }
            t = piv[j];
            piv[j] = piv[bc];
            piv[bc] = t;
        }
        norm = sqrt(best);
        if (j == 0)
            r00 = norm;
        if (norm == 0.0 || norm <= QV_RANK_RTOL * r00)
            break;
        x0 = C[j][j];
        alpha = x0 >= 0.0 ? -norm : norm;
        v0 = x0 - alpha;
        V[j][j] = v0;
        vv = v0 * v0;
        for (i = j + 1; i < m; ++i) {
            V[j][i] = C[j][i];
            vv += C[j][i] * C[j][i];
            C[j][i] = 0.0;
        }
        C[j][j] = alpha;
        bj = 2.0 / vv;
        beta[j] = bj;
        for (c = j + 1; c < n; ++c) {
            double s = 0.0;
            for (i = j; i < m; ++i)
                s += V[j][i] * C[c][i];
            s *= bj;
            for (i = j; i < m; ++i)
                C[c][i] -= s * V[j][i];
        }
        rank = j + 1;
    }
    return rank;
}

/* b <- H_j b for reflector j of qv_qr (rows j..m-1) */
static void qv_apply_h(double V[QV_MM][QV_MM], const double *beta, int m, int j, double *b)
{
    double s = 0.0;
    int i;
    for (i = j; i < m; ++i)
        s += V[j][i] * b[i];
    s *= beta[j];
    for (i = j; i < m; ++i)
        b[i] -= s * V[j][i];
}

/* out = P [L11^-T u; 0], u = L11^-1 (P^T rhs)[:rank], for a lower triangle L in S (u kept) */
static void qv_chol_solve(double S[QV_MM][QV_MM], int n, int rank, const int *piv, const double *rhs, double *u,
                          double *out)
{
    int q, p, i;
    for (q = 0; q < rank; ++q) {
        double t = rhs[piv[q]];
        for (p = 0; p < q; ++p)
            t -= S[q][p] * u[p];
        u[q] = t / S[q][q];
    }
    for (i = 0; i < n; ++i)
        out[i] = 0.0;
    for (q = rank - 1; q >= 0; --q) {
        double t = u[q];
        for (p = q + 1; p < rank; ++p)
            t -= S[p][q] * out[piv[p]];
        out[piv[q]] = t / S[q][q];
    }
}

/* stage-1 subproblem: z_F minimizing |T_F z_F - c| (basic solution of the pivoted QR) */
static int qv_ls_free(const double *c, const int *free_, double C[QV_MM][QV_MM], double V[QV_MM][QV_MM], double *beta,
                      int *piv, double *b, double *z)
{
    int m = 0, i, j, q, rank;
    for (j = 0; j < QV_K; ++j)
        if (free_[j]) {
            for (i = 0; i < QV_N; ++i)
                C[m][i] = QV_TM(i, j);
            ++m;
        }
    rank = qv_qr(C, QV_N, m, V, beta, piv);
    for (i = 0; i < QV_N; ++i)
        b[i] = c[i];
    for (j = 0; j < rank; ++j)
        qv_apply_h(V, beta, QV_N, j, b);
    for (j = rank - 1; j >= 0; --j) {  /* back substitution R11 u = (Q^T c)[:rank] */
        double s = b[j];
        for (q = j + 1; q < rank; ++q)
            s -= C[q][j] * b[q];
        b[j] = s / C[j][j];
    }
    for (q = 0; q < m; ++q)  /* beta is free now: the buffer of the m unknowns */
        beta[q] = 0.0;
    for (q = 0; q < rank; ++q)
        beta[piv[q]] = b[q];
    m = 0;
    for (j = 0; j < QV_K; ++j)
        if (free_[j]) {
            z[j] = beta[m];
            ++m;
        }
    return rank;
}

/* stage-2 subproblem: x_F of least sum(w x^2) with T_F x_F = c, and lam (W_F x_F = T_F^T lam),
 * by a pivoted QR of A = W_F^-1/2 T_F^T; x_F written into z at the free indices */
static int qv_min_norm_free(const double *c, const int *free_, double C[QV_MM][QV_MM], double V[QV_MM][QV_MM],
                            double *beta, int *piv, double *b, double *z, double *lam)
{
    int m = 0, i, j, q, rank;
    for (j = 0; j < QV_K; ++j)
        if (free_[j]) {
            const double s = 1.0 / sqrt(qv_w[j]);
            for (i = 0; i < QV_N; ++i)
                C[i][m] = QV_TM(i, j) * s;
            ++m;
        }
    rank = qv_qr(C, m, QV_N, V, beta, piv);
    for (q = 0; q < m; ++q)
        b[q] = 0.0;
    qv_chol_solve(C, QV_N, rank, piv, c, b, lam);  /* C holds R^T: u into b, lam = P [R11^-1 u; 0] */
    for (j = rank - 1; j >= 0; --j)                 /* z = Q [u; 0] */
        qv_apply_h(V, beta, m, j, b);
    m = 0;
    for (j = 0; j < QV_K; ++j)
        if (free_[j]) {
            z[j] = b[m] / sqrt(qv_w[j]);
            ++m;
        }
    return rank;
}

/* the subproblem of qv_min_norm_free by the normal equations T_F W^-1 T_F^T lam = c (pivoted
 * Cholesky, one refinement step); 0 when that is not verified accurate (the caller takes the QR) */
static int qv_min_norm_chol(const double *c, const int *free_, double S[QV_MM][QV_MM], int *piv, double *u,
                            double *rho, double *dl, double *z, double *lam)
{
    int i, j, p, q, it;
    double d00 = 0.0;
    for (j = 0; j < QV_K; ++j)
        z[j] = free_[j] ? 1.0 / qv_w[j] : 0.0;
    for (p = 0; p < QV_N; ++p) {
        piv[p] = p;
        for (q = 0; q <= p; ++q) {
            double t = 0.0;
            for (j = 0; j < QV_K; ++j)
                t += QV_TM(p, j) * z[j] * QV_TM(q, j);
            S[p][q] = t;
            S[q][p] = t;
        }
    }
    for (p = 0; p < QV_N; ++p)
        d00 = qv_maxd(d00, S[p][p]);
    if (d00 <= 0.0)
        return 0;
    for (j = 0; j < QV_N; ++j) {
        double best = S[j][j], d;
        int bp = j;
        for (p = j + 1; p < QV_N; ++p)
            if (S[p][p] > best) {
                best = S[p][p];
                bp = p;
            }
        if (best <= QV_CHOL_RTOL * d00)
            return 0;
        if (bp != j) {
            int t;
            for (q = 0; q < QV_N; ++q) {  /* symmetric swap: rows j, bp, then columns j, bp */
                const double v = S[j][q];
                S[j][q] = S[bp][q];
                S[bp][q] = v;
            }
            for (q = 0; q < QV_N; ++q) {
                const double v = S[q][j];
                S[q][j] = S[q][bp];
                S[q][bp] = v;
            }
            t = piv[j];
            piv[j] = piv[bp];
            piv[bp] = t;
        }
        d = sqrt(S[j][j]);
        S[j][j] = d;
        for (p = j + 1; p < QV_N; ++p)
            S[p][j] /= d;
        for (p = j + 1; p < QV_N; ++p)
            for (q = j + 1; q <= p; ++q) {
                S[p][q] -= S[p][j] * S[q][j];
                S[q][p] = S[p][q];
            }
    }
    qv_chol_solve(S, QV_N, QV_N, piv, c, u, lam);
    for (it = 0; it < 2; ++it) {
        double scale = 0.0, res = 0.0;
        for (j = 0; j < QV_K; ++j) {
            if (free_[j]) {
                double x = 0.0;
                for (i = 0; i < QV_N; ++i)
                    x += QV_TM(i, j) * lam[i];
                z[j] = x / qv_w[j];
            } else {
                z[j] = 0.0;
            }
        }
        for (i = 0; i < QV_N; ++i) {
            double t = c[i], a = fabs(c[i]);
            for (j = 0; j < QV_K; ++j) {
                t -= QV_TM(i, j) * z[j];
                a += fabs(QV_TM(i, j) * z[j]);
            }
            rho[i] = t;
            scale += a;
        }
        for (i = 0; i < QV_N; ++i)
            res = qv_maxd(res, fabs(rho[i]));
        if (res <= QV_CHOL_RESIDUAL * scale)
            return 1;
        if (it == 1)
            return 0;
        qv_chol_solve(S, QV_N, QV_N, piv, rho, u, dl);  /* refinement: lam += M^-1 (c - T_F x_F) */
        for (i = 0; i < QV_N; ++i)
            lam[i] += dl[i];
    }
    return 0;
}

/* qv_min_norm_chol where it is safe, else qv_min_norm_free; b and beta hold 2 QV_MM each */
static int qv_min_norm(const double *c, const int *free_, double C[QV_MM][QV_MM], double V[QV_MM][QV_MM],
                       double *beta, int *piv, double *b, double *z, double *lam)
{
    if (qv_min_norm_chol(c, free_, C, piv, b, b + QV_MM, beta, z, lam))
        return QV_N;
    return qv_min_norm_free(c, free_, C, V, beta, piv, b, z, lam);
}

/* r = tau - T f; returns |r| */
static double qv_residual(const double *tau, const double *f, double *r)
{
    double s2 = 0.0;
    int i, j;
    for (i = 0; i < QV_N; ++i) {
        double s = tau[i];
        for (j = 0; j < QV_K; ++j)
            s -= QV_TM(i, j) * f[j];
        r[i] = s;
        s2 += s * s;
    }
    return sqrt(s2);
}

/* c = y - T_B f_B, the part of y the free thrusters must make */
static void qv_fixed_rhs(const double *y, const double *f, const int *free_, double *c)
{
    int i, j;
    for (i = 0; i < QV_N; ++i) {
        double t = y[i];
        for (j = 0; j < QV_K; ++j)
            if (!free_[j])
                t -= QV_TM(i, j) * f[j];
        c[i] = t;
    }
}

/* g = t_j^T r, *tn = |t_j| */
static double qv_multiplier(const double *r, int j, double *tn)
{
    double g = 0.0, t2 = 0.0;
    int i;
    for (i = 0; i < QV_N; ++i) {
        g += QV_TM(i, j) * r[i];
        t2 += QV_TM(i, j) * QV_TM(i, j);
    }
    *tn = sqrt(t2);
    return g;
}

/* longest step alpha <= 1 from f towards z (free thrusters) in the box; *blk who blocks (-1: none) */
static double qv_ratio_test(const double *f, const double *z, const int *free_, int *blk)
{
    double alpha = 1.0;
    int j;
    *blk = -1;
    for (j = 0; j < QV_K; ++j)
        if (free_[j]) {
            double a = 2.0;
            if (z[j] < qv_f_min[j])
                a = (qv_f_min[j] - f[j]) / (z[j] - f[j]);
            else if (z[j] > qv_f_max[j])
                a = (qv_f_max[j] - f[j]) / (z[j] - f[j]);
            if (a < alpha) {
                alpha = qv_maxd(a, 0.0);
                *blk = j;
            }
        }
    return alpha;
}

/* the scratch of one allocation (the kernel's _scratch), on the caller's stack */
typedef struct {
    double A[QV_MM][QV_MM], V[QV_MM][QV_MM], beta[2 * QV_MM], b[2 * QV_MM];
    double z[QV_KS], f0[QV_KS], r[QV_NS], c[QV_NS], lam[QV_NS], y[QV_NS];
    int piv[QV_MM], free_[QV_KS], excl[QV_KS], strict[QV_KS];
} qv_alloc_work;

/* stage 1, bounded least squares from the feasible f (in place): 0 attainable; 3 attainable and f
 * the least sum(w f^2) on a free set spanning R^n (lam its multiplier); 1 not attainable; 2 not,
 * and f already the stage-2 answer. strict: thrusters every least-squares solution has on a bound */
static int qv_stage1(const double *tau, double *f, double tol_r, qv_alloc_work *W)
{
    const int maxit = 10 * QV_K + 10;
    int it = 0, first = 1, independent = 0, spanned = 0, j, unique;
    double rn;
    for (j = 0; j < QV_K; ++j) {
        W->free_[j] = qv_f_min[j] < f[j] && f[j] < qv_f_max[j];
        W->excl[j] = 0;
        W->strict[j] = 0;
    }
    while (it < maxit) {
        int last = -1;
        double g_last = 0.0, tn;
        if (!first) {
            int bi = -1;
            double best = 0.0;
            rn = qv_residual(tau, f, W->r);
            if (rn <= tol_r)
                return spanned ? 3 : 0;
            for (j = 0; j < QV_K; ++j) {  /* most violated sign condition of g = T^T r among the fixed */
                double g;
                if (W->free_[j] || W->excl[j] || qv_f_min[j] >= qv_f_max[j])
                    continue;
                g = qv_multiplier(W->r, j, &tn);
                if ((g > QV_MULT_RTOL * tn * rn && f[j] < qv_f_max[j])
                    || (g < -QV_MULT_RTOL * tn * rn && f[j] > qv_f_min[j])) {
                    if (fabs(g) / tn > best) {
                        best = fabs(g) / tn;
                        bi = j;
                    }
                }
            }
            if (bi < 0)
                break;  /* every multiplier has the right sign: f is a least-squares solution */
            W->free_[bi] = 1;
            last = bi;
            g_last = qv_multiplier(W->r, bi, &tn);
        }
        first = 0;
        while (it < maxit) {  /* the free least-squares target, approached until no bound blocks */
            int nfree = 0, spans, rank, blk;
            double alpha;
            ++it;
            qv_fixed_rhs(tau, f, W->free_, W->c);
            for (j = 0; j < QV_K; ++j)
                if (W->free_[j])
                    ++nfree;
            spans = nfree >= QV_N && qv_min_norm_chol(W->c, W->free_, W->A, W->piv, W->b, W->b + QV_MM, W->beta,
                                                      W->z, W->lam);
            rank = spans ? QV_N : qv_ls_free(W->c, W->free_, W->A, W->V, W->beta, W->piv, W->b, W->z);
            if (last >= 0) {
                if ((W->z[last] - f[last]) * g_last <= 0.0) {  /* released but does not move inward */
                    W->free_[last] = 0;
                    W->excl[last] = 1;
                    independent = 0;
                    break;
                }
                last = -1;
            }
            alpha = qv_ratio_test(f, W->z, W->free_, &blk);
            if (blk < 0) {  /* the target is feasible: take it, and check the multipliers again */
                for (j = 0; j < QV_K; ++j) {
                    W->excl[j] = 0;
                    if (W->free_[j])
                        f[j] = W->z[j];
                }
                independent = rank == nfree;
                spanned = spans;
                break;
            }
            for (j = 0; j < QV_K; ++j) {  /* step to the first bound; who reaches a bound is fixed there */
                if (W->free_[j]) {
                    if (j == blk) {
                        f[j] = W->z[j] < qv_f_min[j] ? qv_f_min[j] : qv_f_max[j];
                        W->free_[j] = 0;
                        continue;
                    }
                    f[j] += alpha * (W->z[j] - f[j]);
                    if (f[j] <= qv_f_min[j]) {
                        f[j] = qv_f_min[j];
                        W->free_[j] = 0;
                    } else if (f[j] >= qv_f_max[j]) {
                        f[j] = qv_f_max[j];
                        W->free_[j] = 0;
                    }
                }
            }
            if (alpha > 0.0)
                for (j = 0; j < QV_K; ++j)
                    W->excl[j] = 0;
        }
    }
    rn = qv_residual(tau, f, W->r);
    if (rn <= tol_r)
        return 0;
    unique = independent;
    for (j = 0; j < QV_K; ++j)
        if (!W->free_[j]) {
            double tn;
            const double g = qv_multiplier(W->r, j, &tn);
            W->strict[j] = fabs(g) > QV_STRICT_RTOL * tn * rn && (f[j] <= qv_f_min[j] || f[j] >= qv_f_max[j]);
            if (!W->strict[j] && qv_f_min[j] < qv_f_max[j])
                unique = 0;
        }
    return unique ? 2 : 1;
}

/* stage 2: least sum(w f^2) with T f = y over the box, from the feasible f (in place); strict stay
 * fixed. start: 0 every movable thruster free; 1 the same, the first target the fast path's f0;
 * 2 the free set as given, f and lam its subproblem's solution (stage 1's outcome 3) */
static void qv_stage2(const double *y, double *f, int start, qv_alloc_work *W)
{
    const int maxit = 10 * QV_K + 10;
    double scale = 0.0, thr, s_last = 0.0;
    int j, i, it, last = -1;
    for (j = 0; j < QV_K; ++j) {
        if (start != 2)
            W->free_[j] = qv_f_min[j] < qv_f_max[j] && !W->strict[j];
        W->excl[j] = 0;
    }
    for (j = 0; j < QV_K; ++j)
        scale = qv_maxd(scale, qv_w[j] * qv_maxd(fabs(qv_f_min[j]), fabs(qv_f_max[j])));
    thr = QV_MULT_RTOL * scale;
    for (it = 0; it < maxit; ++it) {
        int blk, moved = 0, bi = -1;
        double alpha, best;
        if (it == 0 && start == 1) {
            for (j = 0; j < QV_K; ++j)
                W->z[j] = W->f0[j];
        } else if (it == 0 && start == 2) {
            for (j = 0; j < QV_K; ++j)
                W->z[j] = f[j];
        } else {
            qv_fixed_rhs(y, f, W->free_, W->c);
            qv_min_norm(W->c, W->free_, W->A, W->V, W->beta, W->piv, W->b, W->z, W->lam);
        }
        if (last >= 0) {
            if ((W->z[last] - f[last]) * s_last <= 0.0) {  /* released but does not move inward: keep it */
                W->free_[last] = 0;
                W->excl[last] = 1;
                last = -1;
                continue;
            }
            last = -1;
        }
        alpha = qv_ratio_test(f, W->z, W->free_, &blk);
        if (blk >= 0) {  /* step to the first bound on the way, which joins the working set */
            for (j = 0; j < QV_K; ++j)
                if (W->free_[j] && j != blk)
                    f[j] = qv_mind(qv_maxd(f[j] + alpha * (W->z[j] - f[j]), qv_f_min[j]), qv_f_max[j]);
            f[blk] = W->z[blk] < qv_f_min[blk] ? qv_f_min[blk] : qv_f_max[blk];
            W->free_[blk] = 0;
            if (alpha > 0.0)
                for (j = 0; j < QV_K; ++j)
                    W->excl[j] = 0;
            continue;
        }
        for (j = 0; j < QV_K; ++j)
            if (W->free_[j]) {
                if (W->z[j] != f[j])
                    moved = 1;
                f[j] = W->z[j];
            }
        if (moved)
            for (j = 0; j < QV_K; ++j)
                W->excl[j] = 0;
        best = thr;
        for (j = 0; j < QV_K; ++j) {  /* KKT: mu_j = w_j f_j - t_j^T lam >= 0 at f_min, <= 0 at f_max */
            double mu;
            if (W->free_[j] || W->excl[j] || W->strict[j] || qv_f_min[j] >= qv_f_max[j])
                continue;
            mu = qv_w[j] * f[j];
            for (i = 0; i < QV_N; ++i)
                mu -= QV_TM(i, j) * W->lam[i];
            if (f[j] <= qv_f_min[j])
                mu = -mu;
            if (mu > best) {
                best = mu;
                bi = j;
            }
        }
        if (bi < 0)
            return;
        W->free_[bi] = 1;
        last = bi;
        s_last = f[bi] <= qv_f_min[bi] ? 1.0 : -1.0;
    }
}

static double qv_attain_tol(const double *tau)
{
    double s = 0.0, t2 = 0.0;
    int i, j;
    for (j = 0; j < QV_K; ++j) {
        double tn = 0.0;
        for (i = 0; i < QV_N; ++i)
            tn += QV_TM(i, j) * QV_TM(i, j);
        s += sqrt(tn) * qv_maxd(fabs(qv_f_min[j]), fabs(qv_f_max[j]));
    }
    for (i = 0; i < QV_N; ++i)
        t2 += tau[i] * tau[i];
    return QV_ATTAIN_RTOL * (sqrt(t2) + s);
}

/* exact allocation (allocate_qp): 0 if tau is attainable (T f = tau), else 1 */
static int qv_allocate_qp(const double *tau, double *f, qv_alloc_work *W)
{
    const double tol_r = qv_attain_tol(tau);
    int movable = 1, inside = 1, outcome, i, j;
    for (j = 0; j < QV_K; ++j) {  /* fast path, and stage 1's start: the weighted minimum-norm f */
        W->free_[j] = 1;
        movable = movable && qv_f_min[j] < qv_f_max[j];
    }
    qv_min_norm(tau, W->free_, W->A, W->V, W->beta, W->piv, W->b, W->z, W->lam);
    for (j = 0; j < QV_K; ++j) {
        if (W->z[j] < qv_f_min[j] || W->z[j] > qv_f_max[j])
            inside = 0;
        W->f0[j] = W->z[j];
        f[j] = qv_mind(qv_maxd(W->z[j], qv_f_min[j]), qv_f_max[j]);
    }
    if (inside && qv_residual(tau, f, W->r) <= tol_r)
        return 0;
    outcome = qv_stage1(tau, f, tol_r, W);
    if (outcome == 2)
        return 1;
    if (outcome == 0 || outcome == 3) {
        for (i = 0; i < QV_N; ++i)
            W->y[i] = tau[i];
    } else {
        for (i = 0; i < QV_N; ++i) {
            double s = 0.0;
            for (j = 0; j < QV_K; ++j)
                s += QV_TM(i, j) * f[j];
            W->y[i] = s;
        }
    }
    qv_stage2(W->y, f, outcome == 3 ? 2 : (outcome == 0 && movable && !inside ? 1 : 0), W);
    return qv_residual(tau, f, W->r) <= tol_r ? 0 : 1;
}

/* clipped weighted pseudo-inverse (allocate_pinv): 0 if T f = tau after clipping, else 1 */
static int qv_allocate_pinv(const double *tau, double *f, qv_alloc_work *W)
{
    int j;
    for (j = 0; j < QV_K; ++j)
        W->free_[j] = 1;
    qv_min_norm(tau, W->free_, W->A, W->V, W->beta, W->piv, W->b, W->z, W->lam);
    for (j = 0; j < QV_K; ++j)
        f[j] = qv_mind(qv_maxd(W->z[j], qv_f_min[j]), qv_f_max[j]);
    return qv_residual(tau, f, W->r) <= qv_attain_tol(tau) ? 0 : 1;
}

/* f_cmd = the allocation of tau (the kernel's allocate_into); 0: T f = tau, 1: not attainable */
static int qv_allocate(const double *tau, double *f)
{
    qv_alloc_work W;
    if (qv_alloc_method == 1)
        return qv_allocate_pinv(tau, f, &W);
    return qv_allocate_qp(tau, f, &W);
}
