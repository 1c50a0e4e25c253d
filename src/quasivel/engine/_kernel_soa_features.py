"""The real-vehicle features in the structure-of-arrays batch kernel: current, thrusters, sensors.

The block forms, W runs per block, of the scalar kernel's features (:mod:`quasivel.engine._kernel_plant`,
:mod:`quasivel.engine._kernel_blocks`, :func:`quasivel.engine._kernel.measure`), in the same order of
operations:

* the current: Fossen's (2011) eq. 10.1, ``C_RB(nu) nu + C_A(nu_r) nu_r + D(nu_r) nu_r - M_A nu_c_dot``
  with ``nu_r = nu - nu_c`` (:func:`rhs_current`, against
  :func:`~quasivel.engine._kernel_plant.derivatives_v`), the NED current of each run tabulated per
  block with the run index innermost (:func:`fill_current_lanes`);
* the thrusters: the allocation of tau to the thrusters stays scalar per lane (its active set
  differs from run to run, :func:`allocate_lanes`); their first-order lag, rate limit and
  ``tau = T f`` are lane loops (:func:`thrust_lanes`, against
  :func:`~quasivel.engine._kernel_blocks.thrust_update`);
* the sensors: the delay line and the measurement ``y = [eta, nu](t - delay) + offsets``, scalar per
  lane (a few copies per step, :func:`record_lanes`, :func:`measure_lanes`).

Their memory follows the group's (:func:`feature_layout`): at most :data:`KMAX` thrusters, the delay
line last, so that every other offset stays a compile-time constant.
"""

from __future__ import annotations

import numpy as np

from ._kernel_blocks import BLOCK, Act, Env, allocate_into, fill_current
from ._kernel_metrics import inline
from ._kernel_plant import V3
from ._kernel_soa_blocks import add_damping, coriolis, group_layout
from ._kernel_soa_math import W, ix, soa_block

#: Largest number of thrusters the vectorized kernel carries (as the generated C code).
KMAX = 16


@inline
def feature_layout(n, ne):
    """Offsets (units of W) of the feature quantities, after :func:`group_layout`'s, and the size without the delay line.

    ``(PMRB, PMA, NUC, NUCD, VR, TMP, Y, TAPP, F, FC, TT, FMIN, FMAX, ALPHA, RATE, DEL, RING)``: the
    plant's M_RB and M_A (n x n); the body current and its rate, nu_r, scratch (n each); the
    measurement ``y = [eta, nu, z]`` the law reads; the thrusters' tau = T f (n), actual and
    commanded thrust (KMAX each), T (n x KMAX), bounds, lag factor and rate limit (KMAX each);
    the measurement delay in steps (1); the delay line (``(delay + 1) (ne + n)``, its length set by
    the batch) starts at ``RING``.
    """
    nn = n * n
    m = ne + 2 * n
    PMRB = group_layout(n, ne)[-1]
    PMA = PMRB + nn
    NUC = PMA + nn
    NUCD = NUC + n
    VR = NUCD + n
    TMP = VR + n
    Y = TMP + n
    TAPP = Y + m
    F = TAPP + n
    FC = F + KMAX
    TT = FC + KMAX
    FMIN = TT + n * KMAX
    FMAX = FMIN + KMAX
    ALPHA = FMAX + KMAX
    RATE = ALPHA + KMAX
    DEL = RATE + KMAX
    RING = DEL + 1
    return (PMRB, PMA, NUC, NUCD, VR, TMP, Y, TAPP, F, FC, TT, FMIN, FMAX, ALPHA, RATE, DEL, RING)


# ----------------------------------------------------------------------------- the current
@soa_block
def fill_current_lanes(t0, dt, i0, i1, ENV, b0, B, CT1, CTW):
    """Tabulate each lane's NED current over steps [i0, i1] into ``CTW[(row 6 + j) W + w]`` (rows as :func:`fill_table`).

    ``CT1`` is one run's table (scratch, :func:`~quasivel.engine._kernel_blocks.fill_current`); lanes
    past the batch's end (padding) take the last run's current.
    """
    rows = 2 * (i1 - i0) + 1
    for w in range(W):
        b = min(b0 + w, B - 1)
        fill_current(t0, dt, i0, i1, Env(ENV.times[b], ENV.values[b]), CT1)
        for r in range(rows):
            for j in range(6):
                CTW[ix((r * 6 + j) * W + w)] = CT1[r, j]


@soa_block
def rhs_current(S, XO, CTW, crow, v, n, ne):
    """``RHS = C_RB(nu) nu + C_A(nu_r) nu_r - M_A nu_c_dot + D(nu_r) nu_r`` at the state ``S[XO:]`` (eq. 10.1), 6 DOF.

    The body current ``nu_c``, ``nu_c_dot`` (:func:`~quasivel.engine._kernel_plant.body_current`) of the
    NED current at table row ``crow`` and the attitude's sin/cos in ``TRIG`` go to ``NUC``, ``NUCD``,
    nu_r to ``VR``.
    """
    PM, PMI, PDL, PDQ, PH, C, LIM, X0, X, XS, XN, K, TRIG, RT, RHS, AV, WV, TAUC, TAU, LV, SX, MT, FL, SZ = \
        group_layout(n, ne)
    PMRB, PMA, NUC, NUCD, VR, TMP = feature_layout(n, ne)[:6]
    NU = XO + ne
    c0 = crow * 6
    for w in range(W):
        sphi, cphi = S[ix(TRIG * W + w)], S[ix((TRIG + 1) * W + w)]
        sth, cth = S[ix((TRIG + 2) * W + w)], S[ix((TRIG + 3) * W + w)]
        spsi, cpsi = S[ix((TRIG + 4) * W + w)], S[ix((TRIG + 5) * W + w)]
        # R = Rzyx (Fossen 2011, eq. 2.18); nu_c = R^T v_c, R^T v_c_dot
        R0, R1, R2 = cpsi * cth, -spsi * cphi + cpsi * sth * sphi, spsi * sphi + cpsi * cphi * sth
        R3, R4, R5 = spsi * cth, cpsi * cphi + sphi * sth * spsi, -cpsi * sphi + sth * spsi * cphi
        R6, R7, R8 = -sth, cth * sphi, cth * cphi
        v0, v1, v2 = CTW[ix(c0 * W + w)], CTW[ix((c0 + 1) * W + w)], CTW[ix((c0 + 2) * W + w)]
        d0, d1, d2 = CTW[ix((c0 + 3) * W + w)], CTW[ix((c0 + 4) * W + w)], CTW[ix((c0 + 5) * W + w)]
        a1 = R0 * v0 + R3 * v1 + R6 * v2
        a2 = R1 * v0 + R4 * v1 + R7 * v2
        a3 = R2 * v0 + R5 * v1 + R8 * v2
        b1 = R0 * d0 + R3 * d1 + R6 * d2
        b2 = R1 * d0 + R4 * d1 + R7 * d2
        b3 = R2 * d0 + R5 * d1 + R8 * d2
        p, q, r = S[ix((NU + 3) * W + w)], S[ix((NU + 4) * W + w)], S[ix((NU + 5) * W + w)]
        S[ix(NUC * W + w)], S[ix((NUC + 1) * W + w)], S[ix((NUC + 2) * W + w)] = a1, a2, a3
        S[ix(NUCD * W + w)] = b1 + -(q * a3 - r * a2)
        S[ix((NUCD + 1) * W + w)] = b2 + -(r * a1 - p * a3)
        S[ix((NUCD + 2) * W + w)] = b3 + -(p * a2 - q * a1)
        for i in range(3, 6):
            S[ix((NUC + i) * W + w)] = 0.0
            S[ix((NUCD + i) * W + w)] = 0.0
    for i in range(n):
        for w in range(W):
            S[ix((VR + i) * W + w)] = S[ix((NU + i) * W + w)] - S[ix((NUC + i) * W + w)]
    coriolis(S, PMRB, NU, NU, RHS, AV, n, v == V3)
    coriolis(S, PMA, VR, VR, TMP, AV, n, v == V3)
    for i in range(n):
        for w in range(W):
            acc = 0.0
            for j in range(n):
                acc += S[ix((PMA + i * n + j) * W + w)] * S[ix((NUCD + j) * W + w)]
            S[ix((RHS + i) * W + w)] += S[ix((TMP + i) * W + w)] - acc
    add_damping(S, PDL, PDQ, VR, VR, RHS, n)


# ----------------------------------------------------------------------------- thrusters
@soa_block
def allocate_lanes(S, ACT, b0, B, tau_s, f_s, n, ne):
    """``FC`` = the allocation of each active lane's ``TAU`` (:func:`~quasivel.engine._kernel_blocks.allocate_into`).

    Scalar per lane: the exact allocation's active set is the run's own. ``tau_s`` (n) and ``f_s``
    (k) are scratch.
    """
    FL = group_layout(n, ne)[22]
    TAU = group_layout(n, ne)[18]
    FC = feature_layout(n, ne)[9]
    k = f_s.shape[0]
    for w in range(W):
        if S[ix(FL * W + w)] == 0.0:
            continue
        b = min(b0 + w, B - 1)
        for i in range(n):
            tau_s[i] = S[ix((TAU + i) * W + w)]
        act = Act(ACT.T[b], ACT.f_min[b], ACT.f_max[b], ACT.weights[b], ACT.alpha[b], ACT.rate[b], ACT.method)
        allocate_into(act, tau_s, f_s)
        for j in range(k):
            S[ix((FC + j) * W + w)] = f_s[j]


@inline
def thrust_lanes(S, k, n, ne):
    """One step of the thrusters in every lane, then ``TAPP = T f`` (:func:`~quasivel.engine._kernel_blocks.thrust_update`)."""
    TAPP, F, FC, TT, FMIN, FMAX, ALPHA, RATE = feature_layout(n, ne)[7:15]
    for j in range(k):
        for w in range(W):
            f, fc = S[ix((F + j) * W + w)], S[ix((FC + j) * W + w)]
            rate = S[ix((RATE + j) * W + w)]
            target = fc + (f - fc) * S[ix((ALPHA + j) * W + w)]
            step = min(max(target - f, -rate), rate)
            S[ix((F + j) * W + w)] = min(max(f + step, S[ix((FMIN + j) * W + w)]), S[ix((FMAX + j) * W + w)])
    for i in range(n):
        for w in range(W):
            S[ix((TAPP + i) * W + w)] = 0.0
        for j in range(k):
            for w in range(W):
                S[ix((TAPP + i) * W + w)] += S[ix((TT + i * KMAX + j) * W + w)] * S[ix((F + j) * W + w)]


# ----------------------------------------------------------------------------- sensors
@inline
def record_lanes(S, i, n, ne):
    """Store each lane's true ``[eta, nu]`` at the start of step i in its delay line (:func:`~quasivel.engine._kernel_blocks.record`)."""
    X = group_layout(n, ne)[8]
    DEL, RING = feature_layout(n, ne)[15:17]
    me = ne + n
    for w in range(W):
        D = int(S[ix(DEL * W + w)])
        r = i % (D + 1)
        for j in range(me):
            S[ix((RING + r * me + j) * W + w)] = S[ix((X + j) * W + w)]


@soa_block
def measure_lanes(S, i, k, NOISE, b0, B, n, ne):
    """``Y = [eta, nu](t_i - delay) + NOISE[b, k]`` and the controller's z, per lane (:func:`quasivel.engine._kernel.measure`).

    Before t = 0 the state is the initial one (``X0``).
    """
    X0, X = group_layout(n, ne)[7:9]
    Y, DEL, RING = feature_layout(n, ne)[6], feature_layout(n, ne)[15], feature_layout(n, ne)[16]
    me = ne + n
    for w in range(W):
        b = min(b0 + w, B - 1)
        D = int(S[ix(DEL * W + w)])
        src = X0 if i < D else RING + ((i - D) % (D + 1)) * me
        for j in range(2 * n):
            S[ix((Y + j) * W + w)] = S[ix((src + j) * W + w)] + NOISE[b, k, j]
        for j in range(n):
            S[ix((Y + 2 * n + j) * W + w)] = S[ix((X + ne + n + j) * W + w)]


def pack_features(WS, put, P, ACT, SENS, pad, n, ne):
    """Write the feature constants of each (padded) run into the groups' arrays ``WS`` (Python side).

    ``put(WS, offset, V)`` writes the rows ``V`` (G W x k) lane-innermost; ``pad`` maps the padded
    runs to the batch's.
    """
    lay = feature_layout.py_func(n, ne)
    PMRB, PMA, TT, FMIN, FMAX, ALPHA, RATE, DEL = lay[0], lay[1], lay[10], lay[11], lay[12], lay[13], lay[14], lay[15]
    rows = len(pad)
    put(WS, PMRB, np.asarray(P.M_RB, dtype=float).reshape(P.M_RB.shape[0], -1)[pad])
    put(WS, PMA, np.asarray(P.M_A, dtype=float).reshape(P.M_A.shape[0], -1)[pad])
    k = ACT.T.shape[-1]
    if k > 0:
        T = np.zeros((rows, n, KMAX))
        T[:, :, :k] = np.asarray(ACT.T, dtype=float)[pad]
        put(WS, TT, T.reshape(rows, n * KMAX))
        for off, V in ((FMIN, ACT.f_min), (FMAX, ACT.f_max), (ALPHA, ACT.alpha), (RATE, ACT.rate)):
            put(WS, off, np.asarray(V, dtype=float)[pad])
    delay = np.asarray(SENS.delay, dtype=float)
    put(WS, DEL, (delay[pad] if delay.shape[0] > 0 else np.zeros(rows))[:, None])


def ring_length(SENS, n, ne) -> int:
    """Length (units of W) of the delay line: ``(max delay + 1) (ne + n)`` (one row without sensors)."""
    D = int(np.max(SENS.delay)) if np.asarray(SENS.delay).shape[0] > 0 else 0
    return (D + 1) * (ne + n)


CT_ROWS = 2 * BLOCK + 1
