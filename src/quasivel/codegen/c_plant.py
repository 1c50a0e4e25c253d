"""The plant of a scenario as dependency-free C99: ``qv_plant.h`` and ``qv_plant.c``.

Fossen's model (1)-(2) of the simulated vehicle, with its constants baked in:

* kinetics ``M nu_dot + C(nu) nu + D(nu) nu + g(eta) = tau`` (Fossen 2011, eq. 7.190), with
  ``C(nu)`` from M (Thm. 3.2), ``D(nu) = D_lin + D_quad |nu|`` plus the model's extra damping
  terms ``D[i, j] += c |nu_k|^p`` (:func:`quasivel.codegen.c_model.damping_terms_c`, the law's own
  C) and the restoring forces ``g(eta)`` of eq. 4.6 (6 DOF; its rows u, w, q in the vertical plane);
* kinematics ``eta_dot = J(eta) nu`` with zyx Euler angles: ``R_zyx`` (eq. 2.18) and
  ``T_zyx`` (eq. 2.28) in 6 DOF, the yaw rotation in the horizontal plane (surge, sway, yaw), the
  pitch rotation in the vertical plane (``eta = [x, z, theta]``, ``nu = [u, w, q]``); or, with
  ``attitude="quaternion"`` (6 DOF, the kernel's Q6), a unit quaternion in the state, ``x = [p, q,
  nu]`` (13), normalised after each RK4 step, with no singularity; the parts that differ by form
  are :mod:`quasivel.codegen.c_plant_forms`;
* the classical fixed-step RK4 of the package's simulator, tau held over the step.

The arithmetic is the compiled simulator's (:func:`quasivel.engine._kernel.derivatives_n` and its
RK4 in ``advance``) term for term and in the same order, so that one C step and one kernel step
agree to rounding (tests/test_fmu.py replays ``quasivel run``'s trajectory through it). The
state is ``x = [eta, nu]`` (2n, ``QVP_NX``; 13 with a quaternion); the kernel's third block, the integral z, belongs to the
controller. In a current (``current=True``) the kinetics are Fossen's (2011) eq. 10.1 in the
relative velocity ``nu_r = nu - nu_c``, ``M nu_dot = tau - C_RB(nu) nu - C_A(nu_r) nu_r -
D(nu_r) nu_r - g(eta) + M_A nu_c_dot``, with the NED current of ``qv_current.h``
(:mod:`quasivel.codegen.c_current`) at each RK4 stage's time, as the kernel's
``derivatives_v``. The contract::

    #define QVP_N 6                 /* degrees of freedom */
    #define QVP_DT 0.001            /* RK4 step (s) */
    #define QVP_CURRENT 0           /* 1: in the current of qv_current.h */
    #define QVP_NE 6                /* length of eta in the state (7 with a quaternion) */
    #define QVP_NX (QVP_NE + QVP_N) /* state length */
    #define QVP_QUATERNION 0        /* 1: x = [p, q, nu] with a unit quaternion q */
    int qv_plant_derivatives_at(const double x[QVP_NX], const double tau[QVP_N], double t,
                                double dx[QVP_NX]);
    int qv_plant_step_at(double x[QVP_NX], const double tau[QVP_N], double t, double t_next);
    /* the state of a pose with Euler angles and nu, the pose with Euler angles and nu of a state
       (y: 2n), and that view with the sensors' offsets (angle offsets as a rotation with a quaternion) */
    void qv_plant_state(const double eta[QVP_N], const double nu[QVP_N], double x[QVP_NX]);
    void qv_plant_view(const double x[QVP_NX], double y[2 * QVP_N]);
    void qv_plant_measure(const double x[QVP_NX], const double row[2 * QVP_N], double y[2 * QVP_N]);
    /* in still water only (time-invariant): */
    int qv_plant_derivatives(const double x[QVP_NX], const double tau[QVP_N], double dx[QVP_NX]);
    int qv_plant_step(double x[QVP_NX], const double tau[QVP_N]);   /* one RK4 step of QVP_DT */

Both return ``QVP_OK`` (0), ``QVP_ERR_NONFINITE`` (1: a non-finite input or result) or
``QVP_ERR_SINGULAR`` (2: ``|cos theta| <`` the package's pitch margin at some RK4 stage or at
the step's end, where ``T_zyx`` is singular; never with a quaternion); on a non-zero code ``qv_plant_step`` leaves ``x``
unchanged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from ..errors import ConfigError
from .c_literals import c_double
from .c_model import coriolis_c, damping_terms_c
from .c_plant_forms import attitude_c, body_current_c, form, has_restoring, kinematics_c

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


def c_plant(plant, dt: float, current: bool = False, attitude: str = "euler") -> CPlant:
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
    attitude : {"euler", "quaternion"}, optional
        The state's attitude (6 DOF): zyx Euler angles, or a unit quaternion ``[q_w, q_x, q_y, q_z]``
        (the kernel's Q6: ``x = [p, q, nu]``, 13 entries, normalised after each RK4 step, no singularity).

    Returns
    -------
    CPlant

    Raises
    ------
    ConfigError
        A step that is not a finite positive number, a 3-DOF vehicle in neither plane, or an unknown
        attitude (a quaternion in 3 DOF).
    """
    import numpy as np

    from .._version import version
    from ..model.kinematics import PITCH_SINGULARITY_MARGIN

    if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
        raise ConfigError(f"must be a finite number > 0 s, got {dt!r}", key="dt")
    n = int(plant.dof)
    plane = getattr(plant, "plane", None)
    if n == 3 and plane not in (None, "horizontal", "vertical"):
        raise ConfigError(f"vehicle {plant.name} is a 3-DOF vehicle in the {plane} plane: the C plant is generated "
                          "for 6 DOF and for the horizontal and vertical planes only")
    plane = form(n, plane)
    if attitude not in ("euler", "quaternion") or (attitude == "quaternion" and n != 6):
        raise ConfigError(f"must be 'euler' or 'quaternion' (6 DOF), got {attitude!r}", key="attitude")
    quaternion = attitude == "quaternion"
    shape = "quaternion" if quaternion else plane
    tag = f"plant {plant.name}, {n} DOF{'' if n == 6 else ' in the ' + plane + ' plane'}, RK4 at dt = {dt:g} s"
    origin = f"quasivel {version()}"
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
    if has_restoring(n, plane):
        W, B = float(plant.weight), float(plant.buoyancy)
        (xg, yg, zg), (xb, yb, zb) = (map(float, plant.r_g), map(float, plant.r_b))
        data += "\n" + "\n".join(
            f"static const double qvp_{k} = {c_double(v)};  /* {c} */" for k, v, c in (
                ("W", W, "weight W (N)"), ("B", B, "buoyancy B (N)"),
                ("xg", xg, "r_g (m)"), ("yg", yg, "r_g (m)"), ("zg", zg, "r_g (m)"),
                ("xb", xb, "r_b (m)"), ("yb", yb, "r_b (m)"), ("zb", zb, "r_b (m)"))
            if n == 6 or k not in ("yg", "yb")) + "\n"  # the vertical plane has no y
    if quaternion:
        tag += ", unit quaternion attitude"
    if current:
        tag += ", in a current"
    axes = {"6": "", "quaternion": "here x = [p (3), q = [q_w, q_x, q_y, q_z], nu]; y = [eta (Euler), nu].", "horizontal": "here eta = [x, y, psi], nu = [u, v, r], tau = [X, Y, N].",
            "vertical": "here eta = [x, z, theta], nu = [u, w, q], tau = [X, Z, M]."}
    header = _HEADER.format(tag=tag, origin=origin, n=n, axes=axes[shape], dt=c_double(dt), ne=7 if quaternion else n,
                            quaternion=int(quaternion),
                            cos_min=c_double(PITCH_SINGULARITY_MARGIN),
                            codes="\n".join(f"#define {k:<18s} {v}" for k, v in PLANT_CODES.items()),
                            current=int(current), still=_STILL_WATER_API if not current else "")
    terms = damping_terms_c(getattr(plant, "damping_terms", ()), plant.labels, out="rhs", nu="{vec}", v="{vec}")
    damping = _DAMPING + terms.replace("{", "{{").replace("}", "}}").replace("{{vec}}", "{vec}")
    if current:
        kinetics = _RELATIVE.format(body_current=body_current_c(n, shape),
                                    coriolis_rb=_coriolis(n, plane, "qvp_M_RB", "v", "rhs"),
                                    coriolis_a=_coriolis(n, plane, "qvp_M_A", "vr", "tmp"),
                                    damping=damping.format(vec="vr"))
    else:
        kinetics = _coriolis(n, plane, "qvp_M", "v", "rhs") + damping.format(vec="v")
    source = _SOURCE.format(tag=tag, origin=origin, data=data, kinetics=kinetics, kinematics=kinematics_c(n, shape),
                            attitude=attitude_c(quaternion),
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
    gen = c_plant(scenario.plant, plant_step(scenario), current=env is not None,
                  attitude=scenario.options.get("attitude") or "euler")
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
 * {axes} tau in N and N m.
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
#define QVP_NE {ne}                /* length of eta in the state: n, or 7 with a unit quaternion */
#define QVP_NX (QVP_NE + QVP_N)  /* state length */
#define QVP_QUATERNION {quaternion}        /* 1: x = [p, q, nu] with a unit quaternion q (no singularity) */

/* results: 0, a non-finite input or result, the pitch singularity (x then unchanged) */
{codes}

/* dx = [J(eta) nu, M^-1 (tau - C(nu) nu - D(nu) nu - g(eta))] at time t (s), the current's time */
int qv_plant_derivatives_at(const double x[QVP_NX], const double tau[QVP_N], double t, double dx[QVP_NX]);
/* one classical RK4 step of QVP_DT from time t with tau held; t_next is the step's end, t + QVP_DT, as the caller
 * counts time (the simulator: t0 + (i + 1) dt); x updated in place */
int qv_plant_step_at(double x[QVP_NX], const double tau[QVP_N], double t, double t_next);
/* the state of the pose eta (Euler angles) and nu; the pose with Euler angles and nu of a state (y: 2 QVP_N) */
void qv_plant_state(const double eta[QVP_N], const double nu[QVP_N], double x[QVP_NX]);
void qv_plant_view(const double x[QVP_NX], double y[2 * QVP_N]);
/* y = the view of x with the sensors' offsets row (2 QVP_N) added; with a quaternion the angle offsets are a
 * rotation, q (x) q(offsets) (the kernel's measure) */
void qv_plant_measure(const double x[QVP_NX], const double row[2 * QVP_N], double y[2 * QVP_N]);
{still}
#ifdef __cplusplus
}}
#endif

#endif /* QV_PLANT_H */
"""

_STILL_WATER_API = """\
/* in still water the model is time-invariant: the same at any t */
int qv_plant_derivatives(const double x[QVP_NX], const double tau[QVP_N], double dx[QVP_NX]);
int qv_plant_step(double x[QVP_NX], const double tau[QVP_N]);
"""


def _coriolis(n: int, plane: str, M: str, vec: str, out: str) -> str:
    """C for ``a = M vec`` and ``out = C(vec) vec`` (Fossen 2011, Thm. 3.2), the kernel's coriolis_times."""
    a = f"""\
    for (i = 0; i < QVP_N; ++i) {{
        double acc = 0.0;
        for (j = 0; j < QVP_N; ++j)
            acc += {M}[i * QVP_N + j] * {vec}[j];
        a[i] = acc;
    }}
"""
    return a + coriolis_c(n, plane).replace("v[", vec + "[").replace("out[", out + "[")


_DAMPING = """\
    for (i = 0; i < QVP_N; ++i) {{  /* + D(nu) nu */
        double acc = 0.0;
        for (j = 0; j < QVP_N; ++j)
            acc += (qvp_D_lin[i * QVP_N + j] + qvp_D_quad[i * QVP_N + j] * fabs({vec}[j])) * {vec}[j];
        rhs[i] += acc;
    }}
"""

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
{damping}"""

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

int qv_plant_derivatives(const double x[QVP_NX], const double tau[QVP_N], double dx[QVP_NX])
{
    return qv_plant_derivatives_at(x, tau, 0.0, dx);
}

int qv_plant_step(double x[QVP_NX], const double tau[QVP_N])
{
    return qv_plant_step_at(x, tau, 0.0, QVP_DT);
}
"""

_SOURCE = """\
/* qv_plant.c: the {tag}, generated by {origin}.
 * The arithmetic of quasivel.engine._kernel (derivatives_n and its RK4); do not edit (regenerate).
 * Build: cc -std=c99 -O2 -c qv_plant.c (link with -lm).
 */
#include <math.h>

#include "qv_plant.h"
{include}
#define QVP_M QVP_NX  /* state length */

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
    const double *v = x + QVP_NE;  /* nu */
    QVP_LOCALS;
    int i, j;
    (void)vc;
{kinetics}{kinematics}    for (i = 0; i < QVP_N; ++i) {{  /* nu_dot = M^-1 (tau - C nu - D nu - g) (1) */
        double acc = 0.0;
        for (j = 0; j < QVP_N; ++j)
            acc += qvp_M_inv[i * QVP_N + j] * (tau[j] - rhs[j]);
        dx[QVP_NE + i] = acc;
    }}
    return QVP_OK;
}}

int qv_plant_derivatives_at(const double x[QVP_NX], const double tau[QVP_N], double t, double dx[QVP_NX])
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

int qv_plant_step_at(double x[QVP_NX], const double tau[QVP_N], double t, double t_next)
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
#if QVP_QUATERNION
    {{  /* back onto the unit sphere, as the kernel does after each step */
        const double nq = sqrt(xn[3] * xn[3] + xn[4] * xn[4] + xn[5] * xn[5] + xn[6] * xn[6]);
        for (j = 3; j < 7; ++j)
            xn[j] /= nq;
    }}
#endif
    if (!qvp_finite(xn, QVP_M))
        return QVP_ERR_NONFINITE;
    if (QVP_N == 6 && !QVP_QUATERNION && fabs(cos(xn[4])) < QVP_COS_MIN)
        return QVP_ERR_SINGULAR;
    for (j = 0; j < QVP_M; ++j)
        x[j] = xn[j];
    return QVP_OK;
}}
{attitude}{still}"""
