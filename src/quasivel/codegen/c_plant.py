"""The plant of a scenario as dependency-free C99: ``qv_plant.h`` and ``qv_plant.c``.

Fossen's model (1)-(2) of the simulated vehicle, with its constants baked in:

* kinetics ``M nu_dot + C(nu) nu + D(nu) nu + g(eta) = tau`` (Fossen 2011, eq. 7.190), with
  ``C(nu)`` from M (Thm. 3.2), ``D(nu) = D_lin + D_quad |nu|`` and the restoring forces
  ``g(eta)`` of eq. 4.6 (6 DOF);
* kinematics ``eta_dot = J(eta) nu`` with zyx Euler angles: ``R_zyx`` (eq. 2.18) and
  ``T_zyx`` (eq. 2.28) in 6 DOF, the yaw rotation in 3 DOF (surge, sway, yaw);
* the classical fixed-step RK4 of the package's simulator, tau held over the step.

The arithmetic is the compiled simulator's (:func:`quasivel.sim._kernel.derivatives_n` and its
RK4 in ``advance``) term for term and in the same order, so that one C step and one kernel step
agree to rounding (tests/test_fmu.py replays ``quasivel run``'s trajectory through it). The
state is ``x = [eta, nu]`` (2n); the kernel's third block, the integral z, belongs to the
controller. In a current (``current=True``) the kinetics are Fossen's (2011) eq. 10.1 in the
relative velocity ``nu_r = nu - nu_c``, ``M nu_dot = tau - C_RB(nu) nu - C_A(nu_r) nu_r -
D(nu_r) nu_r - g(eta) + M_A nu_c_dot``, with the NED current of ``qv_current.h``
(:mod:`quasivel.codegen.c_current`) at each RK4 stage's time, as the kernel's
``derivatives_v``. The contract::

    #define QVP_N 6                 /* degrees of freedom */
    #define QVP_DT 0.001            /* RK4 step (s) */
    #define QVP_CURRENT 0           /* 1: in the current of qv_current.h */
    int qv_plant_derivatives_at(const double x[2 * QVP_N], const double tau[QVP_N], double t,
                                double dx[2 * QVP_N]);
    int qv_plant_step_at(double x[2 * QVP_N], const double tau[QVP_N], double t, double t_next);
    /* in still water only (time-invariant): */
    int qv_plant_derivatives(const double x[2 * QVP_N], const double tau[QVP_N], double dx[2 * QVP_N]);
    int qv_plant_step(double x[2 * QVP_N], const double tau[QVP_N]);   /* one RK4 step of QVP_DT */

Both return ``QVP_OK`` (0), ``QVP_ERR_NONFINITE`` (1: a non-finite input or result) or
``QVP_ERR_SINGULAR`` (2: ``|cos theta| <`` the package's pitch margin at some RK4 stage or at
the step's end, where ``T_zyx`` is singular); on a non-zero code ``qv_plant_step`` leaves ``x``
unchanged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from ..errors import ConfigError
from .c_law import c_double

__all__ = ["CPlant", "c_plant", "plant_step", "write_c_plant", "PLANT_CODES"]

#: Codes ``qv_plant_step`` and ``qv_plant_derivatives`` return (0 is success).
PLANT_CODES = {"QVP_OK": 0, "QVP_ERR_NONFINITE": 1, "QVP_ERR_SINGULAR": 2}


@dataclass(frozen=True)
class CPlant:
    """The generated C plant: the header and source texts, and what they hold.

    Attributes
    ----------
    header, source : str
        Contents of ``qv_plant.h`` and ``qv_plant.c``.
    n : int
        Degrees of freedom (``QVP_N``).
    dt : float
        RK4 step (s), ``QVP_DT``.
    vehicle : str
        The vehicle's name.
    """

    header: str
    source: str
    n: int
    dt: float
    vehicle: str


def plant_step(scenario) -> float:
    """The RK4 step dt of a scenario (s): its ``dt``, else the simulator's default.

    Parameters
    ----------
    scenario : Scenario
    """
    dt = scenario.options.get("dt")
    if dt is None:
        import inspect

        from ..sim.simulate import simulate_closed_loop

        dt = inspect.signature(simulate_closed_loop).parameters["dt"].default
    return float(dt)


def _matrix(name: str, A, comment: str) -> str:
    import numpy as np

    A = np.asarray(A, dtype=float)
    n = A.shape[0]
    rows = ",\n    ".join(", ".join(c_double(v) for v in row) for row in A.reshape(n, -1))
    return f"/* {comment} */\nstatic const double {name}[{A.size}] = {{\n    {rows}\n}};\n"


def c_plant(plant, dt: float, current: bool = False) -> CPlant:
    """Generate the C plant of ``plant`` with RK4 step ``dt``.

    Parameters
    ----------
    plant : Vehicle
        The simulated vehicle (its M, M^-1, D_lin, D_quad, W, B, r_g, r_b are baked in).
    dt : float
        RK4 step (s), > 0.
    current : bool, optional
        Whether the vehicle moves in a current: the model is then written in the relative
        velocity (Fossen 2011, eq. 10.1) and reads the NED current from ``qv_current_at`` of
        ``qv_current.h`` (:mod:`quasivel.codegen.c_current`), generated beside it.

    Returns
    -------
    CPlant

    Raises
    ------
    ConfigError
        A step that is not a finite positive number, or a 3-DOF vehicle not in the horizontal plane.
    """
    import numpy as np

    from .. import __version__
    from ..model.kinematics import PITCH_SINGULARITY_MARGIN

    if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
        raise ConfigError(f"must be a finite number > 0 s, got {dt!r}", key="dt")
    n = int(plant.dof)
    plane = getattr(plant, "plane", None)
    if n == 3 and plane not in (None, "horizontal"):
        raise ConfigError(f"vehicle {plant.name} is a 3-DOF vehicle in the {plane} plane: the C plant is generated "
                          "for 6 DOF and for the horizontal plane (surge, sway, yaw) only")
    tag = f"plant {plant.name}, {n} DOF, RK4 at dt = {dt:g} s"
    origin = f"quasivel {__version__}"
    data = "\n".join([
        *([] if current else [_matrix("qvp_M", plant.M, "M = M_RB + M_A (kg, kg m, kg m^2), row-major")]),
        _matrix("qvp_M_inv", plant.M_inv, "M^-1, row-major (the simulator's own inverse)"),
        _matrix("qvp_D_lin", plant.linear_damping, "linear damping D_lin (N s/m, N m s/rad), row-major"),
        _matrix("qvp_D_quad", plant.quadratic_damping,
                "quadratic damping, D[i][j] = D_lin[i][j] + D_quad[i][j] |nu_j|"),
    ])
    if current:
        M_A = np.asarray(plant.added_mass, dtype=float)
        data += "\n" + "\n".join([
            _matrix("qvp_M_RB", plant.M - M_A, "rigid-body inertia M_RB = M - M_A, row-major"),
            _matrix("qvp_M_A", M_A, "added mass M_A, row-major"),
        ])
    if n == 6:
        W, B = float(plant.weight), float(plant.buoyancy)
        (xg, yg, zg), (xb, yb, zb) = (map(float, plant.r_g), map(float, plant.r_b))
        data += "\n" + "\n".join(
            f"static const double qvp_{k} = {c_double(v)};  /* {c} */" for k, v, c in (
                ("W", W, "weight W (N)"), ("B", B, "buoyancy B (N)"),
                ("xg", xg, "r_g (m)"), ("yg", yg, "r_g (m)"), ("zg", zg, "r_g (m)"),
                ("xb", xb, "r_b (m)"), ("yb", yb, "r_b (m)"), ("zb", zb, "r_b (m)"))) + "\n"
    if current:
        tag += ", in a current"
    header = _HEADER.format(tag=tag, origin=origin, n=n, dt=c_double(dt), cos_min=c_double(PITCH_SINGULARITY_MARGIN),
                            codes="\n".join(f"#define {k:<18s} {v}" for k, v in PLANT_CODES.items()),
                            current=int(current), still=_STILL_WATER_API if not current else "")
    if current:
        kinetics = _RELATIVE.format(body_current=_BODY_CURRENT[n], coriolis_rb=_coriolis(n, "qvp_M_RB", "v", "rhs"),
                                    coriolis_a=_coriolis(n, "qvp_M_A", "vr", "tmp"))
    else:
        kinetics = _coriolis(n, "qvp_M", "v", "rhs") + _DAMPING.format(vec="v")
    source = _SOURCE.format(tag=tag, origin=origin, data=data, kinetics=kinetics, kinematics=_KINEMATICS[n],
                            include='#include "qv_current.h"\n' if current else "",
                            current=_CURRENT_AT if current else _NO_CURRENT,
                            still=_STILL_WATER if not current else "")
    return CPlant(header=header, source=source, n=n, dt=float(dt), vehicle=plant.name)


def write_c_plant(scenario, out) -> tuple[Path, Path]:
    """Write ``out/qv_plant.h`` and ``out/qv_plant.c`` (``out`` created) for ``scenario``'s plant.

    In a current (``[environment]``), ``qv_current.h`` and ``qv_current.c`` are written beside them.

    Parameters
    ----------
    scenario : Scenario
        Its plant and its RK4 step (:func:`plant_step`).
    out : str or Path
        Output directory.

    Returns
    -------
    (Path, Path)
        The header and the source written.
    """
    env = scenario.options.get("environment")
    gen = c_plant(scenario.plant, plant_step(scenario), current=env is not None)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    if env is not None:
        from .c_current import c_current

        cur = c_current(env, float(scenario.options.get("t_final") or 60.0))
        (out / "qv_current.h").write_text(cur.header)
        (out / "qv_current.c").write_text(cur.source)
    h, c = out / "qv_plant.h", out / "qv_plant.c"
    h.write_text(gen.header)
    c.write_text(gen.source)
    return h, c


_HEADER = """\
/* qv_plant.h: the {tag}, generated by {origin}.
 *
 * Dependency-free C99 (libm only), no allocation, no mutable global state. State x = [eta, nu]:
 * eta = [position (m), zyx Euler angles (rad)] in the NED frame, nu body-fixed (m/s, rad/s);
 * for 3 DOF eta = [x, y, psi], nu = [u, v, r]. tau in N and N m.
 */
#ifndef QV_PLANT_H
#define QV_PLANT_H

#ifdef __cplusplus
extern "C" {{
#endif

#define QVP_N {n}                 /* degrees of freedom */
#define QVP_DT {dt}            /* RK4 step (s): the scenario's dt */
#define QVP_COS_MIN {cos_min}        /* pitch margin: |cos theta| below it is the Euler-angle singularity */
#define QVP_CURRENT {current}           /* 1: in the current of qv_current.h (relative velocity, Fossen 2011, eq. 10.1) */

/* results: 0, a non-finite input or result, the pitch singularity (x then unchanged) */
{codes}

/* dx = [J(eta) nu, M^-1 (tau - C(nu) nu - D(nu) nu - g(eta))] at time t (s), the current's time */
int qv_plant_derivatives_at(const double x[2 * QVP_N], const double tau[QVP_N], double t, double dx[2 * QVP_N]);
/* one classical RK4 step of QVP_DT from time t with tau held; t_next is the step's end, t + QVP_DT, as the caller
 * counts time (the simulator: t0 + (i + 1) dt); x updated in place */
int qv_plant_step_at(double x[2 * QVP_N], const double tau[QVP_N], double t, double t_next);
{still}
#ifdef __cplusplus
}}
#endif

#endif /* QV_PLANT_H */
"""

_STILL_WATER_API = """\
/* in still water the model is time-invariant: the same at any t */
int qv_plant_derivatives(const double x[2 * QVP_N], const double tau[QVP_N], double dx[2 * QVP_N]);
int qv_plant_step(double x[2 * QVP_N], const double tau[QVP_N]);
"""


def _coriolis(n: int, M: str, vec: str, out: str) -> str:
    """C for ``a = M vec`` and ``out = C(vec) vec`` (Fossen 2011, Thm. 3.2), the kernel's coriolis_times."""
    a = f"""\
    for (i = 0; i < QVP_N; ++i) {{
        double acc = 0.0;
        for (j = 0; j < QVP_N; ++j)
            acc += {M}[i * QVP_N + j] * {vec}[j];
        a[i] = acc;
    }}
"""
    return a + _CORIOLIS[n].replace("rhs[", out + "[").replace("v[", vec + "[")


_CORIOLIS = {
    6: """\
    /* C(nu) nu = [nu2 x a1, nu1 x a1 + nu2 x a2], a = M nu (Fossen 2011, Thm. 3.2) */
    rhs[0] = v[4] * a[2] - v[5] * a[1];
    rhs[1] = v[5] * a[0] - v[3] * a[2];
    rhs[2] = v[3] * a[1] - v[4] * a[0];
    rhs[3] = v[1] * a[2] - v[2] * a[1] + v[4] * a[5] - v[5] * a[4];
    rhs[4] = v[2] * a[0] - v[0] * a[2] + v[5] * a[3] - v[3] * a[5];
    rhs[5] = v[0] * a[1] - v[1] * a[0] + v[3] * a[4] - v[4] * a[3];
""",
    3: """\
    /* C(nu) nu for 3 DOF (u, v, r), a = M nu */
    rhs[0] = -a[1] * v[2];
    rhs[1] = a[0] * v[2];
    rhs[2] = a[1] * v[0] - a[0] * v[1];
""",
}

_DAMPING = """\
    for (i = 0; i < QVP_N; ++i) {{  /* + D(nu) nu */
        double acc = 0.0;
        for (j = 0; j < QVP_N; ++j)
            acc += (qvp_D_lin[i * QVP_N + j] + qvp_D_quad[i * QVP_N + j] * fabs({vec}[j])) * {vec}[j];
        rhs[i] += acc;
    }}
"""

#: The body-fixed current nu_c and its rate (Fossen 2011, Sec. 10.3; the kernel's body_current).
_BODY_CURRENT = {
    6: """\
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
    3: """\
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
}

#: The kinetics in a current: M nu_dot = tau - C_RB(nu) nu - C_A(nu_r) nu_r - D(nu_r) nu_r - g + M_A nu_c_dot.
_RELATIVE = """\
    /* in the current (Fossen 2011, eq. 10.1): nu_r = nu - nu_c */
{body_current}    for (i = 0; i < QVP_N; ++i)
        vr[i] = v[i] - nuc[i];
{coriolis_rb}{coriolis_a}    for (i = 0; i < QVP_N; ++i) {{  /* + C_A(nu_r) nu_r - M_A nu_c_dot */
        double acc = 0.0;
        for (j = 0; j < QVP_N; ++j)
            acc += qvp_M_A[i * QVP_N + j] * nucd[j];
        rhs[i] += tmp[i] - acc;
    }}
""" + _DAMPING.replace("{{", "{{{{").replace("}}", "}}}}").format(vec="vr")

_KINEMATICS = {
    6: """\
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
    3: """\
    {
        /* eta_dot = R(psi) nu (Fossen 2011, eq. 2.40) */
        const double spsi = sin(x[2]), cpsi = cos(x[2]);
        dx[0] = cpsi * x[3] - spsi * x[4];
        dx[1] = spsi * x[3] + cpsi * x[4];
        dx[2] = x[5];
    }
""",
}

_NO_CURRENT = """\
#define QVP_LOCALS double a[QVP_N], rhs[QVP_N]
static void qvp_current(double t, double vc[6])
{
    int i;
    (void)t;  /* still water */
    for (i = 0; i < 6; ++i)
        vc[i] = 0.0;
}
"""

_CURRENT_AT = """\
#define QVP_LOCALS double a[QVP_N], rhs[QVP_N], tmp[QVP_N], nuc[QVP_N], nucd[QVP_N], vr[QVP_N]
static void qvp_current(double t, double vc[6])
{
    qv_current_at(t, vc);
}
"""

_STILL_WATER = """\

int qv_plant_derivatives(const double x[2 * QVP_N], const double tau[QVP_N], double dx[2 * QVP_N])
{
    return qv_plant_derivatives_at(x, tau, 0.0, dx);
}

int qv_plant_step(double x[2 * QVP_N], const double tau[QVP_N])
{
    return qv_plant_step_at(x, tau, 0.0, QVP_DT);
}
"""

_SOURCE = """\
/* qv_plant.c: the {tag}, generated by {origin}.
 * The arithmetic of quasivel.sim._kernel (derivatives_n and its RK4); do not edit (regenerate).
 * Build: cc -std=c99 -O2 -c qv_plant.c (link with -lm).
 */
#include <math.h>

#include "qv_plant.h"
{include}
#define QVP_M (2 * QVP_N)  /* state length */

{data}
{current}
static int qvp_finite(const double *v, int count)
{{
    int i;
    for (i = 0; i < count; ++i)
        if (!isfinite(v[i]))
            return 0;
    return 1;
}}

/* dx = f(x, tau) with the NED current and its rate vc (zero in still water), written only where the result is QVP_OK */
static int qvp_rhs(const double x[QVP_M], const double tau[QVP_N], const double vc[6], double dx[QVP_M])
{{
    const double *v = x + QVP_N;  /* nu */
    QVP_LOCALS;
    int i, j;
    (void)vc;
{kinetics}{kinematics}    for (i = 0; i < QVP_N; ++i) {{  /* nu_dot = M^-1 (tau - C nu - D nu - g) (1) */
        double acc = 0.0;
        for (j = 0; j < QVP_N; ++j)
            acc += qvp_M_inv[i * QVP_N + j] * (tau[j] - rhs[j]);
        dx[QVP_N + i] = acc;
    }}
    return QVP_OK;
}}

int qv_plant_derivatives_at(const double x[2 * QVP_N], const double tau[QVP_N], double t, double dx[2 * QVP_N])
{{
    double d[QVP_M], vc[6];
    int i, st;
    if (!qvp_finite(x, QVP_M) || !qvp_finite(tau, QVP_N))
        return QVP_ERR_NONFINITE;
    qvp_current(t, vc);
    st = qvp_rhs(x, tau, vc, d);
    if (st != QVP_OK)
        return st;
    if (!qvp_finite(d, QVP_M))
        return QVP_ERR_NONFINITE;
    for (i = 0; i < QVP_M; ++i)
        dx[i] = d[i];
    return QVP_OK;
}}

int qv_plant_step_at(double x[2 * QVP_N], const double tau[QVP_N], double t, double t_next)
{{
    /* classical RK4, tau held: stages at x, x + dt/2 K1, x + dt/2 K2, x + dt K3, the current at t, t + dt/2,
     * t + dt/2 and t_next (the simulator's table rows) */
    double K[4][QVP_M], xs[QVP_M], xn[QVP_M], vc[6];
    const double h2 = 0.5 * QVP_DT;
    int s, j, st;
    if (!qvp_finite(x, QVP_M) || !qvp_finite(tau, QVP_N))
        return QVP_ERR_NONFINITE;
    for (s = 0; s < 4; ++s) {{
        if (s == 0) {{
            for (j = 0; j < QVP_M; ++j)
                xs[j] = x[j];
        }} else {{
            const double hs = s == 3 ? QVP_DT : h2;
            for (j = 0; j < QVP_M; ++j)
                xs[j] = x[j] + hs * K[s - 1][j];
        }}
        if (s != 2)  /* stage 3 has stage 2's time */
            qvp_current(s == 0 ? t : (s == 1 ? t + h2 : t_next), vc);
        st = qvp_rhs(xs, tau, vc, K[s]);
        if (st != QVP_OK)
            return st;
    }}
    for (j = 0; j < QVP_M; ++j)
        xn[j] = x[j] + QVP_DT / 6.0 * (K[0][j] + 2.0 * K[1][j] + 2.0 * K[2][j] + K[3][j]);
    if (!qvp_finite(xn, QVP_M))
        return QVP_ERR_NONFINITE;
    if (QVP_N == 6 && fabs(cos(xn[4])) < QVP_COS_MIN)
        return QVP_ERR_SINGULAR;
    for (j = 0; j < QVP_M; ++j)
        x[j] = xn[j];
    return QVP_OK;
}}
{still}"""
