"""The lane forms of the plant, the GVC law and the metrics for the structure-of-arrays batch kernel.

Each function computes one lane ``w`` of a block of :data:`~quasivel.sim._kernel_soa_math.W` runs
and is called inside a ``for w in range(W)`` loop, which LLVM turns into vector code. Every quantity
of the block lives in one flat array ``S`` (a group's memory, :func:`group_layout`): quantity ``q``
entry ``j`` of lane ``w`` is ``S[(q + j) * W + w]``, so that every offset is a compile-time constant
and LLVM can prove that no two quantities overlap. The operations are those of the scalar blocks
(:func:`quasivel.sim._kernel_plant.derivatives_v`, :func:`quasivel.sim._kernel_law.law_n` for
:data:`~quasivel.sim._kernel_law.LAW28`, :func:`quasivel.sim._kernel_metrics.accumulate`) in the
same order; sin/cos come from :func:`~quasivel.sim._kernel_soa_math.sincos` (a table ``TRIG`` filled
before the lane loop).
"""

from __future__ import annotations

from ._kernel_law import law_layout
from ._kernel_metrics import AFTER, LAST, inline, metrics_size
from ._kernel_plant import E6, V3
from ._kernel_soa_math import W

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


# ----------------------------------------------------------------------------- model terms, one lane
@inline
def mat_vec(S, MO, XO, OUT, w, n):
    """``S[OUT + i] = sum_j M[i, j] x_j`` (M at ``MO``, x at ``XO``) for lane w."""
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += S[(MO + i * n + j) * W + w] * S[(XO + j) * W + w]
        S[(OUT + i) * W + w] = acc


@inline
def coriolis_lane(S, MO, NO, VO, OUT, AO, w, n, vert):
    """``S[OUT:] = C(nu) v`` (Fossen 2011, Thm. 3.2), M at ``MO``, nu at ``NO``, v at ``VO``; ``AO`` scratch (M nu)."""
    mat_vec(S, MO, NO, AO, w, n)
    if n == 6:
        a0, a1, a2 = S[(AO + 0) * W + w], S[(AO + 1) * W + w], S[(AO + 2) * W + w]
        a3, a4, a5 = S[(AO + 3) * W + w], S[(AO + 4) * W + w], S[(AO + 5) * W + w]
        v0, v1, v2 = S[(VO + 0) * W + w], S[(VO + 1) * W + w], S[(VO + 2) * W + w]
        v3, v4, v5 = S[(VO + 3) * W + w], S[(VO + 4) * W + w], S[(VO + 5) * W + w]
        S[(OUT + 0) * W + w] = v4 * a2 - v5 * a1
        S[(OUT + 1) * W + w] = v5 * a0 - v3 * a2
        S[(OUT + 2) * W + w] = v3 * a1 - v4 * a0
        S[(OUT + 3) * W + w] = v1 * a2 - v2 * a1 + v4 * a5 - v5 * a4
        S[(OUT + 4) * W + w] = v2 * a0 - v0 * a2 + v5 * a3 - v3 * a5
        S[(OUT + 5) * W + w] = v0 * a1 - v1 * a0 + v3 * a4 - v4 * a3
    else:
        a0, a1 = S[(AO + 0) * W + w], S[(AO + 1) * W + w]
        v0, v1, v2 = S[(VO + 0) * W + w], S[(VO + 1) * W + w], S[(VO + 2) * W + w]
        if vert:
            S[(OUT + 0) * W + w] = a1 * v2
            S[(OUT + 1) * W + w] = -a0 * v2
            S[(OUT + 2) * W + w] = a0 * v1 - a1 * v0
        else:
            S[(OUT + 0) * W + w] = -a1 * v2
            S[(OUT + 1) * W + w] = a0 * v2
            S[(OUT + 2) * W + w] = a1 * v0 - a0 * v1


@inline
def add_damping_lane(S, DL, DQ, NO, VO, OUT, w, n):
    """``S[OUT:] += D(nu) v``, ``D[i, j] = D_lin[i, j] + D_quad[i, j] |nu_j|`` (at ``DL``, ``DQ``)."""
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += (S[(DL + i * n + j) * W + w] + S[(DQ + i * n + j) * W + w] * abs(S[(NO + j) * W + w])) * \
                S[(VO + j) * W + w]
        S[(OUT + i) * W + w] += acc


@inline
def add_restoring_lane(S, H, sphi, cphi, sth, cth, OUT, w):
    """``S[OUT:OUT + 6] += g(eta)`` (Fossen 2011, eq. 4.6), ``[W, B, r_g, r_b]`` at ``H``."""
    Wt, Bt = S[H * W + w], S[(H + 1) * W + w]
    xg, yg, zg = S[(H + 2) * W + w], S[(H + 3) * W + w], S[(H + 4) * W + w]
    xb, yb, zb = S[(H + 5) * W + w], S[(H + 6) * W + w], S[(H + 7) * W + w]
    WB = Wt - Bt
    S[(OUT + 0) * W + w] += WB * sth
    S[(OUT + 1) * W + w] += -WB * cth * sphi
    S[(OUT + 2) * W + w] += -WB * cth * cphi
    S[(OUT + 3) * W + w] += -(yg * Wt - yb * Bt) * cth * cphi + (zg * Wt - zb * Bt) * cth * sphi
    S[(OUT + 4) * W + w] += (zg * Wt - zb * Bt) * sth + (xg * Wt - xb * Bt) * cth * cphi
    S[(OUT + 5) * W + w] += -(xg * Wt - xb * Bt) * cth * sphi - (yg * Wt - yb * Bt) * sth


@inline
def add_restoring_vertical_lane(S, H, sth, cth, OUT, w):
    """``S[OUT:OUT + 3] += g`` of the vertical plane (rows u, w, q of eq. 4.6 with phi = 0)."""
    Wt, Bt = S[H * W + w], S[(H + 1) * W + w]
    WB = Wt - Bt
    S[(OUT + 0) * W + w] += WB * sth
    S[(OUT + 1) * W + w] += -WB * cth
    S[(OUT + 2) * W + w] += (S[(H + 4) * W + w] * Wt - S[(H + 7) * W + w] * Bt) * sth + \
        (S[(H + 2) * W + w] * Wt - S[(H + 5) * W + w] * Bt) * cth


# ----------------------------------------------------------------------------- the plant, one lane
@inline
def derivatives_lane(S, XO, DO, discrete, w, v, n, ne):
    """Lane w of :func:`quasivel.sim._kernel_plant.derivatives_v` without a current, tau held at ``TAU``.

    ``S[DO:DO + m] = [eta_dot, nu_dot (1), z_dot (14)]`` at the state ``S[XO:]``; sin/cos of the
    attitude are read from ``TRIG`` (``[s, c]`` of phi, theta, psi; of psi for H3, theta for V3).
    Returns 1.0 where ``|cos(theta)| < cos_min`` (E6; dx is still written, the run stops), else 0.0.
    """
    PM, PMI, PDL, PDQ, PH, C, LIM, X0, X, XS, XN, K, TRIG, RT, RHS, AV, WV, TAUC, TAU, LV, SX, MT, FL, SZ = \
        group_layout(n, ne)
    NU = XO + ne
    coriolis_lane(S, PM, NU, NU, RHS, AV, w, n, v == V3)
    add_damping_lane(S, PDL, PDQ, NU, NU, RHS, w, n)
    sing = 0.0
    if v == E6:
        sphi, cphi = S[TRIG * W + w], S[(TRIG + 1) * W + w]
        sth, cth = S[(TRIG + 2) * W + w], S[(TRIG + 3) * W + w]
        spsi, cpsi = S[(TRIG + 4) * W + w], S[(TRIG + 5) * W + w]
        sing = 1.0 if abs(cth) < S[(LIM + ne + 3 * n) * W + w] else 0.0
        add_restoring_lane(S, PH, sphi, cphi, sth, cth, RHS, w)
        u, vv, ww = S[(NU + 0) * W + w], S[(NU + 1) * W + w], S[(NU + 2) * W + w]
        pp, q, r = S[(NU + 3) * W + w], S[(NU + 4) * W + w], S[(NU + 5) * W + w]
        # eta_dot = Rzyx nu1 (Fossen 2011, eq. 2.18) and Tzyx nu2 (eq. 2.28)
        S[(DO + 0) * W + w] = cpsi * cth * u + (-spsi * cphi + cpsi * sth * sphi) * vv + \
            (spsi * sphi + cpsi * cphi * sth) * ww
        S[(DO + 1) * W + w] = spsi * cth * u + (cpsi * cphi + sphi * sth * spsi) * vv + \
            (-cpsi * sphi + sth * spsi * cphi) * ww
        S[(DO + 2) * W + w] = -sth * u + cth * sphi * vv + cth * cphi * ww
        icth = 1.0 / cth
        S[(DO + 3) * W + w] = pp + (sphi * q + cphi * r) * sth * icth
        S[(DO + 4) * W + w] = cphi * q - sphi * r
        S[(DO + 5) * W + w] = (sphi * q + cphi * r) * icth
    elif v == V3:
        sth, cth = S[TRIG * W + w], S[(TRIG + 1) * W + w]
        add_restoring_vertical_lane(S, PH, sth, cth, RHS, w)
        S[(DO + 0) * W + w] = cth * S[(NU + 0) * W + w] + sth * S[(NU + 1) * W + w]
        S[(DO + 1) * W + w] = -sth * S[(NU + 0) * W + w] + cth * S[(NU + 1) * W + w]
        S[(DO + 2) * W + w] = S[(NU + 2) * W + w]
    else:
        spsi, cpsi = S[TRIG * W + w], S[(TRIG + 1) * W + w]
        S[(DO + 0) * W + w] = cpsi * S[(NU + 0) * W + w] - spsi * S[(NU + 1) * W + w]
        S[(DO + 1) * W + w] = spsi * S[(NU + 0) * W + w] + cpsi * S[(NU + 1) * W + w]
        S[(DO + 2) * W + w] = S[(NU + 2) * W + w]
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += S[(PMI + i * n + j) * W + w] * (S[(TAU + j) * W + w] - S[(RHS + j) * W + w])
        S[(DO + ne + i) * W + w] = acc
        if discrete:
            S[(DO + ne + n + i) * W + w] = 0.0
        else:
            S[(DO + ne + n + i) * W + w] = S[(RT + i) * W + w] - S[(NU + i) * W + w]
    return sing


# ----------------------------------------------------------------------------- the law, one lane
@inline
def law28_lane(S, robust, w, v, n, ne):
    """Lane w of :func:`quasivel.sim._kernel_law.law_n` for LAW28 (13)/(28) without a current feed-forward.

    Reads the state at ``X`` (Euler angles; sin/cos of the attitude from ``TRIG``) and the law array
    at ``C``; writes ``WV = [nu_r, a_r, s]``, ``TAUC``, ``TAU`` (clipped) and ``LV`` (the L of (30)).
    With ``robust`` the robust term of (37) is added in the lanes whose law has it.
    """
    PM, PMI, PDL, PDQ, PH, C, LIM, X0, X, XS, XN, K, TRIG, RT, RHS, AV, WV, TAUC, TAU, LV, SX, MT, FL, SZ = \
        group_layout(n, ne)
    nn = n * n
    KD, H, KI, LAM, TMAX, KIND, G1, G2, G3, ROB, BETA, PHI, UI = law_layout(n)
    NU = X + ne
    for i in range(n):
        e = S[(RT + i) * W + w] - S[(NU + i) * W + w]
        z = S[(NU + n + i) * W + w]
        lam = S[(C + LAM + i) * W + w]
        S[(WV + n + i) * W + w] = S[(RT + n + i) * W + w] + lam * e
        S[(WV + i) * W + w] = S[(RT + i) * W + w] + lam * z
        S[(WV + 2 * n + i) * W + w] = e + lam * z
    coriolis_lane(S, C, NU, WV, TAUC, AV, w, n, v == V3)
    add_damping_lane(S, C + nn, C + 2 * nn, NU, WV, TAUC, w, n)
    if n == 6:
        add_restoring_lane(S, C + H, S[TRIG * W + w], S[(TRIG + 1) * W + w], S[(TRIG + 2) * W + w],
                           S[(TRIG + 3) * W + w], TAUC, w)
    elif v == V3:
        add_restoring_vertical_lane(S, C + H, S[TRIG * W + w], S[(TRIG + 1) * W + w], TAUC, w)
    if robust:  # AV = beta o sat(s_xi / phi), s_xi = Upsilon^-1 s
        for j in range(n):
            sx = 0.0
            for k in range(n):
                sx += S[(C + UI + j * n + k) * W + w] * S[(WV + 2 * n + k) * W + w]
            phi = S[(C + PHI + j) * W + w]
            sg = 1.0 if sx > 0.0 else (-1.0 if sx < 0.0 else 0.0)
            r = min(max(sx / phi, -1.0), 1.0) if phi > 0.0 else sg
            S[(AV + j) * W + w] = S[(C + BETA + j) * W + w] * r
    on = S[(C + ROB) * W + w] > 0.0
    L = 0.0
    for i in range(n):
        z = S[(NU + n + i) * W + w]
        acc = S[(C + KI + i) * W + w] * z
        Ms = 0.0
        for j in range(n):
            acc += S[(C + i * n + j) * W + w] * S[(WV + n + j) * W + w] + \
                S[(C + KD + i * n + j) * W + w] * S[(WV + 2 * n + j) * W + w]
            Ms += S[(C + i * n + j) * W + w] * S[(WV + 2 * n + j) * W + w]
        tc = S[(TAUC + i) * W + w] + acc
        if robust:
            rt = 0.0
            for j in range(n):
                rt += S[(C + UI + j * n + i) * W + w] * S[(AV + j) * W + w]
            tc = tc + rt if on else tc
        S[(TAUC + i) * W + w] = tc
        L += 0.5 * (S[(WV + 2 * n + i) * W + w] * Ms + S[(C + G3 + i) * W + w] * z * z)
        lim = S[(C + TMAX + i) * W + w]
        S[(TAU + i) * W + w] = min(max(tc, -lim), lim)
    S[LV * W + w] = L


# ----------------------------------------------------------------------------- metrics, one lane
@inline
def accumulate_lane(S, t, wgt, last, first, w, n, ne):
    """Lane w of :func:`quasivel.sim._kernel_metrics.accumulate` (``wgt``, ``last``, ``first`` shared by the block).

    Computes s_xi (:func:`quasivel.sim._kernel_law.sliding_xi`) into ``SX`` first.
    """
    PM, PMI, PDL, PDQ, PH, C, LIM, X0, X, XS, XN, K, TRIG, RT, RHS, AV, WV, TAUC, TAU, LV, SX, MT, FL, SZ = \
        group_layout(n, ne)
    LAM, UI = law_layout(n)[3], law_layout(n)[12]
    NU = X + ne
    for i in range(n):
        acc = 0.0
        for k in range(n):
            acc += S[(C + UI + i * n + k) * W + w] * (S[(RT + k) * W + w] - S[(NU + k) * W + w] +
                                                       S[(C + LAM + k) * W + w] * S[(NU + n + k) * W + w])
        S[(SX + i) * W + w] = acc
    s = MT + _NA * n
    for i in range(n):
        e = S[(RT + i) * W + w] - S[(NU + i) * W + w]
        ae = abs(e)
        S[(MT + i) * W + w] += wgt * ae
        S[(MT + n + i) * W + w] += wgt * e * e
        S[(MT + 2 * n + i) * W + w] += wgt * t * ae
        for k in range(4):
            if t >= AFTER[k] - 1e-12:
                old = S[(MT + (3 + k) * n + i) * W + w]
                S[(MT + (3 + k) * n + i) * W + w] = ae if ae > old else old
        if last:
            S[(MT + 7 * n + i) * W + w] += e * e
        tc, tu = S[(TAUC + i) * W + w], S[(TAU + i) * W + w]
        at, old = abs(tu), S[(MT + 8 * n + i) * W + w]
        S[(MT + 8 * n + i) * W + w] = at if at > old else old
        S[(MT + 9 * n + i) * W + w] += 1.0 if abs(tc - tu) > 1e-12 * (1.0 + abs(tc)) else 0.0
        S[(MT + 10 * n + i) * W + w] = e
        if not first:
            S[(MT + 11 * n + i) * W + w] += abs(tu - S[(s + 3 + i) * W + w])
        S[(s + 3 + i) * W + w] = tu
        if last:
            ax, old = abs(S[(SX + i) * W + w]), S[(MT + 12 * n + i) * W + w]
            S[(MT + 12 * n + i) * W + w] = ax if ax > old else old
        az, old = abs(S[(NU + n + i) * W + w]), S[(MT + 13 * n + i) * W + w]
        S[(MT + 13 * n + i) * W + w] = az if az > old else old
    L = S[LV * W + w]
    S[s * W + w] = L
    old = S[(s + 1) * W + w]
    S[(s + 1) * W + w] = L if L > old else old
    S[(s + 2) * W + w] += 1.0


def check_layout(n: int) -> None:
    """Assert that the metrics block of :func:`group_layout` is as long as :func:`metrics_size`."""
    lay = group_layout.py_func(n, n)
    assert lay[22] - lay[21] == metrics_size(n)
