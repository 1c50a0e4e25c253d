"""Compiled closed loop: plant, environment, thrusters, sensors, control law and RK4, one named structure per block.

The blocks, each a function with its constants in a named structure (a tuple of arrays that
numba compiles away), called from the loop and inlined into it by LLVM
(:data:`~quasivel.engine._kernel_metrics.LLVM_INLINE_THRESHOLD`), live by concept:

* :mod:`quasivel.engine._kernel_plant`: the plant (1)-(2) with a current (Fossen 2011, eq. 10.1),
  :data:`~quasivel.engine._kernel_plant.Plant`; the model's variant (3-DOF horizontal or vertical,
  6 DOF with Euler angles or a quaternion) is a compile-time constant;
* :mod:`quasivel.engine._kernel_law`: the control law (28)/(34) with the robust term of (37) and the
  baselines, on the flat law array ``c`` (below) and :data:`~quasivel.engine._kernel_law.LawX`;
* :mod:`quasivel.engine._kernel_blocks`: the desired velocity and the current as tables, the thrusters
  (allocation and dynamics), the sensors' delay line;
* :mod:`quasivel.engine._kernel_metrics`: the per-run metrics of a batch.

(The cache directory is keyed on every one of these files, :mod:`quasivel._cache`: an edited
block recompiles every entry.)

The closed-loop state is explicit: ``x = [eta (ne), nu (n), z (n)]`` (ne = n, or 7 with a
quaternion), described once by :func:`state_layout`; the controller's and the actuators' memory
is :data:`Loop` (per run); scratch is :data:`Work` (per thread).

The law array ``c = [M, D_lin, D_quad, K_D (n x n each), W, B, r_g, r_b, k_I (n), Lambda (n),
tau_max (n), kind, g1 (n), g2 (n), g3 (n), robust, beta (n), phi (n), Upsilon^-1 (n x n)]``
(:func:`law_size`, offsets by :func:`~quasivel.engine._kernel_law.law_layout`, the one description of
that layout, which the C code generator reads too) stays flat: it is what
:class:`quasivel.control.RealTimeLaw` and the generated C code carry.

The stopping rule ``lim = [bound on |x| (ne + 2n), bound on |tau_cmd| (n), cos_min]``: a run stops
with :data:`BOUND` (or :data:`NONFINITE`) when a state component or the commanded force leaves its
bound, and with :data:`SINGULAR` when, with Euler angles, ``|cos(theta)| < cos_min`` at a step's end
or at any RK4 stage; ``info = [quantity, value]`` then says which (index into ``x``, or ``ne + 2n + i``
for ``tau_cmd[i]``).
"""

from __future__ import annotations

import math
from collections import namedtuple

import numba as nb
import numpy as np

from ..model.kinematics import PITCH_SINGULARITY_MARGIN
from ._kernel_blocks import (BLOCK, Act, Env, RefArrays, Sens, allocate_into, fill_current, fill_table,  # noqa: F401
                             record, reference_row, thrust_update)
from ._kernel_law import COMPUTED_TORQUE, LAW28, PID, SMC, LawX, law_layout, law_n, sliding_xi  # noqa: F401
from ._kernel_metrics import (AFTER, AXIS_METRICS, FLAGS, SCALAR_METRICS, accumulate, block,  # noqa: F401
                              finish_metrics, inline, metrics_size)
from ._kernel_state import Loop, Work, new_work  # noqa: F401
from ..guidance.kernel import outer_loop_row
from ._kernel_plant import (E6, H3, Q6, V3, Plant, add_damping_times, body_current, coriolis_times,  # noqa: F401
                            derivatives_v, euler_of_R, eta_length, rotation_euler, rotation_quat,
                            variant)

#: Kernel status codes: finished; a non-finite state or force; pitch at the singularity;
#: a state or force beyond its divergence bound (finite but meaningless).
OK, NONFINITE, SINGULAR, BOUND = 0, 1, 2, 3

_FLAGS = FLAGS

#: The run's clock: start time and step (s), number of RK4 steps, control hold (steps), log period (steps).
Clock = namedtuple("Clock", "t0 dt n_steps hold log_every")
#: entry points, compiled once and cached on disk across processes
jit = nb.njit(cache=True, **_FLAGS)


def state_layout(v: int) -> dict:
    """The one description of the closed-loop state ``x``: the slice of each part for variant ``v``.

    Parameters
    ----------
    v : int
        The model variant (:func:`~quasivel.engine._kernel_plant.variant`).
    """
    ne = eta_length(v)
    n = 3 if v in (H3, V3) else 6
    return {"eta": slice(0, ne), "nu": slice(ne, ne + n), "z": slice(ne + n, ne + 2 * n), "size": ne + 2 * n,
            "n": n, "ne": ne}


def law_size(n: int) -> int:
    return 5 * n * n + 8 + 8 * n + 2


def bounds_size(n: int, ne: int | None = None) -> int:
    """Length of the stopping rule ``lim = [|x| bound (ne + 2n), |tau_cmd| bound (n), cos_min]``.

    Parameters
    ----------
    n : int
        Degrees of freedom.
    ne : int, optional
        Length of eta (default n; 7 with a quaternion).
    """
    return (n if ne is None else ne) + 3 * n + 1


def state_size(n: int) -> int:
    """Length of the law's own state ``cs = [gate (n), e_prev (n), started]``.

    Parameters
    ----------
    n : int
        Degrees of freedom.
    """
    return 2 * n + 1


def initial_state(n: int) -> np.ndarray:
    cs = np.zeros(2 * n + 1)
    cs[:n] = 1.0
    return cs


def n_log_samples(n_steps: int, log_every: int) -> int:
    """Rows that a run writes: every ``log_every`` steps, plus the final state.

    Parameters
    ----------
    n_steps, log_every : int
        RK4 steps of the run, and steps between two log rows.
    """
    return (n_steps + log_every - 1) // log_every + 1


def log_width(n: int, ne: int, k: int) -> int:
    """Columns of a log row ``[x (ne + 2n), nu_d, tau_cmd, tau (n each), L, f (k), f_cmd (k)]``.

    Parameters
    ----------
    n, ne, k : int
        Degrees of freedom, length of eta, thrusters.
    """
    return ne + 5 * n + 1 + 2 * k


# ----------------------------------------------------------------------------- what the controller knows
@block
def euler_view(x, y, R, v, n, ne):
    """``y[:3n] = [eta, nu, z]`` with Euler angles, from the quaternion state ``x`` (Q6 only)."""
    rotation_quat(x, 3, R)
    for j in range(3):
        y[j] = x[j]
    euler_of_R(R, y, 3)
    for j in range(2 * n):
        y[n + j] = x[ne + j]


@block
def measure(x, x0, lp, sens, i, k, y, R, v, n, ne):
    """``y = [eta, nu](t_i - delay) + bias + noise row k`` and the controller's z (the discrete controller's input).

    The delay line ``lp.ring`` holds the true ``[eta, nu]`` of the last ``delay + 1`` steps; before
    t = 0 the state is ``x0``. With a quaternion the angle offsets are a rotation,
    ``q_meas = q (x) q(offsets)`` (:func:`quasivel.model.sensors.measure`), and ``y`` holds the Euler
    angles of ``q_meas``.
    """
    D = sens.delay
    src = x0
    if i >= D:
        src = lp.ring[(i - D) % lp.ring.shape[0]]
    if v == Q6:
        hp, ht, hs = 0.5 * sens.noise[k, 3], 0.5 * sens.noise[k, 4], 0.5 * sens.noise[k, 5]
        cp, sp, ct, st, cy, sy = math.cos(hp), math.sin(hp), math.cos(ht), math.sin(ht), math.cos(hs), math.sin(hs)
        d0 = cp * ct * cy + sp * st * sy
        d1 = sp * ct * cy - cp * st * sy
        d2 = cp * st * cy + sp * ct * sy
        d3 = cp * ct * sy - sp * st * cy
        q0, q1, q2, q3 = src[3], src[4], src[5], src[6]
        y[12] = q0 * d0 - q1 * d1 - q2 * d2 - q3 * d3  # q (x) d, scratch in y[12:16] (z comes last)
        y[13] = q0 * d1 + q1 * d0 + q2 * d3 - q3 * d2
        y[14] = q0 * d2 - q1 * d3 + q2 * d0 + q3 * d1
        y[15] = q0 * d3 + q1 * d2 - q2 * d1 + q3 * d0
        rotation_quat(y, 12, R)
        for j in range(3):
            y[j] = src[j] + sens.noise[k, j]
        euler_of_R(R, y, 3)
        for j in range(n):
            y[n + j] = src[ne + j] + sens.noise[k, n + j]
    else:
        for j in range(n):
            y[j] = src[j]
        for j in range(n):
            y[n + j] = src[ne + j]
        for j in range(2 * n):
            y[j] += sens.noise[k, j]
    for j in range(n):
        y[2 * n + j] = x[ne + n + j]


@block
def law_current(y, CT, row, wk, v, n):
    """The body current the controller's feed-forward uses: from the known NED current and its attitude ``y``."""
    R = wk.R
    if n == 6:
        rotation_euler(y[3], y[4], y[5], R)
    else:
        R[0] = math.cos(y[2])
        R[3] = math.sin(y[2])
    body_current(CT[row], R, v, y, n, wk.lnuc, wk.tmp, n)


# ----------------------------------------------------------------------------- integrator
@block
def out_of_bounds(v, lim, lo, info, q0, count):
    """First ``j < count`` with ``not |v[j]| <= lim[lo + j]`` (NaN included): sets ``info = [q0 + j, v[j]]``.

    Returns NONFINITE or BOUND for that component, OK if there is none.
    """
    status = OK
    for j in range(count):
        if status == OK and not abs(v[j]) <= lim[lo + j]:
            status = BOUND if math.isfinite(v[j]) else NONFINITE
            info[0] = q0 + j
            info[1] = v[j]
    return status


@block
def advance(x, x0, i0, i1, clk, p, c, lx, env, act, sens, flags, T, ref, CT, lp, wk, log, log_t, k, mt,
            use_metrics, lim, info, feat, v, n, ne):
    """Advance one run over steps [i0, i1) with the reference (and current) tables of this block.

    Per step: the sensors record the state; at a control tick (every ``hold`` steps) the
    controller reads the state (or, with sensors, its delayed noisy measurement), evaluates
    the law (its tau_cmd must be within its bound), with the discrete integrator updates z,
    and with thrusters allocates; the thrusters respond (their force ``T f`` is the tau of
    the step); a sample (log row and/or metrics) is taken; one RK4 step with tau held. Samples
    are also taken after the last step when ``i1 == n_steps``. The run stops by the rule
    ``lim`` (module docstring). Returns ``(status, step, k)``: ``step`` is the number of steps
    done when the run stopped; ``info`` names the component that stopped it.

    ``clk`` is :data:`Clock`. ``feat`` (``None`` or 1, a compile-time constant like ``v``: numba prunes
    a branch on ``feat is not None`` by type, not one on a literal 0) says whether the
    real-vehicle features (current, thrusters, sensors, discrete integrator, feed-forward) may be
    on: with ``feat`` None their branches are pruned and the loop is the paper's closed
    loop alone, as fast as the kernel before them (``benchmarks/run.py --only 9``); with ``feat``
    True each is on where its structure is non-empty (or its flag set).

    With a pose reference (``ref.pose`` has rows; ``feat`` True, the discrete integrator) the
    controller's nu_d and nu_d_dot are the outer loop's (:func:`~quasivel.guidance.kernel.outer_loop_row`)
    at the measurement of each tick, written into the tick's row of ``T`` and held in ``lp.nud`` over
    the period (the log, the metrics and z see the nu_d the law was given).
    """
    t0, dt, n_steps, hold, log_every = clk
    m = ne + 2 * n
    h2 = 0.5 * dt
    t_end = t0 + n_steps * dt
    cos_min = lim[m + n]
    current = thrusters = sensors = discrete = ff = guided = False
    if feat is not None:
        guided = ref.pose.shape[0] > 0
        current = env.times.shape[0] > 0
        thrusters = act.T.shape[1] > 0
        sensors = sens.noise.shape[0] > 0
        discrete = flags[0] != 0
        ff = flags[1] != 0
    kf = act.T.shape[1]
    K, xs, y = wk.K, wk.xs, wk.y
    tau_cmd, tau, cs = lp.tau_cmd, lp.tau, lp.cs
    status = OK
    step = i1
    for i in range(i0, i1 + 1):
        if i == i1 and i1 < n_steps:
            break
        row = 2 * (i - i0)
        t = t0 + i * dt
        if feat is not None and sensors:
            record(lp.ring, x, i, ne + n)
        if i % hold == 0:
            if feat is not None and sensors:
                measure(x, x0, lp, sens, i, i // hold, y, wk.R, v, n, ne)
            elif v == Q6:
                euler_view(x, y, wk.R, v, n, ne)
            yy = y if (sensors or v == Q6) else x
            if feat is not None and guided:
                outer_loop_row(yy, ref.pose, i // hold, ref.K_p, T, row, v == V3, v == Q6, n)
                for j in range(2 * n):
                    lp.nud[j] = T[row, j]
            if feat is not None and ff:
                law_current(yy, CT, row, wk, v, n)
            lp.L[0] = law_n(yy, T, row, c, lx, ff, wk.lnuc, tau_cmd, tau, wk.w, wk.a, wk.e, cs, hold * dt, v, n)
            inside = True
            for j in range(n):
                inside &= abs(tau_cmd[j]) <= lim[m + j]
            if not inside:
                status = out_of_bounds(tau_cmd, lim, m, info, m, n)
                step = i
                break
            if feat is not None and thrusters:
                allocate_into(act, tau, lp.f_cmd)
        elif feat is not None and guided:
            for j in range(2 * n):
                T[row, j] = lp.nud[j]
        tau_use = tau
        if feat is not None and thrusters:
            thrust_update(act, lp.f, lp.f_cmd, lp.tau_app, n)
            tau_use = lp.tau_app
        if log_every > 0 and (i % log_every == 0 or i == n_steps):
            log_t[k] = t
            for j in range(m):
                log[k, j] = x[j]
            for j in range(n):
                log[k, m + j] = T[row, j]
                log[k, m + n + j] = tau_cmd[j]
                log[k, m + 2 * n + j] = tau_use[j]
            log[k, m + 3 * n] = lp.L[0]
            for j in range(kf):
                log[k, m + 3 * n + 1 + j] = lp.f[j]
                log[k, m + 3 * n + 1 + kf + j] = lp.f_cmd[j]
            k += 1
        if use_metrics:
            xt = x
            if v == Q6:
                euler_view(x, wk.yt, wk.R, v, n, ne)
                xt = wk.yt
            sliding_xi(xt, T, row, c, wk.rhs, n)
            accumulate(mt, t, t_end, dt, xt, T, row, tau_cmd, tau, tau_use, lp.L[0], wk.rhs, i == 0, n)
        if i == n_steps:
            break
        if feat is not None and discrete and i % hold == 0:  # z_{k+1} = z_k + h (nu_d(t_k) - y_nu,k), once tau_k and the sample are taken
            yy = y if (sensors or v == Q6) else x
            for j in range(n):
                x[ne + n + j] += hold * dt * (cs[j] * (T[row, j] - yy[n + j]))
        # classical RK4, tau held; stage s evaluated at xs with nu_d at t (row), t + dt/2 (row + 1),
        # t + dt/2 (row + 1), t + dt (row + 2); its slope goes to K[s m : (s + 1) m]
        st = OK
        for s in range(4):
            if s == 0:
                for j in range(m):
                    xs[j] = x[j]
            else:
                hs = dt if s == 3 else h2
                for j in range(m):
                    xs[j] = x[j] + hs * K[(s - 1) * m + j]
            st |= derivatives_v(xs, tau_use, T, row + (s + 1) // 2, CT, current, p, K, s * m, wk, cs, cos_min,
                                discrete, v, n, ne)
        if st != OK:
            status = st
            step = i
            info[0] = 4.0
            info[1] = x[4]
            break
        inside = True
        for j in range(m):
            x[j] += dt / 6.0 * (K[j] + 2.0 * K[m + j] + 2.0 * K[2 * m + j] + K[3 * m + j])
        if v == Q6:  # back onto the unit sphere (the quaternion's norm drifts at O(dt^5) per step)
            nq = math.sqrt(x[3] * x[3] + x[4] * x[4] + x[5] * x[5] + x[6] * x[6])
            for j in range(3, 7):
                x[j] /= nq
        for j in range(m):
            inside &= abs(x[j]) <= lim[j]
        if not inside:
            status = out_of_bounds(x, lim, 0, info, 0, m)
            step = i + 1
            break
        if v == E6 and abs(math.cos(x[4])) < cos_min:
            status = SINGULAR
            step = i + 1
            info[0] = 4.0
            info[1] = x[4]
            break
    return status, step, k


@block
def _run_v(x, t0, dt, n_steps, hold, log_every, p, c, lx, env, act, sens, flags, ref, log_t, log, mt, use_metrics,
           lim, info, feat, v, n, ne):
    wk = new_work(n, ne)
    kf = act.T.shape[1]
    cs = np.zeros(2 * n + 1)
    for i in range(n):
        cs[i] = 1.0
    lp = Loop(np.zeros(n), np.zeros(n), np.zeros(1), cs, np.zeros(kf), np.zeros(kf), np.zeros(n),
              np.zeros((sens.delay + 1, ne + n)), np.zeros(2 * n))
    x0 = x[: ne + n].copy()
    T = np.empty((2 * BLOCK + 1, 2 * n))
    CT = np.zeros((2 * BLOCK + 1, 6))
    k = np.int64(0)  # not the literal 0: advance is compiled for one type of k
    clk = Clock(t0, dt, n_steps, hold, log_every)
    status, step = OK, n_steps
    for i0 in range(0, n_steps + 1, BLOCK):
        i1 = min(i0 + BLOCK, n_steps)
        fill_table(t0, dt, i0, i1, ref, T, n)
        if feat is not None:
            fill_current(t0, dt, i0, i1, env, CT)
        status, step, k = advance(x, x0, i0, i1, clk, p, c, lx, env, act, sens, flags, T, ref, CT, lp, wk, log, log_t,
                                  k, mt, use_metrics, lim, info, feat, v, n, ne)
        if status != OK or i1 == n_steps:
            break
    if use_metrics and status == OK:
        finish_metrics(mt, t0 + n_steps * dt, dt, n_steps, n)
    return status, step, k


_RUN_DOC = """Integrate a closed loop of variant {v} from ``x`` (updated in place) for ``n_steps`` RK4 steps.

    The law is evaluated every ``hold`` steps and held in between (zero-order hold).
    Rows ``[x, nu_d, tau_cmd, tau, L, f, f_cmd]`` are written to ``log`` every ``log_every``
    steps and after the last step (``log_every = 0``: no log); ``use_metrics`` accumulates
    :data:`AXIS_METRICS` into ``mt``. ``p``: :data:`Plant`; ``c``, ``lx``: the law; ``env``,
    ``act``, ``sens``: :data:`Env`, :data:`Act`, :data:`Sens` (empty: off); ``flags = [discrete
    integrator, current feed-forward]``; ``ref``: :data:`RefArrays`. The run stops early by the
    rule ``lim`` (:func:`bounds_size` entries), writing ``info`` (2 entries). Returns
    ``(status, steps_done, rows_written)``; on failure ``x`` is the offending state.
    """

_PLAIN_DOC = """
    This entry has the real-vehicle features compiled out (:func:`advance`'s ``feat`` None):
    ``env``, ``act`` and ``sens`` are ignored and must be empty, ``flags`` zero.
    """


@jit
def runE6(x, t0, dt, n_steps, hold, log_every, p, c, lx, env, act, sens, flags, ref, log_t, log, mt,
          use_metrics, lim, info):
    return _run_v(x, t0, dt, n_steps, hold, log_every, p, c, lx, env, act, sens, flags, ref, log_t, log, mt,
                  use_metrics, lim, info, 1, E6, 6, 6)

@jit
def runE6_plain(x, t0, dt, n_steps, hold, log_every, p, c, lx, env, act, sens, flags, ref, log_t, log, mt,
                use_metrics, lim, info):
    return _run_v(x, t0, dt, n_steps, hold, log_every, p, c, lx, env, act, sens, flags, ref, log_t, log, mt,
                  use_metrics, lim, info, None, E6, 6, 6)

@jit
def runQ6(x, t0, dt, n_steps, hold, log_every, p, c, lx, env, act, sens, flags, ref, log_t, log, mt,
          use_metrics, lim, info):
    return _run_v(x, t0, dt, n_steps, hold, log_every, p, c, lx, env, act, sens, flags, ref, log_t, log, mt,
                  use_metrics, lim, info, 1, Q6, 6, 7)

@jit
def runQ6_plain(x, t0, dt, n_steps, hold, log_every, p, c, lx, env, act, sens, flags, ref, log_t, log, mt,
                use_metrics, lim, info):
    return _run_v(x, t0, dt, n_steps, hold, log_every, p, c, lx, env, act, sens, flags, ref, log_t, log, mt,
                  use_metrics, lim, info, None, Q6, 6, 7)

@jit
def runH3(x, t0, dt, n_steps, hold, log_every, p, c, lx, env, act, sens, flags, ref, log_t, log, mt,
          use_metrics, lim, info):
    return _run_v(x, t0, dt, n_steps, hold, log_every, p, c, lx, env, act, sens, flags, ref, log_t, log, mt,
                  use_metrics, lim, info, 1, H3, 3, 3)

@jit
def runH3_plain(x, t0, dt, n_steps, hold, log_every, p, c, lx, env, act, sens, flags, ref, log_t, log, mt,
                use_metrics, lim, info):
    return _run_v(x, t0, dt, n_steps, hold, log_every, p, c, lx, env, act, sens, flags, ref, log_t, log, mt,
                  use_metrics, lim, info, None, H3, 3, 3)

@jit
def runV3(x, t0, dt, n_steps, hold, log_every, p, c, lx, env, act, sens, flags, ref, log_t, log, mt,
          use_metrics, lim, info):
    return _run_v(x, t0, dt, n_steps, hold, log_every, p, c, lx, env, act, sens, flags, ref, log_t, log, mt,
                  use_metrics, lim, info, 1, V3, 3, 3)

@jit
def runV3_plain(x, t0, dt, n_steps, hold, log_every, p, c, lx, env, act, sens, flags, ref, log_t, log, mt,
                use_metrics, lim, info):
    return _run_v(x, t0, dt, n_steps, hold, log_every, p, c, lx, env, act, sens, flags, ref, log_t, log, mt,
                  use_metrics, lim, info, None, V3, 3, 3)


_VARIANT_DOC = {E6: "E6: 6 DOF, Euler angles", Q6: "Q6: 6 DOF, quaternion", H3: "H3: 3-DOF horizontal",
                V3: "V3: 3-DOF vertical"}
for _v, _f, _g in ((E6, runE6, runE6_plain), (Q6, runQ6, runQ6_plain), (H3, runH3, runH3_plain),
                   (V3, runV3, runV3_plain)):
    _f.__doc__ = _RUN_DOC.format(v=_VARIANT_DOC[_v])
    _g.__doc__ = _RUN_DOC.format(v=_VARIANT_DOC[_v]) + _PLAIN_DOC

#: The single-run entry point of each variant, with every real-vehicle feature available.
RUN = {E6: runE6, Q6: runQ6, H3: runH3, V3: runV3}
#: The single-run entry point of each variant with the real-vehicle features compiled out
#: (``env``, ``act``, ``sens`` must be empty and ``flags`` zero): the paper's closed loop.
RUN_PLAIN = {E6: runE6_plain, Q6: runQ6_plain, H3: runH3_plain, V3: runV3_plain}


# ----------------------------------------------------------------------------- batches
@inline  # the prange must be in the parallel entry; its body calls the compiled advance
def _batch_v(X, t0, dt, n_steps, hold, P, C, LX, ENV, ACT, SENS, flags, ref, MT, status, steps, chunk, LIM, INFO,
             feat, v, n, ne):
    B = X.shape[0]
    n_chunks = (B + chunk - 1) // chunk
    kf = ACT.T.shape[2]
    for ch in nb.prange(n_chunks):
        b0 = ch * chunk
        b1 = min(b0 + chunk, B)
        nb_ = b1 - b0
        wk = new_work(n, ne)
        TC, TA, LB = np.zeros((nb_, n)), np.zeros((nb_, n)), np.zeros((nb_, 1))
        CS = np.zeros((nb_, 2 * n + 1))
        F, FC, TP, ND = np.zeros((nb_, kf)), np.zeros((nb_, kf)), np.zeros((nb_, n)), np.zeros((nb_, 2 * n))
        RING = np.zeros((nb_, SENS.delay.max() + 1 if SENS.delay.shape[0] > 0 else 1, ne + n))
        X0 = np.zeros((nb_, ne + n))
        for b in range(nb_):
            for i in range(n):
                CS[b, i] = 1.0
            for j in range(ne + n):
                X0[b, j] = X[b0 + b, j]
        T = np.empty((2 * BLOCK + 1, 2 * n))
        CT = np.zeros((2 * BLOCK + 1, 6))
        log_t, log = np.empty(0), np.empty((0, 0))
        clk = Clock(t0, dt, n_steps, hold, 0)
        for i0 in range(0, n_steps + 1, BLOCK):
            i1 = min(i0 + BLOCK, n_steps)
            fill_table(t0, dt, i0, i1, ref, T, n)
            for b in range(b0, b1):
                if status[b] != OK:
                    continue
                r = b - b0
                p = Plant(P.M[b], P.Minv[b], P.M_RB[b], P.M_A[b], P.D_lin[b], P.D_quad[b], P.d_terms[b],
                          P.restoring[b])
                lx = LawX(LX.M_A[b], LX.d_terms[b])
                env = Env(ENV.times[b], ENV.values[b])
                act = Act(ACT.T[b], ACT.f_min[b], ACT.f_max[b], ACT.weights[b], ACT.alpha[b], ACT.rate[b], ACT.method)
                D = SENS.delay[b] if SENS.delay.shape[0] > 0 else 0
                sens = Sens(SENS.noise[b], D)
                lp = Loop(TC[r], TA[r], LB[r], CS[r], F[r], FC[r], TP[r], RING[r, : D + 1], ND[r])
                if feat is not None:
                    fill_current(t0, dt, i0, i1, env, CT)
                st, step, _ = advance(X[b], X0[r], i0, i1, clk, p, C[b], lx, env, act, sens, flags, T, ref, CT, lp,
                                      wk, log, log_t, 0, MT[b], True, LIM[b], INFO[b], feat, v, n, ne)
                status[b] = st
                steps[b] = step
                if st == OK and i1 == n_steps:
                    finish_metrics(MT[b], t0 + n_steps * dt, dt, n_steps, n)
            if i1 == n_steps:
                break


_pjit = nb.njit(cache=True, parallel=True, **_FLAGS)



@_pjit
def batchE6(X, t0, dt, n_steps, hold, P, C, LX, ENV, ACT, SENS, flags, ref, MT, status, steps, chunk, LIM,
            INFO):
    _batch_v(X, t0, dt, n_steps, hold, P, C, LX, ENV, ACT, SENS, flags, ref, MT, status, steps, chunk, LIM, INFO,
             1, E6, 6, 6)

@_pjit
def batchE6_plain(X, t0, dt, n_steps, hold, P, C, LX, ENV, ACT, SENS, flags, ref, MT, status, steps, chunk, LIM,
                  INFO):
    _batch_v(X, t0, dt, n_steps, hold, P, C, LX, ENV, ACT, SENS, flags, ref, MT, status, steps, chunk, LIM, INFO,
             None, E6, 6, 6)

@_pjit
def batchQ6(X, t0, dt, n_steps, hold, P, C, LX, ENV, ACT, SENS, flags, ref, MT, status, steps, chunk, LIM,
            INFO):
    _batch_v(X, t0, dt, n_steps, hold, P, C, LX, ENV, ACT, SENS, flags, ref, MT, status, steps, chunk, LIM, INFO,
             1, Q6, 6, 7)

@_pjit
def batchQ6_plain(X, t0, dt, n_steps, hold, P, C, LX, ENV, ACT, SENS, flags, ref, MT, status, steps, chunk, LIM,
                  INFO):
    _batch_v(X, t0, dt, n_steps, hold, P, C, LX, ENV, ACT, SENS, flags, ref, MT, status, steps, chunk, LIM, INFO,
             None, Q6, 6, 7)

@_pjit
def batchH3(X, t0, dt, n_steps, hold, P, C, LX, ENV, ACT, SENS, flags, ref, MT, status, steps, chunk, LIM,
            INFO):
    _batch_v(X, t0, dt, n_steps, hold, P, C, LX, ENV, ACT, SENS, flags, ref, MT, status, steps, chunk, LIM, INFO,
             1, H3, 3, 3)

@_pjit
def batchH3_plain(X, t0, dt, n_steps, hold, P, C, LX, ENV, ACT, SENS, flags, ref, MT, status, steps, chunk, LIM,
                  INFO):
    _batch_v(X, t0, dt, n_steps, hold, P, C, LX, ENV, ACT, SENS, flags, ref, MT, status, steps, chunk, LIM, INFO,
             None, H3, 3, 3)

@_pjit
def batchV3(X, t0, dt, n_steps, hold, P, C, LX, ENV, ACT, SENS, flags, ref, MT, status, steps, chunk, LIM,
            INFO):
    _batch_v(X, t0, dt, n_steps, hold, P, C, LX, ENV, ACT, SENS, flags, ref, MT, status, steps, chunk, LIM, INFO,
             1, V3, 3, 3)

@_pjit
def batchV3_plain(X, t0, dt, n_steps, hold, P, C, LX, ENV, ACT, SENS, flags, ref, MT, status, steps, chunk, LIM,
                  INFO):
    _batch_v(X, t0, dt, n_steps, hold, P, C, LX, ENV, ACT, SENS, flags, ref, MT, status, steps, chunk, LIM, INFO,
             None, V3, 3, 3)


_BATCH_DOC = """Run B independent closed loops of variant {v} (rows of X, of every array of P, LX, ENV, ACT, SENS,
    and of C, MT, LIM, INFO) in parallel chunks.

    Each run is the same computation as the single-run entry of its variant with metrics on and
    no log; the runs of a chunk advance block by block and share the reference table. Not safe
    to call from two threads at once under numba's workqueue threading layer:
    :func:`quasivel.sim.batch.simulate_batch` serialises its calls.
    """
for _v, _f, _g in ((E6, batchE6, batchE6_plain), (Q6, batchQ6, batchQ6_plain), (H3, batchH3, batchH3_plain),
                   (V3, batchV3, batchV3_plain)):
    _f.__doc__ = _BATCH_DOC.format(v=_VARIANT_DOC[_v])
    _g.__doc__ = _BATCH_DOC.format(v=_VARIANT_DOC[_v]) + _PLAIN_DOC

#: The batch entry point of each variant, with every real-vehicle feature available.
BATCH = {E6: batchE6, Q6: batchQ6, H3: batchH3, V3: batchV3}
#: The batch entry point of each variant with the real-vehicle features compiled out.
BATCH_PLAIN = {E6: batchE6_plain, Q6: batchQ6_plain, H3: batchH3_plain, V3: batchV3_plain}


# the single evaluations and the real-time law (engine/_kernel_single.py) are part of this module's interface
from ._kernel_single import (derivatives, law, law_rt, law_v,  # noqa: E402, F401
                             reference_table)
