"""A frozen copy of quasivel 0.2.0.dev0's kernel (before issue 8), the baseline of benchmark 9 (features off).

Copied from git d18d204:src/quasivel/_kernel.py; only its imports changed. Its docstring follows.

Compiled closed-loop kernel: plant (1)-(2), control law (28)/(34) with the robust term of (37), reference, RK4.

Flat numba code with no allocation per step. The readable API is in
:mod:`quasivel.simulate`, :mod:`quasivel.vehicle` and :mod:`quasivel.controllers`,
whose NumPy forms are the independent oracles these functions are tested against.
The per-run metrics of a batch are accumulated by :mod:`quasivel._kernel_metrics`
(inlined here: after editing that module, touch this file so that numba's disk cache
recompiles the entry points).

Data layout (n = 3 or 6 degrees of freedom; every block row-major):

* state ``x = [eta (n), nu (n), z (n)]``, z the integral (14) of the velocity error;
* plant ``p = [M, M^-1, D_lin, D_quad (n x n each), W, B, r_g (3), r_b (3)]``
  (:func:`plant_size`);
* law ``c = [M, D_lin, D_quad, K_D (n x n each), W, B, r_g, r_b, k_I (n), Lambda (n),
  tau_max (n), kind, g1 (n), g2 (n), g3 (n), robust, beta (n), phi (n), Upsilon^-1 (n x n)]``
  (:func:`law_size`): the controller's own model (the hats of (34)),
  ``K_D = Upsilon^-T k_D Upsilon^-1`` of (27) (``k_D`` itself for (38)), for the baselines
  their kind and extra gains (see :func:`law_n`); ``robust = 1`` switches on the term
  ``beta sat(s_xi / phi)`` of (37) (0: skipped, the law is (13) to the bit), and
  ``Upsilon^-1`` of the controller's model (I for the laws without one) gives
  ``s_xi = Upsilon^-1 s`` (:func:`sliding_xi`);
* controller state ``cs = [gate (n), e_prev (n), started]``: the integrator gate
  (1, or 0 while a PID's anti-windup holds z) and a PID's memory;
* stopping rule ``lim = [bound on |x| (3n), bound on |tau_cmd| (n), cos_min]``
  (:func:`bounds_size`): a run stops with :data:`BOUND` (or :data:`NONFINITE`) when a
  state component or the commanded force leaves its bound, and with :data:`SINGULAR`
  when ``|cos(theta)| < cos_min`` (the pitch singularity of J(eta)) at a step's end or
  at any RK4 stage; ``info = [quantity, value]`` then says which component stopped it
  (index into ``x``, or ``3n + i`` for ``tau_cmd[i]``) and its value. The bounds are
  derived from the scenario in :class:`quasivel.simulate.DivergenceBounds`, ``cos_min`` is
  :data:`quasivel.kinematics.PITCH_SINGULARITY_MARGIN`;
* reference ``nu_d(t) = offset + sum_k A_k sin(omega_k t + phi_k) e_{axis_k} + pwl(t)``
  as four arrays (``RefArrays``), tabulated per block of steps at ``t_i`` and
  ``t_i + dt/2`` (rows ``[nu_d, nu_d_dot]``) so that a batch of runs shares it.

The building blocks are inlined into the entry points with ``n`` a constant,
have a single exit and take offsets instead of slices, so that LLVM keeps the
short loops unrolled and no array object is created per step.
"""

from __future__ import annotations

import math
from collections import namedtuple

import numba as nb
import numpy as np

from quasivel.model.kinematics import PITCH_SINGULARITY_MARGIN
from quasivel.engine._kernel_metrics import (AFTER, AXIS_METRICS, FLAGS, SCALAR_METRICS, accumulate,  # noqa: F401
                              finish_metrics, inline, metrics_size)

RefArrays = namedtuple("RefArrays", "offset terms times values")

#: Kernel status codes: finished; a non-finite state or force; pitch at the singularity;
#: a state or force beyond its divergence bound (finite but meaningless).
OK, NONFINITE, SINGULAR, BOUND = 0, 1, 2, 3

#: Steps per block of the tabulated reference.
BLOCK = 1024

_FLAGS = FLAGS
#: entry points, compiled once and cached on disk across processes
jit = nb.njit(cache=True, **_FLAGS)


def plant_size(n: int) -> int:
    return 4 * n * n + 8


def law_size(n: int) -> int:
    return 5 * n * n + 8 + 8 * n + 2


def bounds_size(n: int) -> int:
    """Length of the stopping rule ``lim = [|x| bound (3n), |tau_cmd| bound (n), cos_min]``."""
    return 4 * n + 1


#: Law kinds: the family (28) (GVC (13), Slotine-Li (38)), PID, computed torque, integral sliding mode.
LAW28, PID, COMPUTED_TORQUE, SMC = 0, 1, 2, 3


def state_size(n: int) -> int:
    """Length of the controller state ``cs``."""
    return 2 * n + 1


def initial_state(n: int) -> np.ndarray:
    cs = np.zeros(2 * n + 1)
    cs[:n] = 1.0
    return cs


# ----------------------------------------------------------------------------- reference
@inline
def reference_row(t, offset, terms, times, values, out, row, n):
    """Write ``[nu_d(t), nu_d_dot(t)]`` into ``out[row, :2n]``."""
    for i in range(n):
        out[row, i] = offset[i]
        out[row, n + i] = 0.0
    for k in range(terms.shape[0]):
        axis = int(terms[k, 0])
        A, w, ph = terms[k, 1], terms[k, 2], terms[k, 3]
        arg = w * t + ph
        out[row, axis] += A * math.sin(arg)
        out[row, n + axis] += A * w * math.cos(arg)
    m = times.shape[0]
    if m > 0:
        if t <= times[0]:
            for i in range(n):
                out[row, i] += values[0, i]
        elif t >= times[m - 1]:
            for i in range(n):
                out[row, i] += values[m - 1, i]
        else:
            j = np.searchsorted(times, t, side="right") - 1
            h = times[j + 1] - times[j]
            a = (t - times[j]) / h
            for i in range(n):
                dv = values[j + 1, i] - values[j, i]
                out[row, i] += values[j, i] + a * dv
                out[row, n + i] += dv / h


@inline
def fill_table(t0, dt, i0, i1, ref, T, n):
    """Tabulate the reference at ``t_i`` (rows 2(i - i0)) and ``t_i + dt/2`` (rows 2(i - i0) + 1)."""
    for i in range(i0, i1 + 1):
        t = t0 + i * dt
        reference_row(t, ref.offset, ref.terms, ref.times, ref.values, T, 2 * (i - i0), n)
        if i < i1:
            reference_row(t + 0.5 * dt, ref.offset, ref.terms, ref.times, ref.values, T, 2 * (i - i0) + 1, n)


# ----------------------------------------------------------------------------- model terms
@inline
def coriolis_times(p, pm, nu, no, v, vo, out, a, n):
    """``out[:n] = C(nu) v`` (Fossen 2011, Thm. 3.2) for M at ``p[pm:]``; ``a`` scratch (= M nu)."""
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += p[pm + i * n + j] * nu[no + j]
        a[i] = acc
    if n == 6:
        # C v = [v2 x a1, v1 x a1 + v2 x a2]
        out[0] = v[vo + 4] * a[2] - v[vo + 5] * a[1]
        out[1] = v[vo + 5] * a[0] - v[vo + 3] * a[2]
        out[2] = v[vo + 3] * a[1] - v[vo + 4] * a[0]
        out[3] = v[vo + 1] * a[2] - v[vo + 2] * a[1] + v[vo + 4] * a[5] - v[vo + 5] * a[4]
        out[4] = v[vo + 2] * a[0] - v[vo + 0] * a[2] + v[vo + 5] * a[3] - v[vo + 3] * a[5]
        out[5] = v[vo + 0] * a[1] - v[vo + 1] * a[0] + v[vo + 3] * a[4] - v[vo + 4] * a[3]
    else:
        out[0] = -a[1] * v[vo + 2]
        out[1] = a[0] * v[vo + 2]
        out[2] = a[1] * v[vo + 0] - a[0] * v[vo + 1]


@inline
def add_damping_times(p, pl, pq, nu, no, v, vo, out, n):
    """``out[:n] += D(nu) v``, ``D[i, j] = D_lin[i, j] + D_quad[i, j] |nu_j|`` (D_lin at p[pl:], D_quad at p[pq:])."""
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += (p[pl + i * n + j] + p[pq + i * n + j] * abs(nu[no + j])) * v[vo + j]
        out[i] += acc


@inline
def add_restoring(p, ph, sphi, cphi, sth, cth, out):
    """``out[:6] += g(eta)`` (Fossen 2011, eq. 4.6) with ``[W, B, r_g, r_b]`` at ``p[ph:]``."""
    W, B = p[ph], p[ph + 1]
    xg, yg, zg = p[ph + 2], p[ph + 3], p[ph + 4]
    xb, yb, zb = p[ph + 5], p[ph + 6], p[ph + 7]
    WB = W - B
    out[0] += WB * sth
    out[1] += -WB * cth * sphi
    out[2] += -WB * cth * cphi
    out[3] += -(yg * W - yb * B) * cth * cphi + (zg * W - zb * B) * cth * sphi
    out[4] += (zg * W - zb * B) * sth + (xg * W - xb * B) * cth * cphi
    out[5] += -(xg * W - xb * B) * cth * sphi - (yg * W - yb * B) * sth


@inline
def derivatives_n(x, tau, T, row, p, dx, do, a, rhs, cs, cos_min, n):
    """Closed-loop right-hand side, tau held: ``dx[do:do+3n] = [J(eta) nu, nu_dot (1), nu_d - nu (14)]``.

    nu_d is ``T[row, :n]``; ``z_dot`` is gated by ``cs[:n]`` (1 but during a PID's anti-windup).
    Returns SINGULAR where ``|cos(theta)| < cos_min`` (dx is then not written), else OK.
    """
    nn = n * n
    status = OK
    coriolis_times(p, 0, x, n, x, n, rhs, a, n)
    add_damping_times(p, 2 * nn, 3 * nn, x, n, x, n, rhs, n)
    if n == 6:
        sphi, cphi = math.sin(x[3]), math.cos(x[3])
        sth, cth = math.sin(x[4]), math.cos(x[4])
        spsi, cpsi = math.sin(x[5]), math.cos(x[5])
        if abs(cth) < cos_min:
            status = SINGULAR
        else:
            add_restoring(p, 4 * nn, sphi, cphi, sth, cth, rhs)
            u, v, w, pp, q, r = x[6], x[7], x[8], x[9], x[10], x[11]
            # eta_dot = Rzyx nu1 (Fossen 2011, eq. 2.18) and Tzyx nu2 (eq. 2.28)
            dx[do + 0] = cpsi * cth * u + (-spsi * cphi + cpsi * sth * sphi) * v + (spsi * sphi + cpsi * cphi * sth) * w
            dx[do + 1] = spsi * cth * u + (cpsi * cphi + sphi * sth * spsi) * v + (-cpsi * sphi + sth * spsi * cphi) * w
            dx[do + 2] = -sth * u + cth * sphi * v + cth * cphi * w
            icth = 1.0 / cth
            dx[do + 3] = pp + (sphi * q + cphi * r) * sth * icth
            dx[do + 4] = cphi * q - sphi * r
            dx[do + 5] = (sphi * q + cphi * r) * icth
    else:
        spsi, cpsi = math.sin(x[2]), math.cos(x[2])
        dx[do + 0] = cpsi * x[3] - spsi * x[4]
        dx[do + 1] = spsi * x[3] + cpsi * x[4]
        dx[do + 2] = x[5]
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += p[nn + i * n + j] * (tau[j] - rhs[j])
        dx[do + n + i] = acc
        dx[do + 2 * n + i] = cs[i] * (T[row, i] - x[n + i])
    return status


# ----------------------------------------------------------------------------- control law
@inline
def law_layout(n):
    """Offsets into the law array ``c`` (module docstring), in its order:
    ``K_D, [W, B, r_g, r_b], k_I, Lambda, tau_max, kind, g1, g2, g3, robust, beta, phi, Upsilon^-1``
    (M, D_lin and D_quad are at 0, n^2 and 2 n^2)."""
    nn = n * n
    KI = 4 * nn + 8
    KIND = KI + 3 * n
    ROB = KIND + 1 + 3 * n
    return (3 * nn, 4 * nn, KI, KI + n, KI + 2 * n, KIND, KIND + 1, KIND + 1 + n, KIND + 1 + 2 * n,
            ROB, ROB + 1, ROB + 1 + n, ROB + 1 + 2 * n)


@inline
def law_n(x, T, row, c, tau_cmd, tau, w, a, cs, h, n):
    """One evaluation of the control law packed in ``c``; returns its quadratic L.

    All kinds share ``tau_cmd = M a_r + C(nu) v_c + D(nu) v_c + g(eta) + K_D s + k_I z (+ extra)``
    with ``s = nu~ + Lambda z`` and the model terms of the controller's own model (the hats of (34)):

    * LAW28 (13)/(27)/(28)/(38): ``a_r = nu_d_dot + Lambda nu~``, ``v_c = nu_r = nu_d + Lambda z``;
    * COMPUTED_TORQUE: ``a_r = nu_d_dot + g1 nu~ + g2 z``, ``v_c = nu`` (K_D = 0, k_I = 0);
    * SMC: ``a_r = nu_d_dot + Lambda nu~``, ``v_c = nu``, extra ``g1 sat(s / g2)`` (boundary layer g2);
    * PID (model terms packed as zero): ``K_D = diag(K_P)``, ``k_I = K_I``, extra
      ``g1 (nu~ - nu~_prev) / h``; anti-windup (g2 = 1) closes the gate ``cs[:n]`` of an axis
      while it saturates in the direction of its error.

    With ``robust = 1`` (any kind; set for LAW28 with a ``beta > 0``) the robust term of (37),
    ``Upsilon^-T (beta o sat(Upsilon^-1 s / phi))``, is added (``phi = 0``: the sign, sgn(0) = 0).

    ``tau`` is tau_cmd clipped to ``+-tau_max``; ``L = 1/2 s^T M s + 1/2 z^T (g3 z)`` is (30)
    for LAW28 (g3 = k_I). ``w`` (3n) and ``a`` (n) are scratch; ``h`` is the control period.
    """
    nn = n * n
    KD, H, KI, LAM, TMAX, KIND, G1, G2, G3, ROB, BETA, PHI, UI = law_layout(n)
    kind = int(c[KIND])
    robust = c[ROB] > 0.0
    for i in range(n):
        e = T[row, i] - x[n + i]
        z = x[2 * n + i]
        lam = c[LAM + i]
        if kind == COMPUTED_TORQUE:
            w[n + i] = T[row, n + i] + c[G1 + i] * e + c[G2 + i] * z
        else:
            w[n + i] = T[row, n + i] + lam * e
        w[i] = T[row, i] + lam * z if kind == LAW28 else x[n + i]
        w[2 * n + i] = e + lam * z
    coriolis_times(c, 0, x, n, w, 0, tau_cmd, a, n)
    add_damping_times(c, nn, 2 * nn, x, n, w, 0, tau_cmd, n)
    if n == 6:
        add_restoring(c, H, math.sin(x[3]), math.cos(x[3]), math.sin(x[4]), math.cos(x[4]), tau_cmd)
    if robust:  # a = beta o sat(s_xi / phi), s_xi = Upsilon^-1 s (a is free after coriolis_times)
        for j in range(n):
            sx = 0.0
            for k in range(n):
                sx += c[UI + j * n + k] * w[2 * n + k]
            phi = c[PHI + j]
            if phi > 0.0:
                r = min(max(sx / phi, -1.0), 1.0)
            else:
                r = 1.0 if sx > 0.0 else (-1.0 if sx < 0.0 else 0.0)
            a[j] = c[BETA + j] * r
    L = 0.0
    for i in range(n):
        z = x[2 * n + i]
        acc = c[KI + i] * z
        Ms = 0.0
        for j in range(n):
            acc += c[i * n + j] * w[n + j] + c[KD + i * n + j] * w[2 * n + j]
            Ms += c[i * n + j] * w[2 * n + j]
        tau_cmd[i] += acc
        if robust:  # + [Upsilon^-T a]_i
            rt = 0.0
            for j in range(n):
                rt += c[UI + j * n + i] * a[j]
            tau_cmd[i] += rt
        if kind == SMC:
            r = w[2 * n + i] / c[G2 + i]
            tau_cmd[i] += c[G1 + i] * min(max(r, -1.0), 1.0)
        elif kind == PID:
            e = T[row, i] - x[n + i]
            if cs[2 * n] > 0.0:
                tau_cmd[i] += c[G1 + i] * (e - cs[n + i]) / h
            cs[n + i] = e
        L += 0.5 * (w[2 * n + i] * Ms + c[G3 + i] * z * z)
        lim = c[TMAX + i]
        tau[i] = min(max(tau_cmd[i], -lim), lim)
        if kind == PID and c[G2 + i] > 0.0:
            e = T[row, i] - x[n + i]
            cs[i] = 0.0 if (tau[i] != tau_cmd[i] and e * tau_cmd[i] > 0.0) else 1.0
    if kind == PID:
        cs[2 * n] = 1.0
    return L


@inline
def sliding_xi(x, T, row, c, out, n):
    """``out[:n] = s_xi = Upsilon^-1 (nu~ + Lambda z)`` with the Upsilon^-1 and Lambda packed in ``c``."""
    LAM, UI = law_layout(n)[3], law_layout(n)[12]
    for i in range(n):
        acc = 0.0
        for k in range(n):
            acc += c[UI + i * n + k] * (T[row, k] - x[n + k] + c[LAM + k] * x[2 * n + k])
        out[i] = acc


# ----------------------------------------------------------------------------- integrator
@inline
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


@inline
def advance(x, i0, i1, n_steps, t0, dt, hold, log_every, p, c, T, tau_cmd, tau, Lbox, cs,
            K, xs, a, rhs, w,
            log, log_t, k, mt, use_metrics, lim, info, n):
    """Advance one run over steps [i0, i1) with the reference table T of this block.

    Samples (log row and/or metrics) are taken at every step start and, when
    ``i1 == n_steps``, after the last step. The run stops by the rule ``lim``
    (module docstring): a ``tau_cmd`` beyond its bound before the sample of its
    step is taken, a state beyond its bound or at the pitch singularity after the
    step. Returns ``(status, step, k)``: ``step`` is the number of steps done
    when the run stopped; ``info`` names the component that stopped it.
    """
    m = 3 * n
    h2 = 0.5 * dt
    t_end = t0 + n_steps * dt
    cos_min = lim[4 * n]
    status = OK
    step = i1
    for i in range(i0, i1 + 1):
        if i == i1 and i1 < n_steps:
            break
        row = 2 * (i - i0)
        t = t0 + i * dt
        if i % hold == 0:
            Lbox[0] = law_n(x, T, row, c, tau_cmd, tau, w, a, cs, hold * dt, n)
            inside = True
            for j in range(n):
                inside &= abs(tau_cmd[j]) <= lim[m + j]
            if not inside:
                status = out_of_bounds(tau_cmd, lim, m, info, m, n)
                step = i
                break
        if log_every > 0 and (i % log_every == 0 or i == n_steps):
            log_t[k] = t
            for j in range(m):
                log[k, j] = x[j]
            for j in range(n):
                log[k, m + j] = T[row, j]
                log[k, m + n + j] = tau_cmd[j]
                log[k, m + 2 * n + j] = tau[j]
            log[k, m + 3 * n] = Lbox[0]
            k += 1
        if use_metrics:
            sliding_xi(x, T, row, c, rhs, n)
            accumulate(mt, t, t_end, dt, x, T, row, tau_cmd, tau, tau, Lbox[0], rhs, i == 0, n)  # tau = the clipped tau_cmd here
        if i == n_steps:
            break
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
            st |= derivatives_n(xs, tau, T, row + (s + 1) // 2, p, K, s * m, a, rhs, cs, cos_min, n)
        if st != OK:
            status = st
            step = i
            info[0] = 4.0
            info[1] = x[4]
            break
        inside = True
        for j in range(m):
            x[j] += dt / 6.0 * (K[j] + 2.0 * K[m + j] + 2.0 * K[2 * m + j] + K[3 * m + j])
            inside &= abs(x[j]) <= lim[j]
        if not inside:
            status = out_of_bounds(x, lim, 0, info, 0, m)
            step = i + 1
            break
        if n == 6 and abs(math.cos(x[4])) < cos_min:
            status = SINGULAR
            step = i + 1
            info[0] = 4.0
            info[1] = x[4]
            break
    return status, step, k


@inline
def _run_n(x, t0, dt, n_steps, hold, log_every, p, c, ref, log_t, log, mt, use_metrics, lim, info, n):
    m = 3 * n
    K, xs = np.empty(4 * m), np.empty(m)
    a, rhs, w = np.empty(n), np.empty(n), np.empty(3 * n)
    tau_cmd, tau, Lbox = np.zeros(n), np.zeros(n), np.zeros(1)
    cs = np.zeros(2 * n + 1)
    for i in range(n):
        cs[i] = 1.0
    T = np.empty((2 * BLOCK + 1, 2 * n))
    k = 0
    status, step = OK, n_steps
    for i0 in range(0, n_steps + 1, BLOCK):
        i1 = min(i0 + BLOCK, n_steps)
        fill_table(t0, dt, i0, i1, ref, T, n)
        status, step, k = advance(x, i0, i1, n_steps, t0, dt, hold, log_every, p, c, T, tau_cmd, tau, Lbox, cs,
                                  K, xs, a, rhs, w, log, log_t, k, mt, use_metrics, lim, info, n)
        if status != OK or i1 == n_steps:
            break
    if use_metrics and status == OK:
        finish_metrics(mt, t0 + n_steps * dt, dt, n_steps, n)
    return status, step, k


@jit
def run6(x, t0, dt, n_steps, hold, log_every, p, c, ref, log_t, log, mt, use_metrics, lim, info):
    """Integrate a 6-DOF closed loop from ``x`` (updated in place) for ``n_steps`` RK4 steps.

    The law is evaluated every ``hold`` steps and held in between (zero-order
    hold). Rows ``[x, nu_d, tau_cmd, tau, L]`` are written to ``log`` every
    ``log_every`` steps and after the last step (``log_every = 0``: no log);
    ``use_metrics`` accumulates :data:`AXIS_METRICS` into ``mt``. The run stops
    early by the rule ``lim`` (:func:`bounds_size` entries), writing ``info``
    (2 entries). Returns ``(status, steps_done, rows_written)``; on failure ``x``
    is the offending state.
    """
    return _run_n(x, t0, dt, n_steps, hold, log_every, p, c, ref, log_t, log, mt, use_metrics, lim, info, 6)


@jit
def run3(x, t0, dt, n_steps, hold, log_every, p, c, ref, log_t, log, mt, use_metrics, lim, info):
    """:func:`run6` for 3-DOF vehicles."""
    return _run_n(x, t0, dt, n_steps, hold, log_every, p, c, ref, log_t, log, mt, use_metrics, lim, info, 3)


def n_log_samples(n_steps: int, log_every: int) -> int:
    """Rows that :func:`run6` writes: every ``log_every`` steps, plus the final state."""
    return (n_steps + log_every - 1) // log_every + 1


# ----------------------------------------------------------------------------- single evaluations
@jit
def reference_table(ts, ref, n):
    """nu_d and its derivative at the times ``ts``: two arrays of shape (len(ts), n)."""
    out = np.empty((ts.shape[0], 2 * n))
    for k in range(ts.shape[0]):
        reference_row(ts[k], ref.offset, ref.terms, ref.times, ref.values, out, k, n)
    return out[:, :n].copy(), out[:, n:].copy()


@jit
def law(x, nu_d, nu_d_dot, c, tau_cmd, tau, cs, h):
    """One evaluation of the law (any n), controller state ``cs`` updated; returns L. Allocates its scratch."""
    n = tau.shape[0]
    T = np.empty((1, 2 * n))
    for i in range(n):
        T[0, i] = nu_d[i]
        T[0, n + i] = nu_d_dot[i]
    w, a = np.empty(3 * n), np.empty(n)
    if n == 6:
        return law_n(x, T, 0, c, tau_cmd, tau, w, a, cs, h, 6)
    return law_n(x, T, 0, c, tau_cmd, tau, w, a, cs, h, 3)


@jit
def derivatives(x, tau, nu_d, p, dx, cos_min=PITCH_SINGULARITY_MARGIN):
    """The closed-loop right-hand side for a given nu_d (any n); returns the status (SINGULAR inside ``cos_min``)."""
    n = tau.shape[0]
    T = np.empty((1, 2 * n))
    for i in range(n):
        T[0, i] = nu_d[i]
    a, rhs, cs = np.empty(n), np.empty(n), np.ones(n)
    if n == 6:
        return derivatives_n(x, tau, T, 0, p, dx, 0, a, rhs, cs, cos_min, 6)
    return derivatives_n(x, tau, T, 0, p, dx, 0, a, rhs, cs, cos_min, 3)


# ----------------------------------------------------------------------------- batches
@inline
def _batch_n(X, t0, dt, n_steps, hold, P, C, ref, MT, status, steps, chunk, LIM, INFO, n):
    B = X.shape[0]
    n_chunks = (B + chunk - 1) // chunk
    m = 3 * n
    for ch in nb.prange(n_chunks):
        b0 = ch * chunk
        b1 = min(b0 + chunk, B)
        K, xs = np.empty(4 * m), np.empty(m)
        a, rhs, w = np.empty(n), np.empty(n), np.empty(3 * n)
        TC, TA, LB = np.zeros((b1 - b0, n)), np.zeros((b1 - b0, n)), np.zeros((b1 - b0, 1))
        CS = np.zeros((b1 - b0, 2 * n + 1))
        for b in range(b1 - b0):
            for i in range(n):
                CS[b, i] = 1.0
        T = np.empty((2 * BLOCK + 1, 2 * n))
        log_t, log = np.empty(0), np.empty((0, 0))
        for i0 in range(0, n_steps + 1, BLOCK):
            i1 = min(i0 + BLOCK, n_steps)
            fill_table(t0, dt, i0, i1, ref, T, n)
            for b in range(b0, b1):
                if status[b] != OK:
                    continue
                st, step, _ = advance(X[b], i0, i1, n_steps, t0, dt, hold, 0, P[b], C[b], T,
                                      TC[b - b0], TA[b - b0], LB[b - b0], CS[b - b0], K, xs, a, rhs, w,
                                      log, log_t, 0, MT[b], True, LIM[b], INFO[b], n)
                status[b] = st
                steps[b] = step
                if st == OK and i1 == n_steps:
                    finish_metrics(MT[b], t0 + n_steps * dt, dt, n_steps, n)
            if i1 == n_steps:
                break


_pjit = nb.njit(cache=True, parallel=True, **_FLAGS)


@_pjit
def batch6(X, t0, dt, n_steps, hold, P, C, ref, MT, status, steps, chunk, LIM, INFO):
    """Run B independent 6-DOF closed loops (rows of X, P, C, MT, LIM, INFO) in parallel chunks.

    Each run is the same computation as :func:`run6` with metrics on and no log;
    the runs of a chunk advance block by block and share the reference table.
    Not safe to call from two threads at once under numba's workqueue threading
    layer: :func:`quasivel.batch.simulate_batch` serialises its calls.
    """
    _batch_n(X, t0, dt, n_steps, hold, P, C, ref, MT, status, steps, chunk, LIM, INFO, 6)


@_pjit
def batch3(X, t0, dt, n_steps, hold, P, C, ref, MT, status, steps, chunk, LIM, INFO):
    """:func:`batch6` for 3-DOF vehicles."""
    _batch_n(X, t0, dt, n_steps, hold, P, C, ref, MT, status, steps, chunk, LIM, INFO, 3)


# ----------------------------------------------------------------------------- real-time law
@jit
def law_rt(x, nu_d, nu_d_dot, c, buf, h, out):
    """The law for a real control loop, inputs checked: no allocation; returns a code.

    :class:`quasivel.controllers.RealTimeLaw` compiles it for one signature (1-D C-contiguous
    float64 arrays, ``h`` a float) and locks it there, so that any other argument type raises
    ``TypeError`` at the call instead of compiling a new version inside the loop (lazily, so
    that importing the package does not load it). ``buf`` (10n + 2) holds scratch, output and state:
    ``[T (2n), w (3n), a (n), tau_cmd (n), tau (n), cs (2n + 1), L]``; tau is also written to
    ``out`` (n), after every input has been read (``out`` may alias an input).

    Returns 0; or ``-(k + 1)`` if argument k of ``(x, nu_d, nu_d_dot, out)`` does not have
    its length ``(3n, n, n, n)``; or ``k + 1`` if argument k of ``(x, nu_d, nu_d_dot)`` holds a
    non-finite number. On a non-zero code nothing is computed and ``buf`` is unchanged.
    """
    n = (buf.shape[0] - 2) // 10
    if x.shape[0] != 3 * n:
        return -1
    if nu_d.shape[0] != n:
        return -2
    if nu_d_dot.shape[0] != n:
        return -3
    if out.shape[0] != n:
        return -4
    for i in range(3 * n):
        if not math.isfinite(x[i]):
            return 1
    for i in range(n):
        if not math.isfinite(nu_d[i]):
            return 2
    for i in range(n):
        if not math.isfinite(nu_d_dot[i]):
            return 3
    T = buf[0 : 2 * n].reshape((1, 2 * n))
    for i in range(n):
        T[0, i] = nu_d[i]
        T[0, n + i] = nu_d_dot[i]
    w, a = buf[2 * n : 5 * n], buf[5 * n : 6 * n]
    tau_cmd, tau, cs = buf[6 * n : 7 * n], buf[7 * n : 8 * n], buf[8 * n : 10 * n + 1]
    if n == 6:
        buf[10 * n + 1] = law_n(x, T, 0, c, tau_cmd, tau, w, a, cs, h, 6)
    else:
        buf[10 * n + 1] = law_n(x, T, 0, c, tau_cmd, tau, w, a, cs, h, 3)
    for i in range(n):
        out[i] = tau[i]
    return 0
