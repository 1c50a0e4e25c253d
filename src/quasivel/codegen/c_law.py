"""The control law of a scenario as dependency-free C99: ``qv_law.h`` and ``qv_law.c``.

The generated step mirrors the compiled kernel's law (:func:`quasivel.engine._kernel.law_n`):
``tau_cmd = M a_r + C(nu) v_c + D(nu) v_c + g(eta) + K_D s + k_I z (+ the kind's extra term)``
with ``s = nu~ + Lambda z`` (C(nu), g(eta) and the extra damping terms of D(nu) in the form of
the controller's model, 6 DOF or either 3-DOF plane: :mod:`quasivel.codegen.c_model`), the robust
term ``Upsilon^-T (beta o sat(Upsilon^-1 s / phi))`` of (37) where the scenario has a ``beta``,
and tau clipped to ``+-tau_max`` where it saturates.
Its constants are the controller's packed array (``kernel_arrays()``), cut at the offsets of
:func:`quasivel.engine._kernel.law_layout` (the one description of that layout) into named
``static const`` arrays, each number printed with ``%.17g`` (it reads back to the same double).

The controller state is explicit, as in the closed loop: ``z`` (14) and a PID's memory (the
previous error and whether there was one). One step computes tau from the current ``z_k``,
then ``z_{k+1} = z_k + h gate (nu_d - nu)`` with ``h = QV_PERIOD`` and ``gate`` 1, or 0 on an
axis a PID's anti-windup holds: the discrete form of the kernel's gated ``z_dot`` (14).

With ``[actuators] allocation = true`` the step also allocates the saturated tau to the
thrusters (:mod:`quasivel.codegen.c_alloc`, the kernel's ``allocate_into``) and
``qv_law_thrust`` returns the commanded thrust of the last step; without allocation ``QV_K`` is 0
and ``qv_law_thrust`` writes nothing and returns 0. The contract is in docs/codegen.md.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import ConfigError
from .c_literals import c_array, c_double

if TYPE_CHECKING:
    from .checks import DissipationRule, Rule

__all__ = ["CLaw", "c_law", "control_period", "write_c_law", "RESULT_CODES"]

#: Codes ``qv_law_step`` returns (0 is success); the header defines them by these names.
RESULT_CODES = {"QV_OK": 0, "QV_ERR_ETA": 1, "QV_ERR_NU": 2, "QV_ERR_NU_D": 3, "QV_ERR_NU_D_DOT": 4,
                "QV_ERR_RESULT": 5}


def control_period(scenario) -> float:
    """The control period h of a scenario (s): its ``control_period``, else its ``dt``.

    The rule of :meth:`quasivel.control.RealTimeLaw.from_scenario` (tests/test_codegen.py
    checks that the two agree), without compiling the real-time law.

    Parameters
    ----------
    scenario : Scenario
    """
    return scenario.control_period


@dataclass(frozen=True)
class CLaw:
    """The generated C law: the header and source texts, and what they hold.

    Attributes
    ----------
    header, source : str
        Contents of ``qv_law.h`` and ``qv_law.c``.
    n : int
        Degrees of freedom (``QV_N``).
    period : float
        Control period h (s), ``QV_PERIOD``.
    controller : str
        The law's name (``gvc``, ``slotine_li``, ``pid``, ``computed_torque``, ``smc``).
    saturated : bool
        Whether some axis is clipped to a finite ``tau_max``.
    robust : bool
        Whether the robust term of (37) is on (some ``beta_i > 0``).
    k : int
        Thrusters the step allocates to (``QV_K``); 0 without allocation.
    allocation : str or None
        The allocation method (``"qp"``, ``"pinv"``), None without allocation.
    gains : tuple
        With ``tunable``: the tunable gains ``((name, values, description), ...)`` in the order
        of ``qv_law_set_gain``'s blocks (:mod:`quasivel.codegen.c_gains`); else empty.
    gain_rules : tuple of Rule
        With ``tunable``: the rule ``qv_law_set_gain`` applies to each block of ``gains``
        (:data:`quasivel.codegen.checks.GAIN_RULES`); else empty.
    dissipation : DissipationRule or None
        For gvc and slotine_li, Theorem 1's dissipation on the reference's range
        (:func:`quasivel.codegen.checks.dissipation_bounds`); else None.
    """

    header: str
    source: str
    n: int
    period: float
    controller: str
    saturated: bool
    robust: bool
    k: int = 0
    allocation: str | None = None
    gains: tuple = ()
    gain_rules: tuple[Rule, ...] = ()
    dissipation: DissipationRule | None = None


def c_law(scenario, controller: str | None = None, tunable: bool = False) -> CLaw:
    """Generate the C law of ``scenario`` (its own controller, or ``controller`` by name).

    Parameters
    ----------
    scenario : Scenario
        Its controller, with its model's constants, and its control period (:func:`control_period`).
    controller : str, optional
        A controller name resolved by :meth:`Scenario.controller_for` (e.g. ``"pid"``);
        default the scenario's own.
    tunable : bool
        Keep the gains in each ``qv_law`` and generate ``qv_law_set_gain``
        (:mod:`quasivel.codegen.c_gains`; the FMUs' gain parameters); default ``static const``.

    Returns
    -------
    CLaw

    Raises
    ------
    ConfigError
        No gains for ``controller``, a gain or limit the scenario loader would refuse (the rules of
        :mod:`quasivel.codegen.checks`, Theorem 1's dissipation on the reference's range), or a
        constant that cannot be written.
    """
    import numpy as np

    from ..engine import layout
    from .c_alloc import c_alloc
    from .c_gains import kind_name, tunable_parts
    from .c_model import coriolis_c, damping_terms_c, has_restoring, restoring_c
    from .checks import check_controller, dissipation_bounds

    from .. import features

    ctrl = scenario.controller if controller is None else scenario.controller_for(controller)
    features.check("c_code", scenario, ctrl)
    n = int(ctrl.model.dof)
    plane = getattr(ctrl.model, "plane", None)
    h = control_period(scenario)
    c = np.asarray(ctrl.kernel_arrays(), dtype=float)
    nn = n * n
    KD, H, KI, LAM, TMAX, KIND, G1, G2, G3, ROB, BETA, PHI, UI = layout.law_offsets(n)
    if c.size != layout.law_size(n):
        raise ConfigError(f"controller {ctrl.name}: packed law has {c.size} entries, expected {layout.law_size(n)}")
    kind = int(c[KIND])
    check_controller(ctrl, kind_name(kind), scenario.source)  # the loader's rules, from one table
    dissipation = dissipation_bounds(scenario, ctrl)  # and its Theorem 1 check on the reference's range
    kinds = {layout.LAW28: "QV_LAW28", layout.PID: "QV_PID", layout.COMPUTED_TORQUE: "QV_COMPUTED_TORQUE",
             layout.SMC: "QV_SMC"}
    tau_max = c[TMAX:TMAX + n]
    saturated = bool(np.any(np.isfinite(tau_max)))
    robust = bool(c[ROB] > 0.0)
    alloc = c_alloc(scenario)
    tun = tunable_parts(ctrl, kind) if tunable else None
    k = 0 if alloc is None else alloc.k
    method = "none" if alloc is None else alloc.method
    from .._version import version

    origin = Path(scenario.source).name if scenario.source else f"scenario {scenario.name}"
    form = {None: "", "horizontal": " (surge, sway, yaw)", "vertical": " (surge, heave, pitch: the vertical plane)"}
    tag = f"{ctrl.name} law of scenario {scenario.name}, {n} DOF{form[plane if n == 3 else None]}"
    origin = f"{origin} by quasivel {version()}"
    header = _HEADER.format(tag=tag, origin=origin, n=n, period=c_double(h), name=ctrl.name,
                            saturated=int(saturated), robust=int(robust), k=k, allocation=int(k > 0),
                            method=method, tunable=int(tunable), tun_doubles=tun["doubles"] if tun else "",
                            tun_header=tun["header"] if tun else "",
                            codes="\n".join(f"#define {k:<16s} {v}" for k, v in RESULT_CODES.items()))
    data = "\n".join([
        c_array("qv_M", c[0:nn], "M of the controller's model (kg, kg m, kg m^2), row-major; zeros for a "
                                "model-free law"),
        c_array("qv_D_lin", c[nn:2 * nn], "linear damping D_lin (N s/m, N m s/rad), row-major"),
        c_array("qv_D_quad", c[2 * nn:3 * nn], "quadratic damping D_quad, D[i][j] = D_lin[i][j] + D_quad[i][j] |nu_j|"),
        c_array("qv_K_D", c[KD:KD + nn], "velocity gain K_D (Upsilon^-T k_D Upsilon^-1 of (27) for gvc), row-major"),
        *([c_array("qv_hydro", c[H:H + 8], "[W, B (N), r_g (m, 3), r_b (m, 3)] for g(eta) (Fossen 2011, eq. 4.6)",
                  per_line=4)] if has_restoring(n, plane) else []),
        c_array("qv_k_I", c[KI:KI + n], "integral gain k_I of (13)/(28) (K_I of a PID)"),
        c_array("qv_Lambda", c[LAM:LAM + n], "Lambda of nu_r = nu_d + Lambda z (15)"),
        c_array("qv_tau_max", tau_max, "actuator limits (N, N m); HUGE_VAL: the axis is not saturated"),
        c_array("qv_g1", c[G1:G1 + n], "the kind's gain 1: computed torque K_P, smc K, pid K_D"),
        c_array("qv_g2", c[G2:G2 + n], "the kind's gain 2: computed torque K_I, smc phi, pid anti-windup (1 on)"),
        c_array("qv_beta", c[BETA:BETA + n], "beta of the robust term of (37)"),
        c_array("qv_phi", c[PHI:PHI + n], "boundary layer phi of (37); 0: the sign function, sgn(0) = 0"),
        c_array("qv_Upsilon_inv", c[UI:UI + nn], "Upsilon^-1 of the controller's model (I without one), s_xi = "
                                               "Upsilon^-1 s"),
    ])
    on = alloc is not None
    # the model's extra damping terms, none for a model-free PID (as the kernel's LawX and RealTimeLaw)
    terms = np.zeros((0, 5)) if kind == layout.PID else getattr(ctrl.model, "damping_terms", np.zeros((0, 5)))
    source = _SOURCE.format(tag=tag, origin=origin, data=data, kind=kinds[kind], robust=int(robust),
                            coriolis=coriolis_c(n, plane), restoring=restoring_c(n, plane),
                            terms=damping_terms_c(terms, ctrl.model.labels),
                            alloc=alloc.source if on else "", member=_F_MEMBER if on else "",
                            init=_F_INIT if on else "", thrust=_THRUST_ON if on else _THRUST_OFF,
                            allocate=_F_ALLOCATE if on else "")
    if tun is not None:  # the step reads the instance's gains; the constants only initialize them
        head, sep, step = source.partition("int qv_law_step(qv_law *s,")
        for g in ("K_D", "k_I", "Lambda", "g1", "g2"):
            step = step.replace(f"qv_{g}[", f"s->{g}[")
        head = head.replace("/* commanded tau of the last step (N, N m) */\n",
                            "/* commanded tau of the last step (N, N m) */\n" + tun["member"], 1)
        head = head.replace("    s->started = 0.0;\n}", tun["init"] + "    s->started = 0.0;\n}", 1)
        head = head.replace("\nsize_t qv_law_size(void)", tun["data"] + "\n" + tun["function"] + "\nsize_t qv_law_size(void)", 1)
        source = head + sep + step
    return CLaw(header=header, source=source, n=n, period=h, controller=ctrl.name, saturated=saturated,
                robust=robust, k=k, allocation=None if alloc is None else alloc.method,
                gains=tun["blocks"] if tun else (), gain_rules=tun["rules"] if tun else (),
                dissipation=dissipation)


def write_c_law(scenario, out, controller: str | None = None) -> tuple[Path, Path]:
    """Write ``out/qv_law.h`` and ``out/qv_law.c`` (``out`` created) for :func:`c_law`.

    Parameters
    ----------
    scenario : Scenario
    out : str or Path
        Output directory.
    controller : str, optional
        As in :func:`c_law`.

    Returns
    -------
    (Path, Path)
        The header and the source written.
    """
    law = c_law(scenario, controller)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    h, c = out / "qv_law.h", out / "qv_law.c"
    h.write_text(law.header)
    c.write_text(law.source)
    return h, c


_HEADER = """\
/* qv_law.h: the {tag}, generated by `quasivel codegen` from {origin}.
 *
 * Dependency-free C99 (libm only): no allocation, no mutable global state. Call qv_law_step
 * once per control period QV_PERIOD; it computes tau from the current integral z_k, then
 * updates z_{{k+1}} = z_k + QV_PERIOD * gate * (nu_d - nu) (gate 1, or 0 on an axis a PID's
 * anti-windup holds). With QV_ALLOCATION 1 the step also allocates the saturated tau to the
 * QV_K thrusters (tau = T f, f_min <= f <= f_max; method QV_ALLOC_METHOD) and qv_law_thrust
 * returns that commanded thrust; with QV_ALLOCATION 0, QV_K is 0 and qv_law_thrust returns 0.
 * Units: SI (m, rad, m/s, rad/s, N, N m); eta = [position, zyx Euler angles], nu body-fixed.
 */
#ifndef QV_LAW_H
#define QV_LAW_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {{
#endif

#define QV_N {n}              /* degrees of freedom */
#define QV_PERIOD {period}     /* control period h in seconds: the scenario's control_period, else its dt */
#define QV_LAW_NAME "{name}"  /* the control law */
#define QV_SATURATED {saturated}       /* 1: tau is clipped to +-tau_max on some axis */
#define QV_ROBUST {robust}          /* 1: the robust term beta sat(s_xi / phi) of (37) is on */
#define QV_K {k}              /* thrusters the step allocates to (0: no allocation, tau is the output) */
#define QV_ALLOCATION {allocation}     /* 1: qv_law_step also allocates tau to the thrusters */
#define QV_ALLOC_METHOD "{method}"  /* "qp": exact box-constrained least squares, "pinv": clipped pseudo-inverse */
#define QV_LAW_TUNABLE {tunable}     /* 1: the gains are in each qv_law and qv_law_set_gain changes them */
#define QV_LAW_DOUBLES (3 * QV_N + 1 + QV_K{tun_doubles})  /* a double[QV_LAW_DOUBLES] holds one qv_law (static storage) */

/* qv_law_step's result: 0, or which input holds a non-finite number (state then unchanged) */
{codes}

typedef struct qv_law qv_law;               /* opaque controller state */
size_t qv_law_size(void);                    /* bytes to allocate for one qv_law */
void   qv_law_init(qv_law *s);               /* z = 0 and any other memory cleared */
int    qv_law_step(qv_law *s, const double eta[QV_N], const double nu[QV_N],
                   const double nu_d[QV_N], const double nu_d_dot[QV_N], double tau[QV_N]);
void   qv_law_z(const qv_law *s, double z[QV_N]);              /* the integral z (m, rad) */
void   qv_law_tau_cmd(const qv_law *s, double tau_cmd[QV_N]);  /* tau of the last step before saturation */
int    qv_law_thrust(const qv_law *s, double *f);  /* f[0..QV_K-1] = thrust commanded by the last step (N);
                                                      returns QV_K (0 without allocation: f untouched) */
{tun_header}
#ifdef __cplusplus
}}
#endif

#endif /* QV_LAW_H */
"""

_F_MEMBER = "    double f[QV_K];       /* thrust f_cmd commanded by the last step (N) */\n"
_F_INIT = "    for (i = 0; i < QV_K; ++i)\n        s->f[i] = 0.0;\n"
_THRUST_ON = """\
int qv_law_thrust(const qv_law *s, double *f)
{
    int j;
    for (j = 0; j < QV_K; ++j)
        f[j] = s->f[j];
    return QV_K;
}
"""
_THRUST_OFF = """\
int qv_law_thrust(const qv_law *s, double *f)
{
    (void)s;  /* no allocation: there is no thrust to return */
    (void)f;
    return 0;
}
"""
# the allocation of the saturated tau, before any state changes (the kernel's allocate_into)
_F_ALLOCATE = """\
    {
        double f_new[QV_K];
        qv_allocate(ta, f_new);
        for (j = 0; j < QV_K; ++j)
            if (!isfinite(f_new[j]))
                return QV_ERR_RESULT;
        for (j = 0; j < QV_K; ++j)
            s->f[j] = f_new[j];
    }
"""
_SOURCE = """\
/* qv_law.c: the {tag}, generated by `quasivel codegen` from {origin}.
 * The law of quasivel.engine._kernel.law_n; do not edit (regenerate). Build: cc -std=c99 -O2 -c qv_law.c (link -lm).
 */
#include <math.h>

#include "qv_law.h"

/* law kinds: the family (28) (gvc (13), slotine_li (38)), PID, computed torque, integral sliding mode */
#define QV_LAW28 0
#define QV_PID 1
#define QV_COMPUTED_TORQUE 2
#define QV_SMC 3

struct qv_law {{
    double z[QV_N];       /* integral (14) of the velocity error (m, rad) */
    double e_prev[QV_N];  /* PID: the velocity error nu_d - nu of the last step */
    double started;       /* PID: 1 after the first step (the derivative term is on) */
    double tau_cmd[QV_N]; /* commanded tau of the last step (N, N m) */
{member}}};

/* C99 static assertion: a double[QV_LAW_DOUBLES] holds a qv_law */
typedef char qv_law_fits[(sizeof(struct qv_law) <= QV_LAW_DOUBLES * sizeof(double)) ? 1 : -1];

static const int qv_kind = {kind};
static const int qv_robust = {robust};

{data}
{alloc}
size_t qv_law_size(void)
{{
    return sizeof(struct qv_law);
}}

void qv_law_init(qv_law *s)
{{
    int i;
    for (i = 0; i < QV_N; ++i) {{
        s->z[i] = 0.0;
        s->e_prev[i] = 0.0;
        s->tau_cmd[i] = 0.0;
    }}
{init}    s->started = 0.0;
}}

void qv_law_z(const qv_law *s, double z[QV_N])
{{
    int i;
    for (i = 0; i < QV_N; ++i)
        z[i] = s->z[i];
}}

void qv_law_tau_cmd(const qv_law *s, double tau_cmd[QV_N])
{{
    int i;
    for (i = 0; i < QV_N; ++i)
        tau_cmd[i] = s->tau_cmd[i];
}}

{thrust}
static int qv_finite(const double v[QV_N])
{{
    int i;
    for (i = 0; i < QV_N; ++i)
        if (!isfinite(v[i]))
            return 0;
    return 1;
}}

static double qv_clip(double v, double lo, double hi)
{{
    return v < lo ? lo : (v > hi ? hi : v);
}}

/* out = C(nu) v for the controller's M */
static void qv_coriolis_times(const double nu[QV_N], const double v[QV_N], double out[QV_N])
{{
    double a[QV_N];
    int i, j;
    for (i = 0; i < QV_N; ++i) {{
        double acc = 0.0;
        for (j = 0; j < QV_N; ++j)
            acc += qv_M[i * QV_N + j] * nu[j];
        a[i] = acc;
    }}
{coriolis}}}

int qv_law_step(qv_law *s, const double eta[QV_N], const double nu[QV_N],
                const double nu_d[QV_N], const double nu_d_dot[QV_N], double tau[QV_N])
{{
    double e[QV_N], a_r[QV_N], v_c[QV_N], sl[QV_N], rob[QV_N], tc[QV_N], ta[QV_N], z_next[QV_N];
    int i, j;
    if (!qv_finite(eta))
        return QV_ERR_ETA;
    if (!qv_finite(nu))
        return QV_ERR_NU;
    if (!qv_finite(nu_d))
        return QV_ERR_NU_D;
    if (!qv_finite(nu_d_dot))
        return QV_ERR_NU_D_DOT;
    for (i = 0; i < QV_N; ++i) {{
        const double z = s->z[i];
        e[i] = nu_d[i] - nu[i];                                     /* nu~ */
        if (qv_kind == QV_COMPUTED_TORQUE)
            a_r[i] = nu_d_dot[i] + qv_g1[i] * e[i] + qv_g2[i] * z;  /* nu_d_dot + K_P nu~ + K_I z */
        else
            a_r[i] = nu_d_dot[i] + qv_Lambda[i] * e[i];             /* nu_r_dot (15) */
        v_c[i] = qv_kind == QV_LAW28 ? nu_d[i] + qv_Lambda[i] * z : nu[i];  /* nu_r (15), else nu */
        sl[i] = e[i] + qv_Lambda[i] * z;                           /* s = nu~ + Lambda z */
    }}
    qv_coriolis_times(nu, v_c, tc);
    for (i = 0; i < QV_N; ++i) {{                                  /* + D(nu) v_c */
        double acc = 0.0;
        for (j = 0; j < QV_N; ++j)
            acc += (qv_D_lin[i * QV_N + j] + qv_D_quad[i * QV_N + j] * fabs(nu[j])) * v_c[j];
        tc[i] += acc;
    }}
{terms}{restoring}    if (qv_robust) {{  /* beta o sat(s_xi / phi), s_xi = Upsilon^-1 s */
        for (j = 0; j < QV_N; ++j) {{
            double sx = 0.0, r;
            int k;
            for (k = 0; k < QV_N; ++k)
                sx += qv_Upsilon_inv[j * QV_N + k] * sl[k];
            if (qv_phi[j] > 0.0)
                r = qv_clip(sx / qv_phi[j], -1.0, 1.0);
            else
                r = sx > 0.0 ? 1.0 : (sx < 0.0 ? -1.0 : 0.0);
            rob[j] = qv_beta[j] * r;
        }}
    }}
    for (i = 0; i < QV_N; ++i) {{
        const double z = s->z[i];
        double acc = qv_k_I[i] * z, gate = 1.0;
        for (j = 0; j < QV_N; ++j)
            acc += qv_M[i * QV_N + j] * a_r[j] + qv_K_D[i * QV_N + j] * sl[j];  /* M a_r + K_D s */
        tc[i] += acc;
        if (qv_robust) {{                                         /* + Upsilon^-T (beta o sat) */
            double rt = 0.0;
            for (j = 0; j < QV_N; ++j)
                rt += qv_Upsilon_inv[j * QV_N + i] * rob[j];
            tc[i] += rt;
        }}
        if (qv_kind == QV_SMC)
            tc[i] += qv_g1[i] * qv_clip(sl[i] / qv_g2[i], -1.0, 1.0);  /* K sat(s / phi) */
        else if (qv_kind == QV_PID && s->started > 0.0)
            tc[i] += qv_g1[i] * (e[i] - s->e_prev[i]) / QV_PERIOD;  /* K_D (nu~ - nu~_prev) / h */
        ta[i] = qv_clip(tc[i], -qv_tau_max[i], qv_tau_max[i]);
        if (qv_kind == QV_PID && qv_g2[i] > 0.0)                    /* anti-windup: hold z while saturating */
            gate = (ta[i] != tc[i] && e[i] * tc[i] > 0.0) ? 0.0 : 1.0;
        z_next[i] = z + QV_PERIOD * (gate * e[i]);                  /* z_{{k+1}} = z_k + h gate nu~ (14) */
    }}
    if (!qv_finite(tc) || !qv_finite(z_next))
        return QV_ERR_RESULT;
{allocate}    for (i = 0; i < QV_N; ++i) {{
        s->z[i] = z_next[i];
        s->e_prev[i] = e[i];
        s->tau_cmd[i] = tc[i];
        tau[i] = ta[i];                                             /* after every input was read */
    }}
    s->started = 1.0;
    return QV_OK;
}}
"""
