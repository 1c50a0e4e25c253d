"""A batch of closed loops as a structure of arrays: W runs per block, one per vector lane.

:func:`run_batch_soa` is a drop-in for :data:`quasivel.engine._kernel.BATCH` on the packed arrays that
:func:`quasivel.sim.batch.pack_batch` builds, where :func:`soa_supported` says it applies (the
law (28) of every run, Euler angles or 3 DOF; in 6 DOF also the current, the thrusters and the
sensors of :mod:`quasivel.engine._kernel_soa_features`, entry :data:`SOA_FEAT`). The runs are
regrouped in blocks of :data:`~quasivel.engine._kernel_soa_math.W` (a multiple of the host's doubles
per vector register); each block's memory is one flat array with the run index innermost
(:func:`~quasivel.engine._kernel_soa_blocks.group_layout`), and every stage of RK4, the plant, the law,
the stopping rule and the metrics is a short loop over the lanes that LLVM turns into vector code.

A run stops by the rule of :func:`quasivel.engine._kernel.advance`, with its status, step count,
``info``, state and metrics as the scalar kernel leaves them; its lane is then masked (set back to
its initial state and ignored) while the other lanes go on. A batch that is not a multiple of W is
padded with copies of its last run, whose results are discarded. The blocks are spread over numba's
threads. Each run equals the scalar kernel's within rounding: the same operations in the same order
but for sin/cos (:func:`~quasivel.engine._kernel_soa_math.sincos`, within 2 ulp of libm) and the
reassociation the scalar kernel's ``fastmath`` allows and this one does not use.
"""

from __future__ import annotations

import contextlib
import math
import os
from collections import namedtuple

import numba as nb
import numpy as np

from ._kernel_blocks import BLOCK, fill_table
from .structures import features_on
from ._kernel_law import LAW28, law_layout
from ._kernel_metrics import LAST, finish_metrics
from ._kernel_plant import E6, H3, V3
from ._kernel_soa_blocks import accumulate, derivatives, group_layout, law28, rhs_still
from ._kernel_soa_features import (CT_ROWS, KMAX, allocate_lanes, feature_layout, fill_current_lanes,
                                   measure_lanes, pack_features, record_lanes, rhs_current, ring_length,
                                   thrust_lanes)
from ._kernel_soa_math import SOA_FLAGS, W, ix, needs_libm, sincos

__all__ = ["W", "run_batch_soa", "soa_supported", "SOA", "SOA_FEAT", "slp_vectorize"]

OK, NONFINITE, SINGULAR, BOUND = 0, 1, 2, 3

_inl = nb.njit(inline="always", **SOA_FLAGS)
#: The group's advance and finish: compiled once (the lane blocks they call inlined by LLVM, for its
#: SLP vectorizer) and called from the thin parallel loop of the entries. Inlined into the prange body
#: they made numba's parfor passes (liveness, copy propagation) run over the whole closed loop: minutes.
_grp = nb.njit(cache=True, **SOA_FLAGS)


@contextlib.contextmanager
def slp_vectorize():
    """Compile with LLVM's SLP vectorizer on (numba leaves it off: ``numba.config.SLP_VECTORIZE = 0``).

    The lane loops ``for w in range(W)`` have a constant trip count, so LLVM unrolls them before its
    loop vectorizer runs; only the SLP vectorizer then packs the W lanes into vector instructions.
    numba reads the setting when it optimizes a module, so it is switched on only around the
    compilation of the SoA entry points (:func:`run_batch_soa` compiles before it runs); code
    loaded from numba's disk cache is the code compiled so.
    """
    from numba.core import config

    env = os.environ.get("NUMBA_SLP_VECTORIZE")
    os.environ["NUMBA_SLP_VECTORIZE"] = "1"  # numba re-reads its settings from the environment when that changes
    config.reload_config()
    try:
        yield
    finally:
        if env is None:
            del os.environ["NUMBA_SLP_VECTORIZE"]
        else:
            os.environ["NUMBA_SLP_VECTORIZE"] = env
        config.reload_config()
_pjit = nb.njit(cache=True, parallel=True, **SOA_FLAGS)

#: Which real-vehicle features a batch of B runs has: a current, k thrusters (0: none), sensors.
Features = namedtuple("Features", "current k sensors B")


@_inl
def _set_ref(S, T, row, RT, n):
    """Broadcast the reference row ``T[row, :2n]`` into the lanes of ``RT``."""
    for k in range(2 * n):
        val = T[row, k]
        for w in range(W):
            S[ix((RT + k) * W + w)] = val


@_inl
def _trig(S, XO, TRIG, FL, v):
    """sin/cos of the attitude of the state at ``XO`` into ``TRIG``, libm for the lanes :func:`sincos` does not cover."""
    na = 3 if v == E6 else 1
    a0 = 3 if v == E6 else 2
    flag = 0.0
    for w in range(W):
        far = 0.0
        for k in range(na):
            a = S[ix((XO + a0 + k) * W + w)]
            s, c = sincos(a)
            S[ix((TRIG + 2 * k) * W + w)] = s
            S[ix((TRIG + 2 * k + 1) * W + w)] = c
            far += 1.0 if needs_libm(a) else 0.0
        S[ix((FL + 3) * W + w)] = far
    for w in range(W):
        flag += S[ix((FL + 3) * W + w)]
    if flag > 0.0:
        for w in range(W):
            for k in range(na):
                a = S[ix((XO + a0 + k) * W + w)]
                if needs_libm(a):
                    S[ix((TRIG + 2 * k) * W + w)] = math.sin(a)
                    S[ix((TRIG + 2 * k + 1) * W + w)] = math.cos(a)


@_inl
def _stop(S, w, b, code, step, q, val, XO, X0, X, XN, TAU, MT, m, n, ms, Xo, MTo, status, steps, INFO):
    """Report lane w (run b) as stopped with ``code`` after ``step`` steps, state at ``XO``; mask the lane.

    The masked lane restarts from its initial state (``X`` and ``XN``) with tau = 0, so that it
    computes finite numbers the others' vector instructions carry along.
    """
    status[b] = code
    steps[b] = step
    INFO[b, 0] = q
    INFO[b, 1] = val
    for j in range(m):
        Xo[b, j] = S[ix((XO + j) * W + w)]
    for j in range(ms):
        MTo[b, j] = S[ix((MT + j) * W + w)]
    for j in range(m):
        S[ix((X + j) * W + w)] = S[ix((X0 + j) * W + w)]
        S[ix((XN + j) * W + w)] = S[ix((X0 + j) * W + w)]
    for j in range(n):
        S[ix((TAU + j) * W + w)] = 0.0


@_grp
def _advance_group(S, T, CTW, i0, i1, n_steps, t0, dt, hold, robust, discrete, b0, fx, ACT, NOISE, tau_s, f_s, Xo, MTo,
                   status, steps, INFO, feat, v, n, ne):
    """Advance the W runs of one group (array ``S``) over steps [i0, i1) of the reference table ``T``.

    The scalar kernel's step (:func:`quasivel.engine._kernel.advance`) lane by lane: the sensors'
    record; at a control tick the measurement, the law and its bound, the allocation; the
    thrusters; the sample, the discrete integrator, RK4 with tau held, the bounds and the pitch
    singularity at the step's end. A lane that stops is reported and masked. ``feat`` (None or 1,
    compile-time; None prunes them) compiles the real-vehicle features in; ``fx`` (:data:`Features`) says
    which are on, ``CTW`` is the block's current table (:func:`fill_current_lanes`), ``ACT`` the
    runs' thrusters, ``NOISE`` their measurement offsets (B x ticks x 2n), ``tau_s`` and ``f_s``
    the allocation's scratch.
    """
    PM, PMI, PDL, PDQ, PH, C, LIM, X0, X, XS, XN, K, TRIG, RT, RHS, AV, WV, TAUC, TAU, LV, SX, MT, FL, SZ = \
        group_layout(n, ne)
    Y, TAPP = feature_layout(n, ne)[6:8]
    m = ne + 2 * n
    ms = 15 * n + 3  # metrics_size(n), checked by check_layout
    h2 = 0.5 * dt
    t_end = t0 + n_steps * dt
    current = thrusters = sensors = False
    if feat is not None:  # None: the features compiled out (numba prunes this branch)
        current, thrusters, sensors = fx.current, fx.k > 0, fx.sensors
    TU = TAPP if thrusters else TAU
    YO = Y if sensors else X
    live = 0.0
    for w in range(W):
        live += S[ix(FL * W + w)]
    if live == 0.0:
        return
    for i in range(i0, i1 + 1):
        if i == i1 and i1 < n_steps:
            break
        row = 2 * (i - i0)
        t = t0 + i * dt
        _set_ref(S, T, row, RT, n)
        if feat is not None and sensors:
            record_lanes(S, i, n, ne)
        tick = i % hold == 0
        if tick:
            if feat is not None and sensors:
                measure_lanes(S, i, i // hold, NOISE, b0, fx.B, n, ne)
            _trig(S, YO, TRIG, FL, v)
            law28(S, YO, robust, v, n, ne)
            bad = 0.0
            for w in range(W):
                ok = 1.0
                for j in range(n):
                    ok = ok if abs(S[ix((TAUC + j) * W + w)]) <= S[ix((LIM + m + j) * W + w)] else 0.0
                S[ix((FL + 2) * W + w)] = (1.0 - ok) * S[ix(FL * W + w)]
            for w in range(W):
                bad += S[ix((FL + 2) * W + w)]
            if bad > 0.0:
                for w in range(W):
                    if S[ix((FL + 2) * W + w)] > 0.0:
                        for j in range(n):
                            tc = S[ix((TAUC + j) * W + w)]
                            if not abs(tc) <= S[ix((LIM + m + j) * W + w)]:
                                code = BOUND if math.isfinite(tc) else NONFINITE
                                _stop(S, w, b0 + w, code, i, m + j, tc, X, X0, X, XN, TAU, MT, m, n, ms, Xo, MTo,
                                      status, steps, INFO)
                                S[ix(FL * W + w)] = 0.0
                                break
            if feat is not None and thrusters:
                allocate_lanes(S, ACT, b0, fx.B, tau_s, f_s, n, ne)
        if feat is not None and thrusters:
            thrust_lanes(S, fx.k, n, ne)
        first = i == 0
        wgt = 0.5 * dt if (first or t >= t_end - 0.25 * dt) else dt
        last = t >= t_end - LAST - 1e-12
        accumulate(S, t, wgt, last, first, TU, n, ne)
        if i == n_steps:
            break
        if discrete and tick:  # z_{k+1} = z_k + h (nu_d(t_k) - nu_k)
            for j in range(n):
                for w in range(W):
                    S[ix((X + ne + n + j) * W + w)] += hold * dt * (S[ix((RT + j) * W + w)] - S[ix((YO + ne + j) * W + w)])
        # classical RK4, tau held: stages at t (row), t + dt/2 (row + 1, twice), t + dt (row + 2)
        for w in range(W):
            S[ix((FL + 1) * W + w)] = 0.0
        for s in range(4):
            XO = X if s == 0 else XS
            if s > 0:
                hs = dt if s == 3 else h2
                for j in range(m):
                    for w in range(W):
                        S[ix((XS + j) * W + w)] = S[ix((X + j) * W + w)] + hs * S[ix((K + (s - 1) * m + j) * W + w)]
                if s != 2:
                    _set_ref(S, T, row + (s + 1) // 2, RT, n)
            if s > 0 or not tick or sensors:  # at a tick, stage 0's angles are the law's (but for a measurement)
                _trig(S, XO, TRIG, FL, v)
            if feat is not None and current:
                rhs_current(S, XO, CTW, row + (s + 1) // 2, v, n, ne)
            else:
                rhs_still(S, XO, v, n, ne)
            derivatives(S, XO, K + s * m, TU, discrete, v, n, ne)
        for j in range(m):
            for w in range(W):
                S[ix((XN + j) * W + w)] = S[ix((X + j) * W + w)] + dt / 6.0 * (
                    S[ix((K + j) * W + w)] + 2.0 * S[ix((K + m + j) * W + w)] + 2.0 * S[ix((K + 2 * m + j) * W + w)] +
                    S[ix((K + 3 * m + j) * W + w)])
        bad = 0.0
        for w in range(W):
            ok = 1.0
            for j in range(m):
                ok = ok if abs(S[ix((XN + j) * W + w)]) <= S[ix((LIM + j) * W + w)] else 0.0
            if v == E6:
                th = S[ix((XN + 4) * W + w)]
                ct = sincos(th)[1]
                ok = ok if (abs(ct) >= S[ix((LIM + m + n) * W + w)] and not needs_libm(th)) else 0.0
            ok = ok if S[ix((FL + 1) * W + w)] == 0.0 else 0.0
            S[ix((FL + 2) * W + w)] = 1.0 - ok
        for w in range(W):
            bad += S[ix((FL + 2) * W + w)]
        if bad > 0.0:
            for w in range(W):
                if S[ix((FL + 2) * W + w)] == 0.0:
                    continue
                b = b0 + w
                if S[ix(FL * W + w)] == 0.0:  # a masked lane: back to its initial state
                    for j in range(m):
                        S[ix((XN + j) * W + w)] = S[ix((X0 + j) * W + w)]
                    continue
                if S[ix((FL + 1) * W + w)] > 0.0:  # an RK4 stage at the singularity: x stays at the step's start
                    _stop(S, w, b, SINGULAR, i, 4.0, S[ix((X + 4) * W + w)], X, X0, X, XN, TAU, MT, m, n, ms, Xo, MTo,
                          status, steps, INFO)
                    S[ix(FL * W + w)] = 0.0
                    continue
                for j in range(m):
                    xj = S[ix((XN + j) * W + w)]
                    if not abs(xj) <= S[ix((LIM + j) * W + w)]:
                        code = BOUND if math.isfinite(xj) else NONFINITE
                        _stop(S, w, b, code, i + 1, j, xj, XN, X0, X, XN, TAU, MT, m, n, ms, Xo, MTo, status, steps,
                              INFO)
                        S[ix(FL * W + w)] = 0.0
                        break
                if S[ix(FL * W + w)] > 0.0 and v == E6 and abs(math.cos(S[ix((XN + 4) * W + w)])) < S[ix((LIM + m + n) * W + w)]:
                    _stop(S, w, b, SINGULAR, i + 1, 4.0, S[ix((XN + 4) * W + w)], XN, X0, X, XN, TAU, MT, m, n, ms, Xo,
                          MTo, status, steps, INFO)
                    S[ix(FL * W + w)] = 0.0
        for j in range(m):
            for w in range(W):
                S[ix((X + j) * W + w)] = S[ix((XN + j) * W + w)]


@_grp
def _finish_group(S, t0, dt, n_steps, b0, Xo, MTo, status, steps, n, ne):
    """Write the state and the finished metrics of the lanes still running after the last step."""
    PM, PMI, PDL, PDQ, PH, C, LIM, X0, X, XS, XN, K, TRIG, RT, RHS, AV, WV, TAUC, TAU, LV, SX, MT, FL, SZ = \
        group_layout(n, ne)
    m = ne + 2 * n
    ms = 15 * n + 3  # metrics_size(n), checked by check_layout
    for w in range(W):
        if S[ix(FL * W + w)] > 0.0:
            b = b0 + w
            for j in range(m):
                Xo[b, j] = S[ix((X + j) * W + w)]
            for j in range(ms):
                MTo[b, j] = S[ix((MT + j) * W + w)]
            finish_metrics(MTo[b], t0 + n_steps * dt, dt, n_steps, n)
            status[b] = OK
            steps[b] = n_steps


@_inl
def _soa_v(WS, t0, dt, n_steps, hold, ref, robust, discrete, ENV, ACT, NOISE, Xo, MTo, status, steps, INFO, feat, v,
           n, ne):
    G = WS.shape[0]
    B = ACT.T.shape[0]
    k = ACT.T.shape[2]
    fx = Features(ENV.times.shape[1] > 0, k, NOISE.shape[1] > 0, B)
    T = np.empty((2 * BLOCK + 1, 2 * n))
    for i0 in range(0, n_steps + 1, BLOCK):
        i1 = min(i0 + BLOCK, n_steps)
        fill_table(t0, dt, i0, i1, ref, T, n)
        for g in nb.prange(G):
            nct = 0
            if feat is not None:
                if fx.current:
                    nct = CT_ROWS * 6 * W
            CTW = np.empty(nct)
            if nct > 0:
                fill_current_lanes(t0, dt, i0, i1, ENV, g * W, B, np.empty((CT_ROWS, 6)), CTW)
            _advance_group(WS[g], T, CTW, i0, i1, n_steps, t0, dt, hold, robust, discrete, g * W, fx, ACT, NOISE,
                           np.empty(n), np.empty(k), Xo, MTo, status, steps, INFO, feat, v, n, ne)
        if i1 == n_steps:
            break
    for g in nb.prange(G):
        _finish_group(WS[g], t0, dt, n_steps, g * W, Xo, MTo, status, steps, n, ne)


_SOA_DOC = """Advance the groups of ``WS`` (G x size W, :func:`_pack`) over ``n_steps`` RK4 steps, variant {v}.

    Writes each real run's final state, metrics, status, steps and info into row ``b`` of ``Xo``,
    ``MTo``, ``status``, ``steps``, ``INFO`` (``Xo`` etc. have at least ``G W`` rows: the padding
    rows are scratch). ``robust``: some law has the term of (37); ``discrete``: the discrete
    integrator; ``ENV``, ``ACT`` and ``SENS.noise`` (``NOISE``) are the batch's (B runs).
    """

_PLAIN_DOC = """
    The real-vehicle features are compiled out: ``ENV``, ``ACT`` and ``NOISE`` must be empty.
    """


@_pjit
def soaE6(WS, t0, dt, n_steps, hold, ref, robust, discrete, ENV, ACT, NOISE, Xo, MTo, status, steps, INFO):
    _soa_v(WS, t0, dt, n_steps, hold, ref, robust, discrete, ENV, ACT, NOISE, Xo, MTo, status, steps, INFO, None, E6, 6,
           6)


@_pjit
def soaH3(WS, t0, dt, n_steps, hold, ref, robust, discrete, ENV, ACT, NOISE, Xo, MTo, status, steps, INFO):
    _soa_v(WS, t0, dt, n_steps, hold, ref, robust, discrete, ENV, ACT, NOISE, Xo, MTo, status, steps, INFO, None, H3, 3,
           3)


@_pjit
def soaV3(WS, t0, dt, n_steps, hold, ref, robust, discrete, ENV, ACT, NOISE, Xo, MTo, status, steps, INFO):
    _soa_v(WS, t0, dt, n_steps, hold, ref, robust, discrete, ENV, ACT, NOISE, Xo, MTo, status, steps, INFO, None, V3, 3,
           3)


@_pjit
def soaE6_feat(WS, t0, dt, n_steps, hold, ref, robust, discrete, ENV, ACT, NOISE, Xo, MTo, status, steps, INFO):
    _soa_v(WS, t0, dt, n_steps, hold, ref, robust, discrete, ENV, ACT, NOISE, Xo, MTo, status, steps, INFO, 1, E6, 6,
           6)


#: The SoA batch entry point of each variant it supports, the real-vehicle features compiled out.
SOA = {E6: soaE6, H3: soaH3, V3: soaV3}
#: The same with the current, thrusters and sensors compiled in (each on where its structure is
#: non-empty): 6 DOF with Euler angles, the form of the real vehicles (the 3-DOF forms of these
#: features run on the scalar engine).
SOA_FEAT = {E6: soaE6_feat}

_NAMES = {E6: "E6", H3: "H3", V3: "V3"}
for _v, _f in SOA.items():
    _f.__doc__ = _SOA_DOC.format(v=_NAMES[_v]) + _PLAIN_DOC
soaE6_feat.__doc__ = _SOA_DOC.format(v="E6")


# ----------------------------------------------------------------------------- Python side
def _dims(v: int) -> tuple[int, int]:
    n = 6 if v == E6 else 3
    return n, n


def soa_supported(v, C, P, LX, ENV=None, ACT=None, SENS=None, flags=None) -> bool:
    """Whether :func:`run_batch_soa` can run this batch (else use :data:`quasivel.engine._kernel.BATCH`).

    It applies to the variants E6, H3 and V3, the law kind LAW28 ((13), (38), with or without the
    robust term of (37)) in every run, no extra damping terms (plant or law) and no current
    feed-forward; the discrete integrator everywhere, and in 6 DOF (E6) a current, at most
    :data:`~quasivel.engine._kernel_soa_features.KMAX` thrusters (allocation and dynamics) and the
    sensors.

    Parameters
    ----------
    v : int
        The model variant.
    C : ndarray, shape (B, law size)
        The law arrays.
    P, LX : Plant, LawX
        The batch's plant and law-extras structures (leading axis B).
    ENV, ACT, SENS : Env, Act, Sens, optional
        The batch's feature structures (absent: off).
    flags : ndarray, optional
        ``[discrete integrator, current feed-forward]``.
    """
    if v not in SOA:
        return False
    n = _dims(v)[0]
    kind = law_layout.py_func(n)[5]
    C = np.asarray(C)
    if C.ndim != 2 or C.shape[1] != 5 * n * n + 10 + 8 * n or np.any(C[:, kind] != LAW28):
        return False
    if P.d_terms.shape[-2] != 0 or LX.d_terms.shape[-2] != 0:
        return False
    if flags is not None and int(flags[1]) != 0:
        return False
    if ENV is None or ACT is None or SENS is None:
        return True
    if ACT.T.shape[-1] > KMAX:
        return False
    return v in SOA_FEAT or not features_on(ENV, ACT, SENS, np.zeros(2, dtype=np.int64))


def _put(WS, off, V):
    """Quantity at offset ``off`` (units of W): ``V`` (G W x k) with the run index innermost."""
    G = WS.shape[0]
    k = V.shape[1]
    WS[:, off * W:(off + k) * W] = V.reshape(G, W, k).transpose(0, 2, 1).reshape(G, k * W)


def _pack(X, P, C, LIM, MT, status, v, ACT=None, SENS=None):
    """The groups' arrays ``WS`` (G x size W) of a batch, padded to G W runs with copies of the last.

    With ``ACT`` and ``SENS`` the arrays also hold the features' memory
    (:func:`~quasivel.engine._kernel_soa_features.feature_layout`).
    """
    n, ne = _dims(v)
    B = X.shape[0]
    G = (B + W - 1) // W
    pad = np.concatenate([np.arange(B), np.full(G * W - B, B - 1, dtype=np.int64)])
    lay = group_layout.py_func(n, ne)
    size = lay[-1] if ACT is None else feature_layout.py_func(n, ne)[-1] + ring_length(SENS, n, ne)
    WS = np.zeros((G, size * W))
    PM, PMI, PDL, PDQ, PH, Cq, LIMq, X0, Xq = lay[:9]
    MTq, FL = lay[21], lay[22]
    for off, V in ((PM, P.M), (PMI, P.Minv), (PDL, P.D_lin), (PDQ, P.D_quad), (PH, P.restoring), (Cq, C),
                   (LIMq, LIM), (X0, X), (Xq, X), (MTq, MT)):
        _put(WS, off, np.ascontiguousarray(np.asarray(V, dtype=float).reshape(B, -1)[pad]))
    active = np.zeros(G * W)
    active[:B] = (np.asarray(status)[:B] == OK)
    _put(WS, FL, active[:, None])
    if ACT is not None:
        pack_features(WS, _put, P, ACT, SENS, pad, n, ne)
    return WS


def run_batch_soa(X, t0, dt, n_steps, hold, P, C, LX, ENV, ACT, SENS, flags, ref, MT, status, steps, LIM, INFO, v):
    """Run B closed loops as the scalar batch :data:`quasivel.engine._kernel.BATCH` does, W per vector block.

    Same packed arrays (:func:`quasivel.sim.batch.pack_batch`) and outputs, updated in place:
    ``X`` (B x m) the final (or offending) states, ``MT`` the metrics (finished for the runs that
    finished), ``status``, ``steps``, ``INFO``. Runs whose ``status`` is not OK on entry are skipped.
    Only where :func:`soa_supported` holds. Not safe to call from two threads at once (numba's
    workqueue threading layer), like ``BATCH``.

    Parameters
    ----------
    X : ndarray, shape (B, ne + 2n)
        Initial states; final states on return.
    t0, dt : float
        Start time and RK4 step (s).
    n_steps, hold : int
        Steps, and steps per control period.
    P, C, LX : Plant, ndarray, LawX
        Per-run plant structures, law arrays, law extras (leading axis B).
    ENV, ACT, SENS : Env, Act, Sens
        The per-run current, thrusters and sensors (empty: off).
    flags : ndarray
        ``[discrete integrator, current feed-forward (must be 0)]``.
    ref : RefArrays
        The shared reference.
    MT, status, steps, LIM, INFO : ndarray
        Metrics (B x metrics size), statuses, step counts, stopping rules, stop info (B x 2).
    v : int
        The model variant (E6, H3, V3).
    """
    B = X.shape[0]
    feat = features_on(ENV, ACT, SENS, np.array([0, flags[1]]))
    WS = _pack(X, P, C, LIM, MT, status, v, *((ACT, SENS) if feat else ()))
    rows = WS.shape[0] * W
    Xo, MTo = np.zeros((rows, X.shape[1])), np.zeros((rows, MT.shape[1]))
    st, sp, info = np.zeros(rows, dtype=np.int64), np.zeros(rows, dtype=np.int64), np.zeros((rows, 2))
    Xo[:B], MTo[:B], st[:B], sp[:B], info[:B] = X, MT, status, steps, INFO
    robust = bool(np.any(np.asarray(C)[:, law_layout.py_func(_dims(v)[0])[9]] > 0.0))
    discrete = bool(int(flags[0]) != 0)
    call = (WS, float(t0), float(dt), int(n_steps), int(hold), ref, robust, discrete, ENV, ACT, SENS.noise, Xo, MTo,
            st, sp, info)
    entry = (SOA_FEAT if feat else SOA)[v]
    sig = tuple(nb.typeof(a) for a in call)
    if sig not in entry.overloads:
        with slp_vectorize():
            entry.compile(sig)
    entry(*call)
    X[:], MT[:], status[:], steps[:], INFO[:] = Xo[:B], MTo[:B], st[:B], sp[:B], info[:B]
