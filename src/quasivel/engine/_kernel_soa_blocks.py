"""The block forms of the plant, the GVC law and the metrics for the structure-of-arrays batch kernel.

Each function computes a block of :data:`~quasivel.engine._kernel_soa_math.W` runs as a sequence of
short ``for w in range(W)`` loops, one per output entry, each with a few loads and one or two
stores: LLVM unrolls each (W is a constant) and its SLP vectorizer, switched on for these entries
(:func:`quasivel.engine._kernel_soa.slp_vectorize`), packs the W lanes into vector instructions.
Lane indices are unsigned (:func:`~quasivel.engine._kernel_soa_math.ix`). Every quantity
of the block lives in one flat array ``S`` (a group's memory, :func:`group_layout`): quantity ``q``
entry ``j`` of lane ``w`` is ``S[ix((q + j) * W + w)]``, so that every offset is a compile-time constant
and LLVM can prove that no two quantities overlap. The operations are those of the scalar blocks
(:func:`quasivel.engine._kernel_plant.derivatives_v`, :func:`quasivel.engine._kernel_law.law_n` for
:data:`~quasivel.engine._kernel_law.LAW28`, :func:`quasivel.engine._kernel_metrics.accumulate`) in the
same order; sin/cos come from :func:`~quasivel.engine._kernel_soa_math.sincos` (a table ``TRIG`` filled
before the lane loop).
"""

from __future__ import annotations

from ._kernel_law import law_layout
from ._kernel_metrics import AFTER, inline, metrics_size
from ._kernel_plant import E6, V3
from ._kernel_soa_math import W, ix, soa_block

_NA = 14  # len(AXIS_METRICS), checked in tests against _kernel_metrics


@inline
def group_layout(n, ne):
    """Offsets (in units of W) of the quantities of a group's array ``S``, and its length.

    ``(PM, PMI, PDL, PDQ, PH, C, LIM, X0, X, XS, XN, K, TRIG, RT, RHS, AV, WV, TAUC, TAU, LV, SX, MT, FL, size)``:
    the plant's M, M^-1, D_lin, D_quad (n x n each), restoring (8); the law array c; the stopping
    rule; the initial, current, stage and next state (ne + 2n each); the RK4 slopes (4 (ne + 2n));
    sin/cos of the attitude (6); the reference row ``[nu_d, nu_d_dot]`` of the step or stage (2n, the
    same in every lane); the model's right-hand side, M nu (n each); the law's w (3n),
    tau_cmd, tau (n), L (1); s_xi (n); the metrics; flags ``[active, stage singular, stopped, spare]``.
    """
    nn = n * n
    m = ne + 2 * n
    lc = 5 * nn + 8 + 8 * n + 2
    PM = 0
    PMI = PM + nn
    PDL = PMI + nn
    PDQ = PDL + nn
    PH = PDQ + nn
    C = PH + 8
    LIM = C + lc
    X0 = LIM + m + n + 1
    X = X0 + m
    XS = X + m
    XN = XS + m
    K = XN + m
    TRIG = K + 4 * m
    RT = TRIG + 6
    RHS = RT + 2 * n
    AV = RHS + n
    WV = AV + n
    TAUC = WV + 3 * n
    TAU = TAUC + n
    LV = TAU + n
    SX = LV + 1
    MT = SX + n
    FL = MT + _NA * n + 3 + n
    return (PM, PMI, PDL, PDQ, PH, C, LIM, X0, X, XS, XN, K, TRIG, RT, RHS, AV, WV, TAUC, TAU, LV, SX, MT, FL, FL + 4)


# ----------------------------------------------------------------------------- model terms
@inline
def mat_vec(S, MO, XO, OUT, n):
    """``S[OUT + i] = sum_j M[i, j] x_j`` (M at ``MO``, x at ``XO``) in every lane."""
    for i in range(n):
        for w in range(W):
            acc = 0.0
            for j in range(n):
                acc += S[ix((MO + i * n + j) * W + w)] * S[ix((XO + j) * W + w)]
            S[ix((OUT + i) * W + w)] = acc


@inline
def coriolis(S, MO, NO, VO, OUT, AO, n, vert):
    """``S[OUT:] = C(nu) v`` (Fossen 2011, Thm. 3.2), M at ``MO``, nu at ``NO``, v at ``VO``; ``AO`` scratch (M nu)."""
    mat_vec(S, MO, NO, AO, n)
    for w in range(W):
        if n == 6:
            a0, a1, a2 = S[ix((AO + 0) * W + w)], S[ix((AO + 1) * W + w)], S[ix((AO + 2) * W + w)]
            a3, a4, a5 = S[ix((AO + 3) * W + w)], S[ix((AO + 4) * W + w)], S[ix((AO + 5) * W + w)]
            v0, v1, v2 = S[ix((VO + 0) * W + w)], S[ix((VO + 1) * W + w)], S[ix((VO + 2) * W + w)]
            v3, v4, v5 = S[ix((VO + 3) * W + w)], S[ix((VO + 4) * W + w)], S[ix((VO + 5) * W + w)]
            S[ix((OUT + 0) * W + w)] = v4 * a2 - v5 * a1
            S[ix((OUT + 1) * W + w)] = v5 * a0 - v3 * a2
            S[ix((OUT + 2) * W + w)] = v3 * a1 - v4 * a0
            S[ix((OUT + 3) * W + w)] = v1 * a2 - v2 * a1 + v4 * a5 - v5 * a4
            S[ix((OUT + 4) * W + w)] = v2 * a0 - v0 * a2 + v5 * a3 - v3 * a5
            S[ix((OUT + 5) * W + w)] = v0 * a1 - v1 * a0 + v3 * a4 - v4 * a3
        else:
            a0, a1 = S[ix((AO + 0) * W + w)], S[ix((AO + 1) * W + w)]
            v0, v1, v2 = S[ix((VO + 0) * W + w)], S[ix((VO + 1) * W + w)], S[ix((VO + 2) * W + w)]
            if vert:
                S[ix((OUT + 0) * W + w)] = a1 * v2
                S[ix((OUT + 1) * W + w)] = -a0 * v2
                S[ix((OUT + 2) * W + w)] = a0 * v1 - a1 * v0
            else:
                S[ix((OUT + 0) * W + w)] = -a1 * v2
                S[ix((OUT + 1) * W + w)] = a0 * v2
                S[ix((OUT + 2) * W + w)] = a1 * v0 - a0 * v1


@inline
def add_damping(S, DL, DQ, NO, VO, OUT, n):
    """``S[OUT:] += D(nu) v``, ``D[i, j] = D_lin[i, j] + D_quad[i, j] |nu_j|`` (at ``DL``, ``DQ``)."""
    for i in range(n):
        for w in range(W):
            acc = 0.0
            for j in range(n):
                acc += (S[ix((DL + i * n + j) * W + w)] + S[ix((DQ + i * n + j) * W + w)] * abs(S[ix((NO + j) * W + w)])) * \
                    S[ix((VO + j) * W + w)]
            S[ix((OUT + i) * W + w)] += acc


@inline
def add_restoring(S, H, TRIG, OUT):
    """``S[OUT:OUT + 6] += g(eta)`` (Fossen 2011, eq. 4.6), ``[W, B, r_g, r_b]`` at ``H``, sin/cos at ``TRIG``."""
    for w in range(W):
        sphi, cphi = S[ix(TRIG * W + w)], S[ix((TRIG + 1) * W + w)]
        sth, cth = S[ix((TRIG + 2) * W + w)], S[ix((TRIG + 3) * W + w)]
        Wt, Bt = S[ix(H * W + w)], S[ix((H + 1) * W + w)]
        xg, yg, zg = S[ix((H + 2) * W + w)], S[ix((H + 3) * W + w)], S[ix((H + 4) * W + w)]
        xb, yb, zb = S[ix((H + 5) * W + w)], S[ix((H + 6) * W + w)], S[ix((H + 7) * W + w)]
        WB = Wt - Bt
        S[ix((OUT + 0) * W + w)] += WB * sth
        S[ix((OUT + 1) * W + w)] += -WB * cth * sphi
        S[ix((OUT + 2) * W + w)] += -WB * cth * cphi
        S[ix((OUT + 3) * W + w)] += -(yg * Wt - yb * Bt) * cth * cphi + (zg * Wt - zb * Bt) * cth * sphi
        S[ix((OUT + 4) * W + w)] += (zg * Wt - zb * Bt) * sth + (xg * Wt - xb * Bt) * cth * cphi
        S[ix((OUT + 5) * W + w)] += -(xg * Wt - xb * Bt) * cth * sphi - (yg * Wt - yb * Bt) * sth


@inline
def add_restoring_vertical(S, H, TRIG, OUT):
    """``S[OUT:OUT + 3] += g`` of the vertical plane (rows u, w, q of eq. 4.6 with phi = 0)."""
    for w in range(W):
        sth, cth = S[ix(TRIG * W + w)], S[ix((TRIG + 1) * W + w)]
        Wt, Bt = S[ix(H * W + w)], S[ix((H + 1) * W + w)]
        WB = Wt - Bt
        S[ix((OUT + 0) * W + w)] += WB * sth
        S[ix((OUT + 1) * W + w)] += -WB * cth
        S[ix((OUT + 2) * W + w)] += (S[ix((H + 4) * W + w)] * Wt - S[ix((H + 7) * W + w)] * Bt) * sth + \
            (S[ix((H + 2) * W + w)] * Wt - S[ix((H + 5) * W + w)] * Bt) * cth


# ----------------------------------------------------------------------------- the plant
@inline
def rhs_still(S, XO, v, n, ne):
    """``RHS = C(nu) nu + D(nu) nu`` at the state ``S[XO:]`` in every lane (still water)."""
    PM, PMI, PDL, PDQ, PH, C, LIM, X0, X, XS, XN, K, TRIG, RT, RHS, AV, WV, TAUC, TAU, LV, SX, MT, FL, SZ = \
        group_layout(n, ne)
    NU = XO + ne
    coriolis(S, PM, NU, NU, RHS, AV, n, v == V3)
    add_damping(S, PDL, PDQ, NU, NU, RHS, n)


@soa_block
def derivatives(S, XO, DO, TU, discrete, v, n, ne):
    """:func:`quasivel.engine._kernel_plant.derivatives_v` in every lane after its model terms, tau held at ``TU``.

    ``RHS`` holds the model terms (:func:`rhs_still`, or with a current
    :func:`quasivel.engine._kernel_soa_features.rhs_current`); this adds g(eta) and writes
    ``S[DO:DO + m] = [eta_dot, nu_dot (1), z_dot (14)]`` at the state ``S[XO:]``; sin/cos of the
    attitude are read from ``TRIG`` (``[s, c]`` of phi, theta, psi; of psi for H3, theta for V3).
    Where ``|cos(theta)| < cos_min`` (E6) the stage flag ``FL + 1`` is set (dx is still written:
    the run stops).
    """
    PM, PMI, PDL, PDQ, PH, C, LIM, X0, X, XS, XN, K, TRIG, RT, RHS, AV, WV, TAUC, TAU, LV, SX, MT, FL, SZ = \
        group_layout(n, ne)
    NU = XO + ne
    if v == E6:
        add_restoring(S, PH, TRIG, RHS)
        for w in range(W):
            cth = S[ix((TRIG + 3) * W + w)]
            sg = 1.0 if abs(cth) < S[ix((LIM + ne + 3 * n) * W + w)] else 0.0
            old = S[ix((FL + 1) * W + w)]
            S[ix((FL + 1) * W + w)] = sg if sg > old else old
        for w in range(W):
            sphi, cphi = S[ix(TRIG * W + w)], S[ix((TRIG + 1) * W + w)]
            sth, cth = S[ix((TRIG + 2) * W + w)], S[ix((TRIG + 3) * W + w)]
            spsi, cpsi = S[ix((TRIG + 4) * W + w)], S[ix((TRIG + 5) * W + w)]
            u, vv, ww = S[ix((NU + 0) * W + w)], S[ix((NU + 1) * W + w)], S[ix((NU + 2) * W + w)]
            # eta_dot = Rzyx nu1 (Fossen 2011, eq. 2.18)
            S[ix((DO + 0) * W + w)] = cpsi * cth * u + (-spsi * cphi + cpsi * sth * sphi) * vv + \
                (spsi * sphi + cpsi * cphi * sth) * ww
            S[ix((DO + 1) * W + w)] = spsi * cth * u + (cpsi * cphi + sphi * sth * spsi) * vv + \
                (-cpsi * sphi + sth * spsi * cphi) * ww
            S[ix((DO + 2) * W + w)] = -sth * u + cth * sphi * vv + cth * cphi * ww
        for w in range(W):
            sphi, cphi = S[ix(TRIG * W + w)], S[ix((TRIG + 1) * W + w)]
            sth, cth = S[ix((TRIG + 2) * W + w)], S[ix((TRIG + 3) * W + w)]
            pp, q, r = S[ix((NU + 3) * W + w)], S[ix((NU + 4) * W + w)], S[ix((NU + 5) * W + w)]
            # and Tzyx nu2 (eq. 2.28)
            icth = 1.0 / cth
            S[ix((DO + 3) * W + w)] = pp + (sphi * q + cphi * r) * sth * icth
            S[ix((DO + 4) * W + w)] = cphi * q - sphi * r
            S[ix((DO + 5) * W + w)] = (sphi * q + cphi * r) * icth
    elif v == V3:
        add_restoring_vertical(S, PH, TRIG, RHS)
        for w in range(W):
            sth, cth = S[ix(TRIG * W + w)], S[ix((TRIG + 1) * W + w)]
            S[ix((DO + 0) * W + w)] = cth * S[ix((NU + 0) * W + w)] + sth * S[ix((NU + 1) * W + w)]
            S[ix((DO + 1) * W + w)] = -sth * S[ix((NU + 0) * W + w)] + cth * S[ix((NU + 1) * W + w)]
            S[ix((DO + 2) * W + w)] = S[ix((NU + 2) * W + w)]
    else:
        for w in range(W):
            spsi, cpsi = S[ix(TRIG * W + w)], S[ix((TRIG + 1) * W + w)]
            S[ix((DO + 0) * W + w)] = cpsi * S[ix((NU + 0) * W + w)] - spsi * S[ix((NU + 1) * W + w)]
            S[ix((DO + 1) * W + w)] = spsi * S[ix((NU + 0) * W + w)] + cpsi * S[ix((NU + 1) * W + w)]
            S[ix((DO + 2) * W + w)] = S[ix((NU + 2) * W + w)]
    for i in range(n):
        for w in range(W):
            acc = 0.0
            for j in range(n):
                acc += S[ix((PMI + i * n + j) * W + w)] * (S[ix((TU + j) * W + w)] - S[ix((RHS + j) * W + w)])
            S[ix((DO + ne + i) * W + w)] = acc
    for i in range(n):
        for w in range(W):
            S[ix((DO + ne + n + i) * W + w)] = 0.0 if discrete else S[ix((RT + i) * W + w)] - S[ix((NU + i) * W + w)]


# ----------------------------------------------------------------------------- the law
@soa_block
def law28(S, XO, robust, v, n, ne):
    """:func:`quasivel.engine._kernel_law.law_n` for LAW28 (13)/(28) without a current feed-forward, in every lane.

    Reads what the controller knows at ``XO`` (the state ``X``, or the measurement; Euler angles;
    sin/cos of its attitude from ``TRIG``) and the law array
    at ``C``; writes ``WV = [nu_r, a_r, s]``, ``TAUC``, ``TAU`` (clipped) and ``LV`` (the L of (30)).
    With ``robust`` the robust term of (37) is added in the lanes whose law has it.
    """
    PM, PMI, PDL, PDQ, PH, C, LIM, X0, X, XS, XN, K, TRIG, RT, RHS, AV, WV, TAUC, TAU, LV, SX, MT, FL, SZ = \
        group_layout(n, ne)
    nn = n * n
    KD, H, KI, LAM, TMAX, KIND, G1, G2, G3, ROB, BETA, PHI, UI = law_layout(n)
    NU = XO + ne
    for i in range(n):
        for w in range(W):
            e = S[ix((RT + i) * W + w)] - S[ix((NU + i) * W + w)]
            z = S[ix((NU + n + i) * W + w)]
            lam = S[ix((C + LAM + i) * W + w)]
            S[ix((WV + n + i) * W + w)] = S[ix((RT + n + i) * W + w)] + lam * e
            S[ix((WV + i) * W + w)] = S[ix((RT + i) * W + w)] + lam * z
            S[ix((WV + 2 * n + i) * W + w)] = e + lam * z
    coriolis(S, C, NU, WV, TAUC, AV, n, v == V3)
    add_damping(S, C + nn, C + 2 * nn, NU, WV, TAUC, n)
    if n == 6:
        add_restoring(S, C + H, TRIG, TAUC)
    elif v == V3:
        add_restoring_vertical(S, C + H, TRIG, TAUC)
    if robust:  # AV = beta o sat(s_xi / phi), s_xi = Upsilon^-1 s
        for j in range(n):
            for w in range(W):
                sx = 0.0
                for k in range(n):
                    sx += S[ix((C + UI + j * n + k) * W + w)] * S[ix((WV + 2 * n + k) * W + w)]
                phi = S[ix((C + PHI + j) * W + w)]
                sg = 1.0 if sx > 0.0 else (-1.0 if sx < 0.0 else 0.0)
                r = min(max(sx / phi, -1.0), 1.0) if phi > 0.0 else sg
                S[ix((AV + j) * W + w)] = S[ix((C + BETA + j) * W + w)] * r
    for w in range(W):
        S[ix(LV * W + w)] = 0.0
    for i in range(n):
        for w in range(W):
            z = S[ix((NU + n + i) * W + w)]
            acc = S[ix((C + KI + i) * W + w)] * z
            Ms = 0.0
            for j in range(n):
                acc += S[ix((C + i * n + j) * W + w)] * S[ix((WV + n + j) * W + w)] + \
                    S[ix((C + KD + i * n + j) * W + w)] * S[ix((WV + 2 * n + j) * W + w)]
                Ms += S[ix((C + i * n + j) * W + w)] * S[ix((WV + 2 * n + j) * W + w)]
            S[ix((TAUC + i) * W + w)] += acc
            S[ix(LV * W + w)] += 0.5 * (S[ix((WV + 2 * n + i) * W + w)] * Ms + S[ix((C + G3 + i) * W + w)] * z * z)
        if robust:
            for w in range(W):
                rt = 0.0
                for j in range(n):
                    rt += S[ix((C + UI + j * n + i) * W + w)] * S[ix((AV + j) * W + w)]
                tc = S[ix((TAUC + i) * W + w)]
                S[ix((TAUC + i) * W + w)] = tc + rt if S[ix((C + ROB) * W + w)] > 0.0 else tc
        for w in range(W):
            lim = S[ix((C + TMAX + i) * W + w)]
            S[ix((TAU + i) * W + w)] = min(max(S[ix((TAUC + i) * W + w)], -lim), lim)


# ----------------------------------------------------------------------------- metrics
@soa_block
def accumulate(S, t, wgt, last, first, TU, n, ne):
    """:func:`quasivel.engine._kernel_metrics.accumulate` in every lane (``wgt``, ``last``, ``first`` shared).

    The applied force is read at ``TU`` (``TAU``, or the thrusters' ``T f``); saturation compares the
    law's command ``TAUC`` with its clipped value ``TAU``, not with the applied force.

    Computes s_xi (:func:`quasivel.engine._kernel_law.sliding_xi`) into ``SX`` first.
    """
    PM, PMI, PDL, PDQ, PH, C, LIM, X0, X, XS, XN, K, TRIG, RT, RHS, AV, WV, TAUC, TAU, LV, SX, MT, FL, SZ = \
        group_layout(n, ne)
    LAM, UI = law_layout(n)[3], law_layout(n)[12]
    NU = X + ne
    s = MT + _NA * n
    if last:
        for i in range(n):
            for w in range(W):
                acc = 0.0
                for k in range(n):
                    acc += S[ix((C + UI + i * n + k) * W + w)] * (S[ix((RT + k) * W + w)] - S[ix((NU + k) * W + w)] +
                                                               S[ix((C + LAM + k) * W + w)] * S[ix((NU + n + k) * W + w)])
                S[ix((SX + i) * W + w)] = acc
    for i in range(n):
        for w in range(W):
            e = S[ix((RT + i) * W + w)] - S[ix((NU + i) * W + w)]
            ae = abs(e)
            S[ix((MT + i) * W + w)] += wgt * ae
            S[ix((MT + n + i) * W + w)] += wgt * e * e
            S[ix((MT + 2 * n + i) * W + w)] += wgt * t * ae
            S[ix((MT + 10 * n + i) * W + w)] = e
        for k in range(4):
            if t >= AFTER[k] - 1e-12:
                for w in range(W):
                    ae = abs(S[ix((RT + i) * W + w)] - S[ix((NU + i) * W + w)])
                    old = S[ix((MT + (3 + k) * n + i) * W + w)]
                    S[ix((MT + (3 + k) * n + i) * W + w)] = ae if ae > old else old
        if last:
            for w in range(W):
                e = S[ix((RT + i) * W + w)] - S[ix((NU + i) * W + w)]
                S[ix((MT + 7 * n + i) * W + w)] += e * e
                ax, old = abs(S[ix((SX + i) * W + w)]), S[ix((MT + 12 * n + i) * W + w)]
                S[ix((MT + 12 * n + i) * W + w)] = ax if ax > old else old
        if not first:
            for w in range(W):
                S[ix((MT + 11 * n + i) * W + w)] += abs(S[ix((TU + i) * W + w)] - S[ix((s + 3 + i) * W + w)])
        for w in range(W):
            tc, tu, ts = S[ix((TAUC + i) * W + w)], S[ix((TU + i) * W + w)], S[ix((TAU + i) * W + w)]
            S[ix((s + 3 + i) * W + w)] = tu
            at, old = abs(tu), S[ix((MT + 8 * n + i) * W + w)]
            S[ix((MT + 8 * n + i) * W + w)] = at if at > old else old
            S[ix((MT + 9 * n + i) * W + w)] += 1.0 if abs(tc - ts) > 1e-12 * (1.0 + abs(tc)) else 0.0
            az, old = abs(S[ix((NU + n + i) * W + w)]), S[ix((MT + 13 * n + i) * W + w)]
            S[ix((MT + 13 * n + i) * W + w)] = az if az > old else old
    for w in range(W):
        L = S[ix(LV * W + w)]
        S[ix(s * W + w)] = L
        old = S[ix((s + 1) * W + w)]
        S[ix((s + 1) * W + w)] = L if L > old else old
        S[ix((s + 2) * W + w)] += 1.0


def check_layout(n: int) -> None:
    """Assert that the metrics block of :func:`group_layout` is as long as :func:`metrics_size`."""
    lay = group_layout.py_func(n, n)
    assert lay[22] - lay[21] == metrics_size(n)
