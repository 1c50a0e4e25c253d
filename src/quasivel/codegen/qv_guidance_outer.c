/* The outer loop of quasivel.guidance.outer_loop as C, one form per section; quasivel.codegen.c_guidance
 * copies the scenario's form into qv_guidance.c (a section runs from its "@@ name" line to the next).
 * Not compiled on its own.
 */

/* @@ euler6: 6 DOF, Euler angles: R = Rzyx, T = Tzyx (Fossen 2011, eqs. 2.18, 2.28) */
/* outer_loop.outer_loop (G1)-(G2), 6 DOF, Euler angles: nu_d = J^-1 w, w = eta_d_dot - K_p e */
static int qv_g_outer_loop(const double eta[6], const double nu[6], const double eta_d[6], const double ed[6],
                           const double edd[6], double nu_d[6], double nu_d_dot[6])
{
    double w[6], w_dot[6], eta_dot[6], R[3][3], Ti[3][3], Tid[3][3], v_d[3];
    double cphi = cos(eta[3]), sphi = sin(eta[3]), cth = cos(eta[4]), sth = sin(eta[4]);
    double cpsi = cos(eta[5]), spsi = sin(eta[5]), tth;
    const double *om = nu + 3;
    int i, j;
    if (fabs(cth) < QV_G_PITCH_MARGIN) return QV_G_ERR_SINGULAR;  /* Tzyx: pitch +-90 deg */
    tth = tan(eta[4]);
    for (i = 0; i < 6; ++i) {
        double e = eta[i] - eta_d[i];
        if (i >= 3) e = qv_g_wrap(e);
        w[i] = ed[i] - qv_g_K_p[i] * e;
    }
    R[0][0] = cpsi * cth; R[0][1] = -spsi * cphi + cpsi * sth * sphi; R[0][2] = spsi * sphi + cpsi * cphi * sth;
    R[1][0] = spsi * cth; R[1][1] = cpsi * cphi + sphi * sth * spsi;  R[1][2] = -cpsi * sphi + sth * spsi * cphi;
    R[2][0] = -sth;       R[2][1] = cth * sphi;                       R[2][2] = cth * cphi;
    for (i = 0; i < 3; ++i) eta_dot[i] = R[i][0] * nu[0] + R[i][1] * nu[1] + R[i][2] * nu[2];
    eta_dot[3] = om[0] + sphi * tth * om[1] + cphi * tth * om[2];
    eta_dot[4] = cphi * om[1] - sphi * om[2];
    eta_dot[5] = sphi / cth * om[1] + cphi / cth * om[2];
    for (i = 0; i < 6; ++i) w_dot[i] = edd[i] - qv_g_K_p[i] * (eta_dot[i] - ed[i]);
    /* T^-1 and its derivative along Theta_dot (outer_loop.T_inv, _T_inv_dot) */
    Ti[0][0] = 1.0; Ti[0][1] = 0.0;   Ti[0][2] = -sth;
    Ti[1][0] = 0.0; Ti[1][1] = cphi;  Ti[1][2] = cth * sphi;
    Ti[2][0] = 0.0; Ti[2][1] = -sphi; Ti[2][2] = cth * cphi;
    Tid[0][0] = 0.0; Tid[0][1] = 0.0;                Tid[0][2] = -cth * eta_dot[4];
    Tid[1][0] = 0.0; Tid[1][1] = -sphi * eta_dot[3]; Tid[1][2] = -sth * eta_dot[4] * sphi + cth * cphi * eta_dot[3];
    Tid[2][0] = 0.0; Tid[2][1] = -cphi * eta_dot[3]; Tid[2][2] = -sth * eta_dot[4] * cphi - cth * sphi * eta_dot[3];
    for (i = 0; i < 3; ++i) {
        v_d[i] = R[0][i] * w[0] + R[1][i] * w[1] + R[2][i] * w[2];  /* R^T w_p */
        nu_d[3 + i] = Ti[i][0] * w[3] + Ti[i][1] * w[4] + Ti[i][2] * w[5];
    }
    for (i = 0; i < 3; ++i) {
        double rt = R[0][i] * w_dot[0] + R[1][i] * w_dot[1] + R[2][i] * w_dot[2];
        double td = 0.0;
        for (j = 0; j < 3; ++j) td += Tid[i][j] * w[3 + j] + Ti[i][j] * w_dot[3 + j];
        nu_d[i] = v_d[i];
        nu_d_dot[3 + i] = td;
        nu_d_dot[i] = rt;
    }
    /* -S(omega) v_d = -(omega x v_d): d/dt R^T = -S(omega) R^T */
    nu_d_dot[0] -= om[1] * v_d[2] - om[2] * v_d[1];
    nu_d_dot[1] -= om[2] * v_d[0] - om[0] * v_d[2];
    nu_d_dot[2] -= om[0] * v_d[1] - om[1] * v_d[0];
    return QV_G_OK;
}

/* @@ plane3: 3 DOF, both planes (QV_G_SIGN 1: horizontal, R(psi); -1: vertical, J(theta)) */
/* outer_loop.outer_loop (G1)-(G2) in the plane: nu_d = J^T w, nu_d_dot = nu_3 dJ^T/da w + J^T w_dot */
static int qv_g_outer_loop(const double eta[3], const double nu[3], const double eta_d[3], const double ed[3],
                           const double edd[3], double nu_d[3], double nu_d_dot[3])
{
    const double sg = @SIGN@;  /* 1: horizontal plane, R(psi); -1: vertical plane, J(theta) */
    double c = cos(eta[2]), s = sin(eta[2]), w[3], w_dot[3], eta_dot[3];
    int i;
    for (i = 0; i < 3; ++i) {
        double e = eta[i] - eta_d[i];
        if (i == 2) e = qv_g_wrap(e);
        w[i] = ed[i] - qv_g_K_p[i] * e;
    }
    eta_dot[0] = c * nu[0] - sg * s * nu[1];
    eta_dot[1] = sg * s * nu[0] + c * nu[1];
    eta_dot[2] = nu[2];
    for (i = 0; i < 3; ++i) w_dot[i] = edd[i] - qv_g_K_p[i] * (eta_dot[i] - ed[i]);
    nu_d[0] = c * w[0] + sg * s * w[1];
    nu_d[1] = -sg * s * w[0] + c * w[1];
    nu_d[2] = w[2];
    nu_d_dot[0] = nu[2] * (-s * w[0] + sg * c * w[1]) + (c * w_dot[0] + sg * s * w_dot[1]);
    nu_d_dot[1] = nu[2] * (-sg * c * w[0] - s * w[1]) + (-sg * s * w_dot[0] + c * w_dot[1]);
    nu_d_dot[2] = w_dot[2];
    return QV_G_OK;
}

/* @@ quaternion6: 6 DOF, unit quaternion (Fossen 2011, eqs. 2.72, 2.83-2.85) */
static void qv_g_quat_from_euler(double phi, double theta, double psi, double q[4])
{
    double cf = cos(0.5 * phi), sf = sin(0.5 * phi), ct = cos(0.5 * theta), st = sin(0.5 * theta);
    double cp = cos(0.5 * psi), sp = sin(0.5 * psi);
    q[0] = cf * ct * cp + sf * st * sp;
    q[1] = sf * ct * cp - cf * st * sp;
    q[2] = cf * st * cp + sf * ct * sp;
    q[3] = cf * ct * sp - sf * st * cp;
}

static void qv_g_rquat(const double q[4], double R[3][3])
{
    double S[3][3];
    int i, j;
    S[0][0] = 0.0;   S[0][1] = -q[3]; S[0][2] = q[2];
    S[1][0] = q[3];  S[1][1] = 0.0;   S[1][2] = -q[1];
    S[2][0] = -q[2]; S[2][1] = q[1];  S[2][2] = 0.0;
    for (i = 0; i < 3; ++i) {
        for (j = 0; j < 3; ++j) {
            double ss = S[i][0] * S[0][j] + S[i][1] * S[1][j] + S[i][2] * S[2][j];
            R[i][j] = ((i == j) ? 1.0 : 0.0) + 2.0 * q[0] * S[i][j] + 2.0 * ss;
        }
    }
}

/* a x b */
static void qv_g_cross(const double a[3], const double b[3], double c[3])
{
    c[0] = a[1] * b[2] - a[2] * b[1];
    c[1] = a[2] * b[0] - a[0] * b[2];
    c[2] = a[0] * b[1] - a[1] * b[0];
}

/* outer_loop.outer_loop_quaternion (G1q)-(G2q): nothing divides by cos theta */
static int qv_g_outer_loop(const double eta[6], const double nu[6], const double eta_d[6], const double ed[6],
                           const double edd[6], double nu_d[6], double nu_d_dot[6])
{
    double q[4], qd[4], qe[4], R[3][3], Re[3][3], Ti[3][3], Tid[3][3], w_p[3], w_dot[3], v_d[3];
    double om_r[3], om_r_dot[3], om_rb[3], om_e[3], eps_dot[3], c[3], s;
    double cf = cos(eta_d[3]), sf = sin(eta_d[3]), ct = cos(eta_d[4]), st = sin(eta_d[4]);
    const double *om = nu + 3, *eps = qe + 1;
    int i, j;
    qv_g_quat_from_euler(eta[3], eta[4], eta[5], q);
    qv_g_rquat(q, R);
    for (i = 0; i < 3; ++i) {
        double p_dot = R[i][0] * nu[0] + R[i][1] * nu[1] + R[i][2] * nu[2];
        w_p[i] = ed[i] - qv_g_K_p[i] * (eta[i] - eta_d[i]);
        w_dot[i] = edd[i] - qv_g_K_p[i] * (p_dot - ed[i]);
    }
    for (i = 0; i < 3; ++i) {
        v_d[i] = R[0][i] * w_p[0] + R[1][i] * w_p[1] + R[2][i] * w_p[2];
        nu_d_dot[i] = R[0][i] * w_dot[0] + R[1][i] * w_dot[1] + R[2][i] * w_dot[2];
    }
    qv_g_cross(om, v_d, c);
    for (i = 0; i < 3; ++i) {
        nu_d[i] = v_d[i];
        nu_d_dot[i] -= c[i];
    }
    /* the desired frame's body rate omega_r = T(Theta_d)^-1 Theta_d_dot and its derivative */
    Ti[0][0] = 1.0; Ti[0][1] = 0.0; Ti[0][2] = -st;
    Ti[1][0] = 0.0; Ti[1][1] = cf;  Ti[1][2] = ct * sf;
    Ti[2][0] = 0.0; Ti[2][1] = -sf; Ti[2][2] = ct * cf;
    Tid[0][0] = 0.0; Tid[0][1] = 0.0;          Tid[0][2] = -ct * ed[4];
    Tid[1][0] = 0.0; Tid[1][1] = -sf * ed[3];  Tid[1][2] = -st * ed[4] * sf + ct * cf * ed[3];
    Tid[2][0] = 0.0; Tid[2][1] = -cf * ed[3];  Tid[2][2] = -st * ed[4] * cf - ct * sf * ed[3];
    for (i = 0; i < 3; ++i) {
        om_r[i] = 0.0;
        om_r_dot[i] = 0.0;
        for (j = 0; j < 3; ++j) {
            om_r[i] += Ti[i][j] * ed[3 + j];
            om_r_dot[i] += Tid[i][j] * ed[3 + j];
        }
        om_r_dot[i] += Ti[i][0] * edd[3] + Ti[i][1] * edd[4] + Ti[i][2] * edd[5];
    }
    /* q_e = q_d^* (x) q */
    qv_g_quat_from_euler(eta_d[3], eta_d[4], eta_d[5], qd);
    qd[1] = -qd[1]; qd[2] = -qd[2]; qd[3] = -qd[3];
    qv_g_cross(qd + 1, q + 1, c);
    qe[0] = qd[0] * q[0] - (qd[1] * q[1] + qd[2] * q[2] + qd[3] * q[3]);
    for (i = 0; i < 3; ++i) qe[1 + i] = qd[0] * q[1 + i] + q[0] * qd[1 + i] + c[i];
    s = qe[0] >= 0.0 ? 1.0 : -1.0;
    qv_g_rquat(qe, Re);
    for (i = 0; i < 3; ++i) {
        om_rb[i] = Re[0][i] * om_r[0] + Re[1][i] * om_r[1] + Re[2][i] * om_r[2];  /* R(q_e)^T omega_r */
        om_e[i] = om[i] - om_rb[i];
    }
    qv_g_cross(eps, om_e, c);
    for (i = 0; i < 3; ++i) eps_dot[i] = 0.5 * (qe[0] * om_e[i] + c[i]);
    qv_g_cross(om, om_rb, c);
    for (i = 0; i < 3; ++i) {
        double rt = Re[0][i] * om_r_dot[0] + Re[1][i] * om_r_dot[1] + Re[2][i] * om_r_dot[2];
        nu_d[3 + i] = om_rb[i] - 2.0 * qv_g_K_p[3 + i] * s * eps[i];
        nu_d_dot[3 + i] = -c[i] + rt - 2.0 * qv_g_K_p[3 + i] * s * eps_dot[i];
    }
    return QV_G_OK;
}
