"""The form-dependent parts of the generated C plant (:mod:`quasivel.codegen.c_plant`), by form of the model.

Each snippet is the compiled kernel's plant (:func:`quasivel.engine._kernel_plant.derivatives_v`) for one
variant, transcribed term for term and in its order:

* the kinematics ``eta_dot = J(eta) nu`` with the restoring forces ``rhs += g(eta)`` (:func:`kinematics_c`):
  6 DOF with zyx Euler angles (``R_zyx``, ``T_zyx``, eq. 4.6), the horizontal plane (``R(psi)``, no g),
  the vertical plane ``eta = [x, z, theta]``, ``nu = [u, w, q]`` (``add_restoring_vertical``);
* the body-fixed current ``nu_c`` and its rate (:func:`body_current_c`, the kernel's ``body_current``);
* with a unit quaternion (the kernel's Q6, ``x = [p, q, nu]``): ``p_dot = R(q) nu1`` (eq. 2.83),
  ``q_dot = 1/2 q (x) [0, omega]`` (eq. 2.85), g from R(q) (eq. 4.5, ``add_restoring_R``), and the
  conversions between the state and the pose with Euler angles the FMU's variables hold
  (:func:`attitude_c`: the kernel's ``quaternion_state``, ``euler_view`` and ``measure``).

The snippets read ``x`` (the state ``[eta, nu]``), ``v`` (nu), ``vc`` (the NED current and its rate) and the
constants ``qvp_W``, ``qvp_B``, ``qvp_xg`` ... of ``qv_plant.c``, and write ``rhs``, ``dx``, ``nuc``, ``nucd``.
"""

from __future__ import annotations

__all__ = ["form", "kinematics_c", "body_current_c", "has_restoring", "attitude_c"]


def form(n: int, plane=None) -> str:
    """The plant's form: ``"6"``, ``"horizontal"`` or ``"vertical"``.

    Parameters
    ----------
    n : int
        Degrees of freedom, 6 or 3.
    plane : {None, "horizontal", "vertical"}
        The vehicle's plane (3 DOF); None is the horizontal plane.
    """
    if n == 6:
        return "6"
    if plane not in (None, "horizontal", "vertical"):
        raise ValueError(f"plane must be None, 'horizontal' or 'vertical', got {plane!r}")
    return "vertical" if plane == "vertical" else "horizontal"


def has_restoring(n: int, plane=None) -> bool:
    """Whether the plant has a g(eta), and so the constants W, B, r_g, r_b (6 DOF, the vertical plane).

    Parameters
    ----------
    n : int
    plane : {None, "horizontal", "vertical"}
    """
    return form(n, plane) != "horizontal"


def kinematics_c(n: int, plane=None) -> str:
    """C for ``rhs += g(eta)`` and ``dx[:ne] = J(eta) nu`` (6 DOF: returns QVP_ERR_SINGULAR at the pitch singularity).

    Parameters
    ----------
    n : int
    plane : {None, "horizontal", "vertical", "quaternion"}
        The plane (3 DOF), or ``"quaternion"``: 6 DOF with a unit quaternion.
    """
    return _KINEMATICS["quaternion" if plane == "quaternion" else form(n, plane)]


def body_current_c(n: int, plane=None) -> str:
    """C for ``nuc`` and ``nucd``, the body-fixed current and its rate, from ``vc`` and the state.

    Parameters
    ----------
    n : int
    plane : {None, "horizontal", "vertical", "quaternion"}
    """
    return _BODY_CURRENT["quaternion" if plane == "quaternion" else form(n, plane)]


def attitude_c(quaternion: bool) -> str:
    """C for ``qv_plant_state``, ``qv_plant_view`` and ``qv_plant_measure`` (the contract of ``qv_plant.h``).

    Parameters
    ----------
    quaternion : bool
        The state holds a unit quaternion (else ``x = [eta, nu]`` itself, and the three are copies).
    """
    return _ATTITUDE_Q if quaternion else _ATTITUDE_EULER


#: Rzyx of the Euler angles at ``x[3..5]`` (Fossen 2011, eq. 2.18), the kernel's rotation_euler.
_R_EULER = """\
        const double sphi = sin(x[3]), cphi = cos(x[3]);
        const double sth = sin(x[4]), cth = cos(x[4]);
        const double spsi = sin(x[5]), cpsi = cos(x[5]);
        R[0] = cpsi * cth;
        R[1] = -spsi * cphi + cpsi * sth * sphi;
        R[2] = spsi * sphi + cpsi * cphi * sth;
        R[3] = spsi * cth;
        R[4] = cpsi * cphi + sphi * sth * spsi;
        R[5] = -cpsi * sphi + sth * spsi * cphi;
        R[6] = -sth;
        R[7] = cth * sphi;
        R[8] = cth * cphi;
"""

#: R^T v_c and its rate, from ``R`` (6 DOF); the frame of R is the template's one difference.
_BODY_CURRENT_6 = """\
    {{
        /* nu_c = [R^T v_c; 0], nu_c_dot = [-S(omega) R^T v_c + R^T v_c_dot; 0], R = {name} */
        double R[9];
{R}        for (i = 0; i < 3; ++i) {{
            double c1 = 0.0, c2 = 0.0;
            for (j = 0; j < 3; ++j) {{
                c1 += R[3 * j + i] * vc[j];
                c2 += R[3 * j + i] * vc[3 + j];
            }}
            nuc[i] = c1;
            nucd[i] = c2;
            nuc[3 + i] = 0.0;
            nucd[3 + i] = 0.0;
        }}
        nucd[0] += -(v[4] * nuc[2] - v[5] * nuc[1]);
        nucd[1] += -(v[5] * nuc[0] - v[3] * nuc[2]);
        nucd[2] += -(v[3] * nuc[1] - v[4] * nuc[0]);
    }}
"""

#: The body-fixed current nu_c and its rate (Fossen 2011, Sec. 10.3; the kernel's body_current).
_BODY_CURRENT = {
    "6": _BODY_CURRENT_6.format(name="Rzyx (eq. 2.18)", R=_R_EULER),
    "horizontal": """\
    {
        /* nu_c = R(psi)^T [v_N, v_E], its rate with omega = r (eq. 2.40) */
        const double c = cos(x[2]), s = sin(x[2]);
        nuc[0] = c * vc[0] + s * vc[1];
        nuc[1] = -s * vc[0] + c * vc[1];
        nuc[2] = 0.0;
        nucd[0] = c * vc[3] + s * vc[4] + v[2] * nuc[1];
        nucd[1] = -s * vc[3] + c * vc[4] - v[2] * nuc[0];
        nucd[2] = 0.0;
    }
""",
    "vertical": """\
    {
        /* nu_c = [[c, -s], [s, c]] [v_N, v_D] (the inverse of the kinematics' rotation), its rate with omega = q */
        const double c = cos(x[2]), s = sin(x[2]);
        nuc[0] = c * vc[0] - s * vc[2];
        nuc[1] = s * vc[0] + c * vc[2];
        nuc[2] = 0.0;
        nucd[0] = c * vc[3] - s * vc[5] - v[2] * nuc[1];
        nucd[1] = s * vc[3] + c * vc[5] + v[2] * nuc[0];
        nucd[2] = 0.0;
    }
""",
}


_KINEMATICS = {
    "6": """\
    {
        const double sphi = sin(x[3]), cphi = cos(x[3]);
        const double sth = sin(x[4]), cth = cos(x[4]);
        const double spsi = sin(x[5]), cpsi = cos(x[5]);
        const double WB = qvp_W - qvp_B;
        const double u = x[6], vv = x[7], w = x[8], p = x[9], q = x[10], r = x[11];
        double icth;
        if (fabs(cth) < QVP_COS_MIN)
            return QVP_ERR_SINGULAR;
        /* + g(eta) (Fossen 2011, eq. 4.6) */
        rhs[0] += WB * sth;
        rhs[1] += -WB * cth * sphi;
        rhs[2] += -WB * cth * cphi;
        rhs[3] += -(qvp_yg * qvp_W - qvp_yb * qvp_B) * cth * cphi + (qvp_zg * qvp_W - qvp_zb * qvp_B) * cth * sphi;
        rhs[4] += (qvp_zg * qvp_W - qvp_zb * qvp_B) * sth + (qvp_xg * qvp_W - qvp_xb * qvp_B) * cth * cphi;
        rhs[5] += -(qvp_xg * qvp_W - qvp_xb * qvp_B) * cth * sphi - (qvp_yg * qvp_W - qvp_yb * qvp_B) * sth;
        /* eta_dot = R_zyx nu1 (Fossen 2011, eq. 2.18) and T_zyx nu2 (eq. 2.28) */
        dx[0] = cpsi * cth * u + (-spsi * cphi + cpsi * sth * sphi) * vv + (spsi * sphi + cpsi * cphi * sth) * w;
        dx[1] = spsi * cth * u + (cpsi * cphi + sphi * sth * spsi) * vv + (-cpsi * sphi + sth * spsi * cphi) * w;
        dx[2] = -sth * u + cth * sphi * vv + cth * cphi * w;
        icth = 1.0 / cth;
        dx[3] = p + (sphi * q + cphi * r) * sth * icth;
        dx[4] = cphi * q - sphi * r;
        dx[5] = (sphi * q + cphi * r) * icth;
    }
""",
    "horizontal": """\
    {
        /* eta_dot = R(psi) nu (Fossen 2011, eq. 2.40) */
        const double spsi = sin(x[2]), cpsi = cos(x[2]);
        dx[0] = cpsi * x[3] - spsi * x[4];
        dx[1] = spsi * x[3] + cpsi * x[4];
        dx[2] = x[5];
    }
""",
    "vertical": """\
    {
        /* + g(eta) of the vertical plane: rows u, w, q of eq. 4.6 at phi = 0, eta = [x, z, theta] */
        const double sth = sin(x[2]), cth = cos(x[2]);
        const double WB = qvp_W - qvp_B;
        rhs[0] += WB * sth;
        rhs[1] += -WB * cth;
        rhs[2] += (qvp_zg * qvp_W - qvp_zb * qvp_B) * sth + (qvp_xg * qvp_W - qvp_xb * qvp_B) * cth;
        /* [x_dot, z_dot] = [[c, s], [-s, c]] [u, w], theta_dot = q */
        dx[0] = cth * x[3] + sth * x[4];
        dx[1] = -sth * x[3] + cth * x[4];
        dx[2] = x[5];
    }
""",
}


#: R(q) of the unit quaternion at ``{q}[0..3]`` (Fossen 2011, eq. 2.72, scalar first), the kernel's rotation_quat.
_R_QUAT = """\
        const double qw = {q}[0], e1 = {q}[1], e2 = {q}[2], e3 = {q}[3];
        R[0] = 1.0 - 2.0 * (e2 * e2 + e3 * e3);
        R[1] = 2.0 * (e1 * e2 - e3 * qw);
        R[2] = 2.0 * (e1 * e3 + e2 * qw);
        R[3] = 2.0 * (e1 * e2 + e3 * qw);
        R[4] = 1.0 - 2.0 * (e1 * e1 + e3 * e3);
        R[5] = 2.0 * (e2 * e3 - e1 * qw);
        R[6] = 2.0 * (e1 * e3 - e2 * qw);
        R[7] = 2.0 * (e2 * e3 + e1 * qw);
        R[8] = 1.0 - 2.0 * (e1 * e1 + e2 * e2);
"""

_KINEMATICS["quaternion"] = """\
    {
        double R[9];
""" + _R_QUAT.format(q="(x + 3)") + """\
        {
            /* + g from R(q) (Fossen 2011, eq. 4.5): -[(W - B) k; (W r_g - B r_b) x k], k = R^T e_3 */
            const double k1 = R[6], k2 = R[7], k3 = R[8];
            const double WB = qvp_W - qvp_B;
            const double ax = qvp_W * qvp_xg - qvp_B * qvp_xb, ay = qvp_W * qvp_yg - qvp_B * qvp_yb;
            const double az = qvp_W * qvp_zg - qvp_B * qvp_zb;
            const double p = x[10], q = x[11], r = x[12];
            rhs[0] += -WB * k1;
            rhs[1] += -WB * k2;
            rhs[2] += -WB * k3;
            rhs[3] += -(ay * k3 - az * k2);
            rhs[4] += -(az * k1 - ax * k3);
            rhs[5] += -(ax * k2 - ay * k1);
            for (i = 0; i < 3; ++i)  /* p_dot = R(q) nu1 (Fossen 2011, eq. 2.83) */
                dx[i] = R[3 * i] * x[7] + R[3 * i + 1] * x[8] + R[3 * i + 2] * x[9];
            /* q_dot = 1/2 q (x) [0, omega] (Fossen 2011, eq. 2.85) */
            dx[3] = 0.5 * (-e1 * p - e2 * q - e3 * r);
            dx[4] = 0.5 * (qw * p - e3 * q + e2 * r);
            dx[5] = 0.5 * (e3 * p + qw * q - e1 * r);
            dx[6] = 0.5 * (-e2 * p + e1 * q + qw * r);
        }
    }
"""

_BODY_CURRENT["quaternion"] = _BODY_CURRENT_6.format(name="R(q) (eq. 2.72)", R=_R_QUAT.format(q="(x + 3)"))

_ATTITUDE_EULER = """\

/* x = [eta, nu] itself */
void qv_plant_state(const double eta[QVP_N], const double nu[QVP_N], double x[QVP_NX])
{
    int i;
    for (i = 0; i < QVP_N; ++i) {
        x[i] = eta[i];
        x[QVP_N + i] = nu[i];
    }
}

void qv_plant_view(const double x[QVP_NX], double y[2 * QVP_N])
{
    int i;
    for (i = 0; i < 2 * QVP_N; ++i)
        y[i] = x[i];
}

void qv_plant_measure(const double x[QVP_NX], const double row[2 * QVP_N], double y[2 * QVP_N])
{
    int i;
    for (i = 0; i < 2 * QVP_N; ++i)
        y[i] = x[i] + row[i];
}
"""

_ATTITUDE_Q = """\

/* the zyx Euler angles of R into e[0..2], the kernel's euler_of_R */
static void qvp_euler_of_R(const double R[9], double e[3])
{
    e[0] = atan2(R[7], R[8]);
    e[1] = -asin(fmin(fmax(R[6], -1.0), 1.0));
    e[2] = atan2(R[3], R[0]);
}

/* x = [p, q(phi, theta, psi), nu] (Fossen 2011, Sec. 2.2.2; the kernel's quaternion_state) */
void qv_plant_state(const double eta[QVP_N], const double nu[QVP_N], double x[QVP_NX])
{
    const double cp = cos(eta[3] / 2), sp = sin(eta[3] / 2);
    const double ct = cos(eta[4] / 2), st = sin(eta[4] / 2);
    const double cy = cos(eta[5] / 2), sy = sin(eta[5] / 2);
    int i;
    for (i = 0; i < 3; ++i)
        x[i] = eta[i];
    x[3] = cp * ct * cy + sp * st * sy;
    x[4] = sp * ct * cy - cp * st * sy;
    x[5] = cp * st * cy + sp * ct * sy;
    x[6] = cp * ct * sy - sp * st * cy;
    for (i = 0; i < QVP_N; ++i)
        x[QVP_NE + i] = nu[i];
}

/* y = [p, the Euler angles of R(q), nu] (the kernel's euler_view) */
void qv_plant_view(const double x[QVP_NX], double y[2 * QVP_N])
{
    double R[9];
    int i;
    {
""" + _R_QUAT.format(q="(x + 3)") + """\
    }
    for (i = 0; i < 3; ++i)
        y[i] = x[i];
    qvp_euler_of_R(R, y + 3);
    for (i = 0; i < QVP_N; ++i)
        y[QVP_N + i] = x[QVP_NE + i];
}

/* y = [p + offsets, the Euler angles of q (x) q(angle offsets), nu + offsets] (the kernel's measure) */
void qv_plant_measure(const double x[QVP_NX], const double row[2 * QVP_N], double y[2 * QVP_N])
{
    const double hp = 0.5 * row[3], ht = 0.5 * row[4], hs = 0.5 * row[5];
    const double cp = cos(hp), sp = sin(hp), ct = cos(ht), st = sin(ht), cy = cos(hs), sy = sin(hs);
    const double d0 = cp * ct * cy + sp * st * sy, d1 = sp * ct * cy - cp * st * sy;
    const double d2 = cp * st * cy + sp * ct * sy, d3 = cp * ct * sy - sp * st * cy;
    const double q0 = x[3], q1 = x[4], q2 = x[5], q3 = x[6];
    double m[4], R[9];
    int i;
    m[0] = q0 * d0 - q1 * d1 - q2 * d2 - q3 * d3;
    m[1] = q0 * d1 + q1 * d0 + q2 * d3 - q3 * d2;
    m[2] = q0 * d2 - q1 * d3 + q2 * d0 + q3 * d1;
    m[3] = q0 * d3 + q1 * d2 - q2 * d1 + q3 * d0;
    {
""" + _R_QUAT.format(q="m") + """\
    }
    for (i = 0; i < 3; ++i)
        y[i] = x[i] + row[i];
    qvp_euler_of_R(R, y + 3);
    for (i = 0; i < QVP_N; ++i)
        y[QVP_N + i] = x[QVP_NE + i] + row[QVP_N + i];
}
"""
