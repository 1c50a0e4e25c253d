"""Compiled control-law block: the family (28) (GVC (13), Slotine-Li (38)) with the robust term of (37), and the baselines.

The NumPy forms these are tested against are the controllers' own ``__call__``
(:mod:`quasivel.control`). The law's constants are the flat array ``c`` documented in
:mod:`quasivel.engine._kernel` (shared with :class:`quasivel.control.RealTimeLaw` and the C code
generator), plus the named structure :data:`LawX` of the model's added mass and extra damping terms.
"""

from __future__ import annotations

import math
from collections import namedtuple

from ._kernel_metrics import block, inline
from ._kernel_plant import V3, add_damping_terms, add_damping_times, add_restoring, add_restoring_vertical, coriolis_times

#: The controller model's added mass M_A (n x n, flat; for the current feed-forward) and extra damping terms (m x 5).
LawX = namedtuple("LawX", "M_A d_terms")

#: Law kinds: the family (28) (GVC (13), Slotine-Li (38)), PID, computed torque, integral sliding mode.
LAW28, PID, COMPUTED_TORQUE, SMC = 0, 1, 2, 3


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


@block
def law_n(x, T, row, c, lx, ff, nuc, tau_cmd, tau, w, a, sc, cs, h, v, n):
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
    for LAW28 (g3 = k_I). ``w`` (3n), ``a`` and ``sc`` (n) are scratch; ``h`` is the control period.

    ``x = [eta, nu, z]`` (3n, Euler angles) is what the controller knows: the state, or the
    measurement of the discrete controller. ``lx`` (:data:`LawX`) holds the model's added mass and
    extra damping terms; with ``ff`` (current feed-forward) the body current ``nuc`` enters the model
    terms as ``C_RB(nu) v + C_A(nu_r) v + D(nu_r) v``, nu_r = nu - nu_c (Fossen 2011, eq. 10.1).
    ``v`` is the model variant (:mod:`quasivel.engine._kernel_plant`): the vertical plane has its own C and g.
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
    coriolis_times(c, 0, x, n, w, 0, tau_cmd, a, n, v == V3)
    if ff:  # C(nu) is linear in M: C_RB(nu) + C_A(nu - nu_c) = C(nu) - C_A(nu_c); D at nu_r = nu - nu_c
        coriolis_times(lx.M_A, 0, nuc, 0, w, 0, sc, a, n, v == V3)
        for i in range(n):
            tau_cmd[i] -= sc[i]
            sc[i] = x[n + i] - nuc[i]
        add_damping_times(c, nn, c, 2 * nn, sc, 0, w, 0, tau_cmd, n)
        add_damping_terms(lx.d_terms, sc, 0, w, 0, tau_cmd)
    else:
        add_damping_times(c, nn, c, 2 * nn, x, n, w, 0, tau_cmd, n)
        add_damping_terms(lx.d_terms, x, n, w, 0, tau_cmd)
    if n == 6:
        add_restoring(c, H, math.sin(x[3]), math.cos(x[3]), math.sin(x[4]), math.cos(x[4]), tau_cmd)
    elif v == V3:
        add_restoring_vertical(c, H, math.sin(x[2]), math.cos(x[2]), tau_cmd)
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


@block
def sliding_xi(x, T, row, c, out, n):
    """``out[:n] = s_xi = Upsilon^-1 (nu~ + Lambda z)`` with the Upsilon^-1 and Lambda packed in ``c``."""
    LAM, UI = law_layout(n)[3], law_layout(n)[12]
    for i in range(n):
        acc = 0.0
        for k in range(n):
            acc += c[UI + i * n + k] * (T[row, k] - x[n + k] + c[LAM + k] * x[2 * n + k])
        out[i] = acc
