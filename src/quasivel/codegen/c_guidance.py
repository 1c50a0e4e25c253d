"""The guidance of a pose reference as dependency-free C99: ``qv_guidance.h`` and ``qv_guidance.c``.

What :class:`quasivel.guidance.online.GuidanceLoop` computes at a control tick, for the law of
:mod:`quasivel.codegen.c_law` to track:

* the third-order reference model of :mod:`quasivel.guidance.reference_model` (``derivatives``
  with the velocity and acceleration limits, ``output``, ``rk4_step``), its ``omega``, ``zeta``,
  ``v_max``, ``a_max`` compiled in as the products the NumPy form computes
  (``omega^3``, ``(2 zeta + 1) omega^2``, ``(2 zeta + 1) omega``);
* the kinematic outer loop (G1)-(G2) of :func:`quasivel.guidance.outer_loop.outer_loop` with Euler
  angles, in 6 DOF and in either 3-DOF plane, ``K_p`` compiled in; with ``[simulation] attitude =
  "quaternion"`` the 6-DOF attitude error on the quaternion of the measured Euler angles, (G1q)-(G2q)
  of :func:`~quasivel.guidance.outer_loop.outer_loop_quaternion` (regular at pitch 90 deg);
* the tick ``qv_guidance_step``: the reference model starts at rest at the first measured pose,
  the target's angles moved by whole turns to within pi of it (``GuidanceLoop._whole_turns``),
  the output row at the tick, the outer loop at the measurement, then ``QV_G_HOLD`` RK4 steps of
  ``QV_G_DT`` with the target held over each.

The target ``r(t)`` is the reference's own, compiled as its breakpoints ``(t_i, r_i)``: one row
for a setpoint (``type = "pose"``), the table of :meth:`PoseReference.target` (piecewise linear,
held outside its range, as ``numpy.interp``) for waypoints, the patterns and a trajectory.
``qv_guidance_set_setpoint`` replaces it by a setpoint at run time (``GuidanceLoop.set_setpoint``).
The contract is in docs/codegen.md.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from .c_literals import c_array, c_double

__all__ = ["CGuidance", "c_guidance", "write_c_guidance", "GUIDANCE_CODES"]

#: Codes ``qv_guidance_step`` returns (0 is success); the header defines them by these names.
GUIDANCE_CODES = {"QV_G_OK": 0, "QV_G_ERR_T": 1, "QV_G_ERR_ETA": 2, "QV_G_ERR_NU": 3, "QV_G_ERR_SINGULAR": 4,
                  "QV_G_ERR_RESULT": 5}


@dataclass(frozen=True)
class CGuidance:
    """The generated C guidance: the header and source texts, and what they hold.

    Attributes
    ----------
    header, source : str
        Contents of ``qv_guidance.h`` and ``qv_guidance.c``.
    n : int
        Degrees of freedom (``QV_G_N``).
    dt : float
        The reference model's RK4 step (s), ``QV_G_DT``.
    hold : int
        RK4 steps per control tick, ``QV_G_HOLD`` (the period is ``hold dt``).
    rows : int
        Breakpoints of the compiled target, ``QV_G_ROWS`` (1: a setpoint).
    plane : str or None
        For 3 DOF: ``"horizontal"`` or ``"vertical"``.
    quaternion : bool
        The outer loop's attitude error on the quaternion (G1q)-(G2q), ``QV_G_QUATERNION``.
    """

    header: str
    source: str
    n: int
    dt: float
    hold: int
    rows: int
    plane: str | None
    quaternion: bool = False


def _timing(scenario) -> tuple[float, int]:
    """``(dt, hold)`` of the scenario's guidance: as :class:`quasivel.ros2.law_loop.LawLoop` builds its GuidanceLoop."""
    period = float(scenario.control_period)
    dt = float(scenario.options.get("dt") or period)
    return dt, max(1, round(period / dt))


def c_guidance(scenario) -> CGuidance:
    """Generate the C guidance of ``scenario``'s pose reference (module docstring).

    Parameters
    ----------
    scenario : Scenario
        A scenario with a pose reference (:class:`~quasivel.guidance.references.PoseReference`).

    Returns
    -------
    CGuidance

    Raises
    ------
    ConfigError
        The reference is a velocity reference (no guidance).
    """
    from .._version import version
    from ..guidance.references import PoseReference
    from ..model.kinematics import PITCH_SINGULARITY_MARGIN

    ref = scenario.reference
    source = scenario.source or f"scenario {scenario.name}"
    if not isinstance(ref, PoseReference):
        raise ConfigError("the C guidance needs a pose reference (type = \"pose\", \"waypoints\", ...); a velocity "
                          "reference goes to the law directly", source=source, key="reference.type")
    n, plane = ref.dof, (ref.plane or "horizontal") if ref.dof == 3 else None
    quaternion = n == 6 and scenario.options.get("attitude", "euler") == "quaternion"
    dt, hold = _timing(scenario)
    m = ref.model
    k = 2.0 * m.zeta + 1.0
    rows = int(ref.times.size)
    two_pi = 2.0 * np.pi
    angles = (3, 4, 5) if n == 6 else (2,)
    data = "\n".join([
        c_array("qv_g_c3", m.omega ** 3, "omega^3 of the reference model (rad^3/s^3)"),
        c_array("qv_g_c2", k * m.omega ** 2, "(2 zeta + 1) omega^2 (rad^2/s^2)"),
        c_array("qv_g_c1", k * m.omega, "(2 zeta + 1) omega (rad/s)"),
        c_array("qv_g_v_max", m.v_max, "velocity limit v_max (m/s, rad/s); HUGE_VAL: none"),
        c_array("qv_g_a_max", m.a_max, "acceleration limit a_max (m/s^2, rad/s^2); HUGE_VAL: none"),
        c_array("qv_g_K_p", ref.K_p, "outer-loop gains K_p (1/s)"),
        *([c_array("qv_g_times", ref.times, "breakpoints t_i of the target (s)")] if rows > 1 else []),
        c_array("qv_g_poses", ref.poses, f"target r_i at the breakpoints, {rows} x {n} row-major (m, rad)",
                per_line=n),
    ])
    origin = f"{Path(scenario.source).name if scenario.source else 'scenario ' + scenario.name} by quasivel {version()}"
    form = {None: "6 DOF", "horizontal": "3 DOF (x, y, psi)", "vertical": "3 DOF (x, z, theta: the vertical plane)"}
    tag = f"guidance of scenario {scenario.name} ({ref.kind} reference, {form[plane]})"
    header = _HEADER.format(tag=tag, origin=origin, n=n, dt=c_double(dt), hold=hold, period=c_double(hold * dt),
                            rows=rows, plane={None: 0, "horizontal": 1, "vertical": 2}[plane],
                            quaternion=int(quaternion),
                            codes="\n".join(f"#define {c:<18s} {v}" for c, v in GUIDANCE_CODES.items()))
    outer = _outer_loop_c("quaternion6" if quaternion else "euler6") if n == 6 else _outer_loop_c("plane3").replace(
        "@SIGN@", "1.0" if plane == "horizontal" else "-1.0")
    src = _SOURCE.format(tag=tag, origin=origin, data=data, two_pi=c_double(two_pi), pi=c_double(np.pi),
                         half_dt=c_double(0.5 * dt), dt6=c_double(dt / 6.0),
                         margin=c_double(PITCH_SINGULARITY_MARGIN), max_pose=c_double(_max_position()),
                         angles=" || ".join(f"i == {a}" for a in angles), outer=outer)
    return CGuidance(header=header, source=src, n=n, dt=dt, hold=hold, rows=rows, plane=plane,
                     quaternion=quaternion)


def _max_position() -> float:
    from ..guidance.references import MAX_POSITION

    return float(MAX_POSITION)


def write_c_guidance(scenario, out) -> tuple[Path, Path]:
    """Write ``out/qv_guidance.h`` and ``out/qv_guidance.c`` (``out`` created) for :func:`c_guidance`.

    Parameters
    ----------
    scenario : Scenario
    out : str or Path
        Output directory.

    Returns
    -------
    (Path, Path)
        The header and the source written.
    """
    g = c_guidance(scenario)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    h, c = out / "qv_guidance.h", out / "qv_guidance.c"
    h.write_text(g.header)
    c.write_text(g.source)
    return h, c


_HEADER = """\
/* qv_guidance.h: the {tag}, generated by `quasivel codegen` from {origin}.
 *
 * Dependency-free C99 (libm only): no allocation, no mutable global state. Call
 * qv_guidance_step once per control period QV_G_PERIOD with the measured pose and velocity: it
 * returns the desired velocity nu_d and its derivative nu_d_dot (the outer loop (G1)-(G2) at the
 * reference model's output), then advances the reference model by QV_G_HOLD RK4 steps of QV_G_DT.
 * The first step starts the reference model at rest at the measured pose. Feed nu_d, nu_d_dot to
 * qv_law_step (qv_law.h). Units: SI (m, rad, m/s, rad/s); eta = [position, zyx Euler angles] (NED).
 */
#ifndef QV_GUIDANCE_H
#define QV_GUIDANCE_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {{
#endif

#define QV_G_N {n}              /* degrees of freedom */
#define QV_G_DT {dt}          /* the reference model's RK4 step (s) */
#define QV_G_HOLD {hold}           /* RK4 steps per control tick */
#define QV_G_PERIOD {period}      /* control period QV_G_HOLD * QV_G_DT (s) */
#define QV_G_ROWS {rows}           /* breakpoints of the compiled target (1: a setpoint) */
#define QV_G_PLANE {plane}          /* 0: 6 DOF, 1: horizontal plane (x, y, psi), 2: vertical plane (x, z, theta) */
#define QV_G_QUATERNION {quaternion}     /* 1: the attitude error on the quaternion, (G1q)-(G2q); 0: Euler angles */
#define QV_GUIDANCE_DOUBLES (6 * QV_G_N + 3)  /* doubles that hold one qv_guidance */

{codes}

typedef struct qv_guidance qv_guidance;     /* opaque guidance state */
size_t qv_guidance_size(void);              /* bytes to allocate for one qv_guidance */
void   qv_guidance_init(qv_guidance *s);    /* not started; the compiled target */
int    qv_guidance_step(qv_guidance *s, double t, const double eta[QV_G_N], const double nu[QV_G_N],
                        double nu_d[QV_G_N], double nu_d_dot[QV_G_N]);
int    qv_guidance_set_setpoint(qv_guidance *s, const double pose[QV_G_N]);  /* hold pose from now on */
void   qv_guidance_desired_pose(const qv_guidance *s, double eta_d[QV_G_N]); /* eta_d of the last step */
void   qv_guidance_state(const qv_guidance *s, double x[3 * QV_G_N]);      /* [eta_d, v_d, a_d] now */

#ifdef __cplusplus
}}
#endif

#endif /* QV_GUIDANCE_H */
"""

_SOURCE = """\
/* qv_guidance.c: the {tag}, generated by `quasivel codegen` from {origin}.
 * The reference model of quasivel.guidance.reference_model (Fossen 2021, sec. 12.1.1), the outer
 * loop (G1)-(G2) of quasivel.guidance.outer_loop, ticked as quasivel.guidance.online.GuidanceLoop.
 */
#include <math.h>
#include "qv_guidance.h"

#define QV_G_TWO_PI {two_pi}
#define QV_G_PI {pi}
#define QV_G_HALF_DT {half_dt}  /* 0.5 QV_G_DT */
#define QV_G_DT6 {dt6}  /* QV_G_DT / 6 */
#define QV_G_PITCH_MARGIN {margin}  /* |cos theta| below it: the Euler-angle singularity */
#define QV_G_MAX_POSE {max_pose}  /* largest |entry| of a setpoint (m, rad) */

{data}
struct qv_guidance {{
    double x[3 * QV_G_N];     /* reference model state [eta_d, v_d, a_d] (m, rad; /s; /s^2) */
    double unwrap[QV_G_N];    /* whole turns taken off the target's angles (rad) */
    double eta_d[QV_G_N];     /* desired pose of the last step */
    double setpoint[QV_G_N];  /* the setpoint of qv_guidance_set_setpoint */
    double t0;                /* the time the target's clock starts at (s) */
    double started;           /* 0 until the first step */
    double own;               /* 1: the target is setpoint[], 0: the compiled one */
}};

typedef char qv_guidance_fits[(sizeof(struct qv_guidance) <= QV_GUIDANCE_DOUBLES * sizeof(double)) ? 1 : -1];

static int qv_g_is_angle(int i)
{{
    return {angles};
}}

#if !QV_G_QUATERNION  /* the Euler-angle outer loops wrap the angle errors */
/* (a + pi) mod 2 pi - pi with the sign of the divisor, as numpy's %: [-pi, pi) */
static double qv_g_wrap(double a)
{{
    double m = fmod(a + QV_G_PI, QV_G_TWO_PI);
    if (m != 0.0 && m < 0.0) {{
        m += QV_G_TWO_PI;
    }} else if (m == 0.0) {{
        m = 0.0;
    }}
    return m - QV_G_PI;
}}
#endif

/* the target r(t) before the whole turns: the setpoint, or numpy.interp on the breakpoints */
static void qv_g_raw_target(const struct qv_guidance *s, double t, double r[QV_G_N])
{{
    int i;
    if (s->own != 0.0) {{
        for (i = 0; i < QV_G_N; ++i) r[i] = s->setpoint[i];
        return;
    }}
#if QV_G_ROWS == 1
    (void)t;
    for (i = 0; i < QV_G_N; ++i) r[i] = qv_g_poses[i];
#else
    {{
        const double *P = qv_g_poses;
        int lo = 0, hi = QV_G_ROWS - 1;
        if (!(t > qv_g_times[0])) {{          /* held before the range (and at t_0) */
            for (i = 0; i < QV_G_N; ++i) r[i] = P[i];
            return;
        }}
        if (t >= qv_g_times[QV_G_ROWS - 1]) {{  /* held after it */
            for (i = 0; i < QV_G_N; ++i) r[i] = P[(QV_G_ROWS - 1) * QV_G_N + i];
            return;
        }}
        while (hi - lo > 1) {{                 /* t_lo <= t < t_hi */
            int mid = lo + (hi - lo) / 2;
            if (qv_g_times[mid] <= t) lo = mid; else hi = mid;
        }}
        for (i = 0; i < QV_G_N; ++i) {{
            if (qv_g_times[lo] == t) {{
                r[i] = P[lo * QV_G_N + i];
            }} else {{
                double slope = (P[hi * QV_G_N + i] - P[lo * QV_G_N + i]) / (qv_g_times[hi] - qv_g_times[lo]);
                r[i] = slope * (t - qv_g_times[lo]) + P[lo * QV_G_N + i];
            }}
        }}
    }}
#endif
}}

/* GuidanceLoop._target: r(t - t0) less the whole turns */
static void qv_g_target(const struct qv_guidance *s, const double unwrap[QV_G_N], double t, double r[QV_G_N])
{{
    int i;
    qv_g_raw_target(s, t - s->t0, r);
    for (i = 0; i < QV_G_N; ++i) r[i] -= unwrap[i];
}}

/* GuidanceLoop._whole_turns: the target's angles moved by whole turns to within pi of eta's */
static void qv_g_whole_turns(const struct qv_guidance *s, const double eta[QV_G_N], double unwrap[QV_G_N])
{{
    double r0[QV_G_N];
    int i;
    qv_g_raw_target(s, 0.0, r0);
    for (i = 0; i < QV_G_N; ++i) {{
        unwrap[i] = qv_g_is_angle(i) ? QV_G_TWO_PI * nearbyint((r0[i] - eta[i]) / QV_G_TWO_PI) : 0.0;
    }}
}}

/* reference_model.derivatives: x_dot (3n) and the applied eta_d_ddot */
static void qv_g_derivatives(const double x[3 * QV_G_N], const double r[QV_G_N], double f[3 * QV_G_N])
{{
    int i;
    for (i = 0; i < QV_G_N; ++i) {{
        double eta_d = x[i], v_d = x[QV_G_N + i], a_d = x[2 * QV_G_N + i];
        double jerk = qv_g_c3[i] * (r[i] - eta_d) - qv_g_c2[i] * v_d - qv_g_c1[i] * a_d;
        double acc = a_d, vel = v_d;
        if ((a_d >= qv_g_a_max[i] && jerk > 0.0) || (a_d <= -qv_g_a_max[i] && jerk < 0.0)) jerk = 0.0;
        if (acc < -qv_g_a_max[i]) acc = -qv_g_a_max[i];
        if (acc > qv_g_a_max[i]) acc = qv_g_a_max[i];
        if ((v_d >= qv_g_v_max[i] && acc > 0.0) || (v_d <= -qv_g_v_max[i] && acc < 0.0)) acc = 0.0;
        if (vel < -qv_g_v_max[i]) vel = -qv_g_v_max[i];
        if (vel > qv_g_v_max[i]) vel = qv_g_v_max[i];
        f[i] = vel;
        f[QV_G_N + i] = acc;
        f[2 * QV_G_N + i] = jerk;
    }}
}}

/* reference_model.rk4_step: x one classical RK4 step QV_G_DT later, r held */
static void qv_g_rk4(double x[3 * QV_G_N], const double r[QV_G_N])
{{
    double k1[3 * QV_G_N], k2[3 * QV_G_N], k3[3 * QV_G_N], k4[3 * QV_G_N], y[3 * QV_G_N];
    int i;
    qv_g_derivatives(x, r, k1);
    for (i = 0; i < 3 * QV_G_N; ++i) y[i] = x[i] + QV_G_HALF_DT * k1[i];
    qv_g_derivatives(y, r, k2);
    for (i = 0; i < 3 * QV_G_N; ++i) y[i] = x[i] + QV_G_HALF_DT * k2[i];
    qv_g_derivatives(y, r, k3);
    for (i = 0; i < 3 * QV_G_N; ++i) y[i] = x[i] + QV_G_DT * k3[i];
    qv_g_derivatives(y, r, k4);
    for (i = 0; i < 3 * QV_G_N; ++i) x[i] = x[i] + QV_G_DT6 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
}}
{outer}
size_t qv_guidance_size(void)
{{
    return sizeof(struct qv_guidance);
}}

void qv_guidance_init(qv_guidance *s)
{{
    int i;
    for (i = 0; i < 3 * QV_G_N; ++i) s->x[i] = 0.0;
    for (i = 0; i < QV_G_N; ++i) {{
        s->unwrap[i] = 0.0;
        s->eta_d[i] = 0.0;
        s->setpoint[i] = 0.0;
    }}
    s->t0 = 0.0;
    s->started = 0.0;
    s->own = 0.0;
}}

static int qv_g_finite(const double *a, int m)
{{
    int i;
    for (i = 0; i < m; ++i) {{
        if (!(a[i] - a[i] == 0.0)) return 0;  /* NaN or an infinity */
    }}
    return 1;
}}

int qv_guidance_step(qv_guidance *s, double t, const double eta[QV_G_N], const double nu[QV_G_N],
                     double nu_d[QV_G_N], double nu_d_dot[QV_G_N])
{{
    double x[3 * QV_G_N], unwrap[QV_G_N], r[QV_G_N], f[3 * QV_G_N], a[QV_G_N], a_dot[QV_G_N];
    int i, j, code;
    if (!(t - t == 0.0)) return QV_G_ERR_T;
    if (!qv_g_finite(eta, QV_G_N)) return QV_G_ERR_ETA;
    if (!qv_g_finite(nu, QV_G_N)) return QV_G_ERR_NU;
    if (s->started == 0.0) {{  /* GuidanceLoop.start: at rest at the first measured pose */
        for (i = 0; i < QV_G_N; ++i) {{
            x[i] = eta[i];
            x[QV_G_N + i] = 0.0;
            x[2 * QV_G_N + i] = 0.0;
        }}
        qv_g_whole_turns(s, eta, unwrap);
    }} else {{
        for (i = 0; i < 3 * QV_G_N; ++i) x[i] = s->x[i];
        for (i = 0; i < QV_G_N; ++i) unwrap[i] = s->unwrap[i];
    }}
    /* reference_model.output: [eta_d, eta_d_dot, eta_d_ddot] at the tick */
    qv_g_target(s, unwrap, t, r);
    qv_g_derivatives(x, r, f);
    code = qv_g_outer_loop(eta, nu, x, f, f + QV_G_N, a, a_dot);  /* eta_d, clipped v_d, applied acc */
    if (code != QV_G_OK) return code;
    if (!qv_g_finite(a, QV_G_N) || !qv_g_finite(a_dot, QV_G_N)) return QV_G_ERR_RESULT;
    for (i = 0; i < QV_G_N; ++i) s->eta_d[i] = x[i];
    for (j = 0; j < QV_G_HOLD; ++j) {{  /* the model to the next tick, the target held over each step */
        qv_g_target(s, unwrap, t + j * QV_G_DT, r);
        qv_g_rk4(x, r);
    }}
    for (i = 0; i < 3 * QV_G_N; ++i) s->x[i] = x[i];
    for (i = 0; i < QV_G_N; ++i) s->unwrap[i] = unwrap[i];
    s->started = 1.0;
    for (i = 0; i < QV_G_N; ++i) {{
        nu_d[i] = a[i];
        nu_d_dot[i] = a_dot[i];
    }}
    return QV_G_OK;
}}

int qv_guidance_set_setpoint(qv_guidance *s, const double pose[QV_G_N])
{{
    int i;
    if (!qv_g_finite(pose, QV_G_N)) return QV_G_ERR_ETA;
    for (i = 0; i < QV_G_N; ++i) {{
        if (fabs(pose[i]) > QV_G_MAX_POSE) return QV_G_ERR_ETA;
    }}
    for (i = 0; i < QV_G_N; ++i) s->setpoint[i] = pose[i];
    s->own = 1.0;
    s->t0 = 0.0;
    qv_g_whole_turns(s, s->started != 0.0 ? s->x : pose, s->unwrap);
    return QV_G_OK;
}}

void qv_guidance_desired_pose(const qv_guidance *s, double eta_d[QV_G_N])
{{
    int i;
    for (i = 0; i < QV_G_N; ++i) eta_d[i] = s->eta_d[i];
}}

void qv_guidance_state(const qv_guidance *s, double x[3 * QV_G_N])
{{
    int i;
    for (i = 0; i < 3 * QV_G_N; ++i) x[i] = s->x[i];
}}
"""


def _outer_loop_c(form: str) -> str:
    """The C of the outer loop's ``form`` ("euler6", "plane3", "quaternion6") from ``qv_guidance_outer.c``."""
    text = Path(__file__).with_name("qv_guidance_outer.c").read_text()
    sections = dict(re.findall(r"/\* @@ (\w+):[^\n]*\*/\n(.*?)(?=/\* @@ |\Z)", text, flags=re.S))
    return "\n" + sections[form].rstrip("\n") + "\n"
