"""The form-dependent parts of the generated C plant (:mod:`quasivel.codegen.c_plant`), by form of the model.

Each snippet is the compiled kernel's plant (:func:`quasivel.sim._kernel_plant.derivatives_v`) for one
variant, transcribed term for term and in its order:

* the kinematics ``eta_dot = J(eta) nu`` with the restoring forces ``rhs += g(eta)`` (:func:`kinematics_c`):
  6 DOF with zyx Euler angles (``R_zyx``, ``T_zyx``, eq. 4.6), the horizontal plane (``R(psi)``, no g),
  the vertical plane ``eta = [x, z, theta]``, ``nu = [u, w, q]`` (``add_restoring_vertical``);
* the body-fixed current ``nu_c`` and its rate (:func:`body_current_c`, the kernel's ``body_current``).

The snippets read ``x`` (the state ``[eta, nu]``), ``v`` (nu), ``vc`` (the NED current and its rate) and the
constants ``qvp_W``, ``qvp_B``, ``qvp_xg`` ... of ``qv_plant.c``, and write ``rhs``, ``dx``, ``nuc``, ``nucd``.
"""

from __future__ import annotations

__all__ = ["form", "kinematics_c", "body_current_c", "has_restoring"]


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
    """C for ``rhs += g(eta)`` and ``dx[:n] = J(eta) nu`` (6 DOF: returns QVP_ERR_SINGULAR at the pitch singularity).

    Parameters
    ----------
    n : int
    plane : {None, "horizontal", "vertical"}
    """
    return _KINEMATICS[form(n, plane)]


def body_current_c(n: int, plane=None) -> str:
    """C for ``nuc`` and ``nucd``, the body-fixed current and its rate, from ``vc`` and the state.

    Parameters
    ----------
    n : int
    plane : {None, "horizontal", "vertical"}
    """
    return _BODY_CURRENT[form(n, plane)]


#: The body-fixed current nu_c and its rate (Fossen 2011, Sec. 10.3; the kernel's body_current).
_BODY_CURRENT = {
    "6": """\
    {
        /* nu_c = [R^T v_c; 0], nu_c_dot = [-S(omega) R^T v_c + R^T v_c_dot; 0], R = Rzyx (eq. 2.18) */
        double R[9];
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
        for (i = 0; i < 3; ++i) {
            double c1 = 0.0, c2 = 0.0;
            for (j = 0; j < 3; ++j) {
                c1 += R[3 * j + i] * vc[j];
                c2 += R[3 * j + i] * vc[3 + j];
            }
            nuc[i] = c1;
            nucd[i] = c2;
            nuc[3 + i] = 0.0;
            nucd[3 + i] = 0.0;
        }
        nucd[0] += -(v[4] * nuc[2] - v[5] * nuc[1]);
        nucd[1] += -(v[5] * nuc[0] - v[3] * nuc[2]);
        nucd[2] += -(v[3] * nuc[1] - v[4] * nuc[0]);
    }
""",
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

