"""Thrust allocation, compiled form: the two-stage active-set method of :mod:`.allocation` in loops.

The functions are ``numba.njit`` kernels that a simulation kernel calls directly (no Python
objects, ``f`` written in place, small scratch arrays allocated inside):

``allocate_qp(T, tau, f_min, f_max, w, f) -> int``
    The exact allocation of :func:`quasivel.model.allocation.allocate` (``method="qp"``): stage 1,
    bounded least squares ``min |T f - tau|`` in the box (active set in the manner of Stark &
    Parker's BVLS); stage 2, the strictly convex QP ``min sum(w f^2)`` s.t. ``T f = T f1`` and the
    box (primal active set, Nocedal & Wright 2006, Alg. 16.3, with multiplier checks). Returns 0
    when ``tau`` is attainable (``T f = tau``), 1 when not (``f`` is the least-squares allocation).
``allocate_pinv(T, tau, f_min, f_max, w, f) -> int``
    The clipped weighted pseudo-inverse ``clip(W^-1 T^T (T W^-1 T^T)^-1 tau, f_min, f_max)``;
    returns 0 when the clipped ``f`` still gives ``T f = tau``, else 1.

Arguments: ``T`` C-contiguous float64, shape ``(n, k)``; ``tau`` ``(n,)``; ``f_min``, ``f_max``,
``w`` (weights > 0) and the output ``f`` ``(k,)``. Nothing is checked here: the NumPy form
validates user input.

How the compiled form differs from the NumPy form (same answer, which is unique; the tests hold
them together to 1e-10):

* fast path: the weighted pseudo-inverse solution, returned at once when it is inside the box;
* stage 1 starts from its clip with the thrusters strictly inside free; while the free set spans
  ``R^n`` its target is the least ``sum(w z^2)`` with zero residual (so an attainable ``tau``
  usually ends stage 1 at, or next to, the stage-2 answer, and stage 2 starts from that free set
  with its multiplier); otherwise a basic least-squares solution (Householder QR with column
  pivoting, rank truncated at ``RANK_RTOL``);
* when ``tau`` is not attainable, the thrusters with a strictly non-zero stage-1 multiplier stay
  on their bound in stage 2, and stage 2 is skipped when the remaining free columns are
  independent (the answer is then unique);
* the stage-2 subproblem is solved by the normal equations ``T_F W^-1 T_F^T lam = c``
  (pivoted Cholesky, one refinement step on the constraint residual) where that is verified to
  be accurate, else by a pivoted QR of ``W^-1/2 T_F^T`` (the NumPy form: ``numpy.linalg.lstsq``).

The compiled cache's directory is keyed on this file and on :mod:`.allocation`, whose tolerances
it takes (``quasivel._cache.kernel_key``), so an edit to either recompiles every caller.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from .allocation import ATTAIN_RTOL, MULT_RTOL, STRICT_RTOL

__all__ = ["allocate_qp", "allocate_pinv", "RANK_RTOL", "CHOL_RTOL", "CHOL_RESIDUAL"]

#: A pivot of the QR below this fraction of the first (largest) one ends the numerical rank
#: (also ``QV_RANK_RTOL`` of the generated C, :mod:`quasivel.codegen.c_alloc`).
RANK_RTOL = 1e-11
#: The Cholesky route gives up on a pivot below this fraction of the largest diagonal of M
#: (also ``QV_CHOL_RTOL`` of the generated C).
CHOL_RTOL = 1e-13
#: The Cholesky route also gives up when the constraint residual |c - T_F x|_inf stays above
#: this fraction of its scale, sum |c| + sum |t_ij x_j| (also ``QV_CHOL_RESIDUAL`` of the generated C).
CHOL_RESIDUAL = 1e-14

_JIT = dict(cache=True, nogil=True, error_model="numpy")


@nb.njit(**_JIT)
def _qr(C, m, n, V, beta, piv):
    """Householder QR with column pivoting, A P = Q R, of the m x n matrix A stored by columns,
    ``C[c, i] = A[i, c]``, in place; returns the numerical rank.

    Afterwards ``C[q, p] = R[p, q]`` (p <= q); reflector j is ``H_j = I - beta_j v_j v_j^T`` with
    ``v_j[i] = V[j, i]`` for i >= j; ``piv[q]`` is the column of A at position q of A P.
    """
    for j in range(n):
        piv[j] = j
    rank = 0
    r00 = 0.0
    for j in range(min(m, n)):
        best = -1.0
        bc = j
        for c in range(j, n):
            s = 0.0
            for i in range(j, m):
                s += C[c, i] * C[c, i]
            if s > best:
                best = s
                bc = c
        if bc != j:
            for i in range(m):
                C[j, i], C[bc, i] = C[bc, i], C[j, i]
            piv[j], piv[bc] = piv[bc], piv[j]
        norm = math.sqrt(best)
        if j == 0:
            r00 = norm
        if norm == 0.0 or norm <= RANK_RTOL * r00:
            break
        x0 = C[j, j]
        alpha = -norm if x0 >= 0.0 else norm
        v0 = x0 - alpha
        V[j, j] = v0
        vv = v0 * v0
        for i in range(j + 1, m):
            V[j, i] = C[j, i]
            vv += C[j, i] * C[j, i]
            C[j, i] = 0.0
        C[j, j] = alpha
        bj = 2.0 / vv
        beta[j] = bj
        for c in range(j + 1, n):
            s = 0.0
            for i in range(j, m):
                s += V[j, i] * C[c, i]
            s *= bj
            for i in range(j, m):
                C[c, i] -= s * V[j, i]
        rank = j + 1
    return rank


@nb.njit(**_JIT)
def _apply_h(V, beta, m, j, b):
    """b <- H_j b for reflector j of :func:`_qr` (rows j..m-1)."""
    s = 0.0
    for i in range(j, m):
        s += V[j, i] * b[i]
    s *= beta[j]
    for i in range(j, m):
        b[i] -= s * V[j, i]


@nb.njit(**_JIT)
def _chol_solve(S, n, rank, piv, rhs, u, out):
    """out = P [L11^-T u; 0], u = L11^-1 (P^T rhs)[:rank], for a lower triangle L in S (u kept)."""
    for q in range(rank):
        t = rhs[piv[q]]
        for p in range(q):
            t -= S[q, p] * u[p]
        u[q] = t / S[q, q]
    for i in range(n):
        out[i] = 0.0
    for q in range(rank - 1, -1, -1):
        t = u[q]
        for p in range(q + 1, rank):
            t -= S[p, q] * out[piv[p]]
        out[piv[q]] = t / S[q, q]


@nb.njit(**_JIT)
def _ls_free(T, c, free, n, k, C, V, beta, piv, b, z):
    """Stage-1 subproblem: z_F minimizing |T_F z_F - c| (basic solution of the pivoted QR)."""
    m = 0
    for j in range(k):
        if free[j]:
            for i in range(n):
                C[m, i] = T[i, j]
            m += 1
    rank = _qr(C, n, m, V, beta, piv)
    for i in range(n):
        b[i] = c[i]
    for j in range(rank):
        _apply_h(V, beta, n, j, b)
    for j in range(rank - 1, -1, -1):  # back substitution R11 u = (Q^T c)[:rank]
        s = b[j]
        for q in range(j + 1, rank):
            s -= C[q, j] * b[q]
        b[j] = s / C[j, j]
    for q in range(m):  # u scattered back through the pivots; the truncated part is zero
        beta[q] = 0.0  # beta is free now: the buffer of the m unknowns
    for q in range(rank):
        beta[piv[q]] = b[q]
    m = 0
    for j in range(k):
        if free[j]:
            z[j] = beta[m]
            m += 1
    return rank


@nb.njit(**_JIT)
def _min_norm_free(T, c, w, free, n, k, C, V, beta, piv, b, z, lam):
    """Stage-2 subproblem: x_F of least sum(w x^2) with T_F x_F = c, and the multiplier lam.

    With A = W_F^-1/2 T_F^T (m x n), A P = Q R: x_F = W_F^-1/2 Q [R11^-T (P^T c)[:r]; 0] and
    lam = P [R11^-1 R11^-T (P^T c)[:r]; 0], so that W_F x_F = T_F^T lam (stationarity).
    Writes x_F into z at the free indices.
    """
    m = 0
    for j in range(k):
        if free[j]:
            s = 1.0 / math.sqrt(w[j])
            for i in range(n):
                C[i, m] = T[i, j] * s
            m += 1
    rank = _qr(C, m, n, V, beta, piv)
    for q in range(m):
        b[q] = 0.0
    # C holds R^T, a lower triangle: u = R11^-T (P^T c)[:r] into b, lam = P [R11^-1 u; 0]
    _chol_solve(C, n, rank, piv, c, b, lam)
    for j in range(rank - 1, -1, -1):  # z = Q [u; 0]
        _apply_h(V, beta, m, j, b)
    m = 0
    for j in range(k):
        if free[j]:
            z[j] = b[m] / math.sqrt(w[j])
            m += 1
    return rank


@nb.njit(**_JIT)
def _min_norm_chol(T, c, w, free, n, k, S, piv, u, rho, dl, z, lam):
    """The subproblem of :func:`_min_norm_free` by the normal equations, when T_F has full row rank.

    M = T_F W_F^-1 T_F^T = P L L^T P^T (pivoted Cholesky), M lam = c, x_F = W_F^-1 T_F^T lam, then
    one step of iterative refinement on the constraint residual c - T_F x_F. Returns False (and
    the caller takes the QR route) when M is numerically singular or the residual stays above
    ``CHOL_RESIDUAL`` of its scale: the squared condition number is only trusted where checked.
    """
    for j in range(k):  # z holds 1/w on the free set, 0 elsewhere, until x overwrites it
        z[j] = 1.0 / w[j] if free[j] else 0.0
    for p in range(n):  # M[p, q] = sum_j T[p, j] T[q, j] / w_j as scalar sums (rows of T are contiguous)
        piv[p] = p
        for q in range(p + 1):
            t = 0.0
            for j in range(k):
                t += T[p, j] * z[j] * T[q, j]
            S[p, q] = t
            S[q, p] = t
    d00 = 0.0
    for p in range(n):
        d00 = max(d00, S[p, p])
    if d00 <= 0.0:
        return False
    for j in range(n):
        best = S[j, j]
        bp = j
        for p in range(j + 1, n):
            if S[p, p] > best:
                best = S[p, p]
                bp = p
        if best <= CHOL_RTOL * d00:
            return False
        if bp != j:
            for q in range(n):  # symmetric swap: rows j, bp, then columns j, bp
                S[j, q], S[bp, q] = S[bp, q], S[j, q]
            for q in range(n):
                S[q, j], S[q, bp] = S[q, bp], S[q, j]
            piv[j], piv[bp] = piv[bp], piv[j]
        d = math.sqrt(S[j, j])
        S[j, j] = d
        for p in range(j + 1, n):
            S[p, j] /= d
        for p in range(j + 1, n):
            for q in range(j + 1, p + 1):
                S[p, q] -= S[p, j] * S[q, j]
                S[q, p] = S[p, q]
    _chol_solve(S, n, n, piv, c, u, lam)
    for it in range(2):
        for j in range(k):
            if free[j]:
                x = 0.0
                for i in range(n):
                    x += T[i, j] * lam[i]
                z[j] = x / w[j]
            else:
                z[j] = 0.0
        scale = 0.0
        for i in range(n):
            t = c[i]
            a = abs(c[i])
            for j in range(k):
                t -= T[i, j] * z[j]
                a += abs(T[i, j] * z[j])
            rho[i] = t
            scale += a
        res = 0.0
        for i in range(n):
            res = max(res, abs(rho[i]))
        if res <= CHOL_RESIDUAL * scale:
            return True
        if it == 1:
            return False
        _chol_solve(S, n, n, piv, rho, u, dl)  # refinement: lam += M^-1 (c - T_F x_F)
        for i in range(n):
            lam[i] += dl[i]
    return False


@nb.njit(**_JIT)
def _min_norm(T, c, w, free, n, k, C, V, beta, piv, b, z, lam):
    """:func:`_min_norm_chol` where it is safe (T_F of full row rank, checked), else :func:`_min_norm_free`.

    Returns the rank of T_F (n on the Cholesky route). Entries of z off the free set are scratch.
    """
    mm = C.shape[0]  # beta and b hold 2 mm: u, rho and dl do not overlap
    if _min_norm_chol(T, c, w, free, n, k, C, piv, b[:n], b[mm:mm + n], beta[:n], z, lam):
        return n
    return _min_norm_free(T, c, w, free, n, k, C, V, beta, piv, b, z, lam)


@nb.njit(**_JIT)
def _residual(T, tau, f, n, k, r):
    """r = tau - T f; returns |r|."""
    s2 = 0.0
    for i in range(n):
        s = tau[i]
        for j in range(k):
            s -= T[i, j] * f[j]
        r[i] = s
        s2 += s * s
    return math.sqrt(s2)


@nb.njit(**_JIT)
def _scratch(n, k):
    """Work arrays in three allocations: C, V (mm x mm, mm = max(n, k)), beta, b (2 mm), z, f0 (k),
    r, c, lam, y (n), the pivots, and the free / excl / strict masks (k each)."""
    mm = max(n, k)
    buf = np.empty(2 * mm * mm + 4 * mm + 2 * k + 4 * n)
    C = buf[0:mm * mm].reshape((mm, mm))
    V = buf[mm * mm:2 * mm * mm].reshape((mm, mm))
    o = 2 * mm * mm
    beta = buf[o:o + 2 * mm]
    b = buf[o + 2 * mm:o + 4 * mm]
    o += 4 * mm
    z = buf[o:o + k]
    f0 = buf[o + k:o + 2 * k]
    o += 2 * k
    r = buf[o:o + n]
    c = buf[o + n:o + 2 * n]
    lam = buf[o + 2 * n:o + 3 * n]
    y = buf[o + 3 * n:o + 4 * n]
    masks = np.empty(3 * k, dtype=np.bool_)
    return (C, V, beta, np.empty(mm, dtype=np.int64), b, z, f0, r, c, lam, y,
            masks[0:k], masks[k:2 * k], masks[2 * k:3 * k])


@nb.njit(**_JIT)
def _fixed_rhs(T, y, f, free, n, k, c):
    """c = y - T_B f_B, the part of y the free thrusters must make."""
    for i in range(n):
        t = y[i]
        for j in range(k):
            if not free[j]:
                t -= T[i, j] * f[j]
        c[i] = t


@nb.njit(**_JIT)
def _multiplier(T, r, j, n):
    """(t_j^T r, |t_j|)."""
    g = 0.0
    tn = 0.0
    for i in range(n):
        g += T[i, j] * r[i]
        tn += T[i, j] * T[i, j]
    return g, math.sqrt(tn)


@nb.njit(**_JIT)
def _ratio_test(f, z, free, lb, ub, k):
    """Longest step alpha <= 1 from f towards z (free thrusters) in the box, and who blocks (-1: none)."""
    alpha = 1.0
    blk = -1
    for j in range(k):
        if free[j]:
            a = 2.0
            if z[j] < lb[j]:
                a = (lb[j] - f[j]) / (z[j] - f[j])
            elif z[j] > ub[j]:
                a = (ub[j] - f[j]) / (z[j] - f[j])
            if a < alpha:
                alpha = max(a, 0.0)
                blk = j
    return alpha, blk


@nb.njit(**_JIT)
def _stage1(T, tau, lb, ub, w, f, n, k, tol_r, A, V, beta, piv, b, z, r, c, lam, free, excl, strict):
    """Bounded least squares from the feasible f (in place).

    Returns 0 when |T f - tau| <= tol_r (attainable); 3 when attainable and f is the least
    sum(w f^2) on the final free set, which spans R^n (stage 2 starts there, with lam); 1 when not
    attainable; 2 when not and f is already the stage-2 answer (every thruster off the free set is
    strict, the free columns independent). The thrusters strictly inside their bounds start free.
    ``strict`` marks the thrusters whose multiplier g_j = t_j^T r is strictly non-zero: every
    least-squares solution has them on the same bound (all share r), so stage 2 keeps them there.
    """
    for j in range(k):
        free[j] = lb[j] < f[j] < ub[j]
        excl[j] = False
        strict[j] = False
    maxit = 10 * k + 10
    it = 0
    first = True
    independent = False  # the free columns of the last full step were linearly independent
    spanned = False  # the last full step went to the least-w-norm point of a free set spanning R^n
    while it < maxit:
        last = -1
        g_last = 0.0
        if not first:
            rn = _residual(T, tau, f, n, k, r)
            if rn <= tol_r:
                return 3 if spanned else 0
            bi = -1
            best = 0.0
            for j in range(k):  # most violated sign condition of g = T^T r among the fixed thrusters
                if free[j] or excl[j] or lb[j] >= ub[j]:
                    continue
                g, tn = _multiplier(T, r, j, n)
                if (g > MULT_RTOL * tn * rn and f[j] < ub[j]) or (g < -MULT_RTOL * tn * rn and f[j] > lb[j]):
                    if abs(g) / tn > best:
                        best = abs(g) / tn
                        bi = j
            if bi < 0:
                break  # every multiplier has the right sign: f is a least-squares solution
            free[bi] = True
            last = bi
            g_last = _multiplier(T, r, bi, n)[0]
        first = False
        while it < maxit:  # the free least-squares target, approached until no bound blocks
            it += 1
            _fixed_rhs(T, tau, f, free, n, k, c)
            nfree = 0
            for j in range(k):
                if free[j]:
                    nfree += 1
            # T_F of full row rank n (Cholesky route accepted): the target is the least sum(w z^2)
            # with T_F z = c; otherwise a basic least-squares solution (pivoted QR of T_F)
            mm = A.shape[0]
            spans = nfree >= n and _min_norm_chol(T, c, w, free, n, k, A, piv, b[:n], b[mm:mm + n],
                                                  beta[:n], z, lam)
            rank = n if spans else _ls_free(T, c, free, n, k, A, V, beta, piv, b, z)
            if last >= 0:
                if (z[last] - f[last]) * g_last <= 0.0:  # released but does not move inward: keep it
                    free[last] = False
                    excl[last] = True
                    independent = False
                    break
                last = -1
            alpha, blk = _ratio_test(f, z, free, lb, ub, k)
            if blk < 0:  # the target is feasible: take it, and check the multipliers again
                for j in range(k):
                    excl[j] = False
                    if free[j]:
                        f[j] = z[j]
                independent = rank == nfree
                spanned = spans
                break
            for j in range(k):  # step to the first bound on the way; who reaches a bound is fixed there
                if free[j]:
                    if j == blk:
                        f[j] = lb[j] if z[j] < lb[j] else ub[j]
                        free[j] = False
                        continue
                    f[j] += alpha * (z[j] - f[j])
                    if f[j] <= lb[j]:
                        f[j] = lb[j]
                        free[j] = False
                    elif f[j] >= ub[j]:
                        f[j] = ub[j]
                        free[j] = False
            if alpha > 0.0:
                for j in range(k):
                    excl[j] = False
    rn = _residual(T, tau, f, n, k, r)
    if rn <= tol_r:
        return 0
    unique = independent
    for j in range(k):
        if not free[j]:
            g, tn = _multiplier(T, r, j, n)
            strict[j] = abs(g) > STRICT_RTOL * tn * rn and (f[j] <= lb[j] or f[j] >= ub[j])
            if not strict[j] and lb[j] < ub[j]:
                unique = False
    return 2 if unique else 1


@nb.njit(**_JIT)
def _stage2(T, y, lb, ub, w, f, n, k, A, V, beta, piv, b, z, lam, c, free, excl, strict, f0, start):
    """Least sum(w f^2) with T f = y over the box, from the feasible f (in place); ``strict`` stay fixed.

    ``start``: 0, every movable thruster free; 1, the same, and the first target is the fast
    path's f0 (outside the box, so the first step blocks and needs no multiplier); 2, the free set
    as given (spanning R^n), f and lam its subproblem's solution (stage 1's outcome 3).
    """
    for j in range(k):
        if start != 2:
            free[j] = lb[j] < ub[j] and not strict[j]
        excl[j] = False
    scale = 0.0
    for j in range(k):
        scale = max(scale, w[j] * max(abs(lb[j]), abs(ub[j])))
    thr = MULT_RTOL * scale
    maxit = 10 * k + 10
    last = -1
    s_last = 0.0
    for it in range(maxit):
        if it == 0 and start == 1:
            for j in range(k):
                z[j] = f0[j]
        elif it == 0 and start == 2:
            for j in range(k):
                z[j] = f[j]
        else:
            _fixed_rhs(T, y, f, free, n, k, c)
            _min_norm(T, c, w, free, n, k, A, V, beta, piv, b, z, lam)
        if last >= 0:
            if (z[last] - f[last]) * s_last <= 0.0:  # released but does not move inward: keep it
                free[last] = False
                excl[last] = True
                last = -1
                continue
            last = -1
        alpha, blk = _ratio_test(f, z, free, lb, ub, k)
        if blk >= 0:  # step to the first bound on the way, which joins the working set
            for j in range(k):
                if free[j] and j != blk:
                    f[j] = min(max(f[j] + alpha * (z[j] - f[j]), lb[j]), ub[j])
            f[blk] = lb[blk] if z[blk] < lb[blk] else ub[blk]
            free[blk] = False
            if alpha > 0.0:
                for j in range(k):
                    excl[j] = False
            continue
        moved = False
        for j in range(k):
            if free[j]:
                if z[j] != f[j]:
                    moved = True
                f[j] = z[j]
        if moved:
            for j in range(k):
                excl[j] = False
        bi = -1
        best = thr
        for j in range(k):  # KKT: mu_j = w_j f_j - t_j^T lam >= 0 at f_min, <= 0 at f_max
            if free[j] or excl[j] or strict[j] or lb[j] >= ub[j]:
                continue
            mu = w[j] * f[j]
            for i in range(n):
                mu -= T[i, j] * lam[i]
            if f[j] <= lb[j]:
                mu = -mu
            if mu > best:
                best = mu
                bi = j
        if bi < 0:
            return
        free[bi] = True
        last = bi
        s_last = 1.0 if f[bi] <= lb[bi] else -1.0


@nb.njit(**_JIT)
def _attain_tol(T, tau, lb, ub, n, k):
    s = 0.0
    for j in range(k):
        tn = 0.0
        for i in range(n):
            tn += T[i, j] * T[i, j]
        s += math.sqrt(tn) * max(abs(lb[j]), abs(ub[j]))
    t2 = 0.0
    for i in range(n):
        t2 += tau[i] * tau[i]
    return ATTAIN_RTOL * (math.sqrt(t2) + s)


@nb.njit(**_JIT)
def allocate_qp(T, tau, f_min, f_max, w, f):
    """Exact allocation (two-stage active set) into ``f``; 0 if ``tau`` is attainable, else 1.

    Parameters
    ----------
    T : ndarray, shape (n, k)
        Thrust configuration matrix (C-contiguous float64); column j is thruster j's generalized force per newton.
    tau : ndarray, shape (n,)
        Commanded generalized force (N, N m).
    f_min, f_max : ndarray, shape (k,)
        Thrust bounds (N), ``f_min <= f_max``.
    w : ndarray, shape (k,)
        Positive weights of ``sum(w f^2)``.
    f : ndarray, shape (k,)
        Output: the thrusts (N).
    """
    n, k = T.shape
    A, V, beta, piv, b, z, f0, r, c, lam, y, free, excl, strict = _scratch(n, k)
    tol_r = _attain_tol(T, tau, f_min, f_max, n, k)
    # Fast path, and stage 1's start: the weighted minimum-norm f of T f = tau (all thrusters free).
    movable = True
    for j in range(k):
        free[j] = True
        movable = movable and f_min[j] < f_max[j]
    _min_norm(T, tau, w, free, n, k, A, V, beta, piv, b, z, lam)
    inside = True
    for j in range(k):
        if z[j] < f_min[j] or z[j] > f_max[j]:
            inside = False
        f0[j] = z[j]
        f[j] = min(max(z[j], f_min[j]), f_max[j])
    if inside and _residual(T, tau, f, n, k, r) <= tol_r:
        return 0
    outcome = _stage1(T, tau, f_min, f_max, w, f, n, k, tol_r, A, V, beta, piv, b, z, r, c, lam, free, excl, strict)
    if outcome == 2:
        return 1
    if outcome == 0 or outcome == 3:
        for i in range(n):
            y[i] = tau[i]
    else:
        for i in range(n):
            s = 0.0
            for j in range(k):
                s += T[i, j] * f[j]
            y[i] = s
    _stage2(T, y, f_min, f_max, w, f, n, k, A, V, beta, piv, b, z, lam, c, free, excl, strict,
            f0, 2 if outcome == 3 else (1 if outcome == 0 and movable and not inside else 0))
    return 0 if _residual(T, tau, f, n, k, r) <= tol_r else 1


@nb.njit(**_JIT)
def allocate_pinv(T, tau, f_min, f_max, w, f):
    """Clipped weighted pseudo-inverse allocation into ``f``; 0 if ``T f = tau`` after clipping, else 1.

    Parameters
    ----------
    T : ndarray, shape (n, k)
        Thrust configuration matrix (C-contiguous float64).
    tau : ndarray, shape (n,)
        Commanded generalized force (N, N m).
    f_min, f_max : ndarray, shape (k,)
        Thrust bounds (N).
    w : ndarray, shape (k,)
        Positive weights: ``f = clip(W^-1 T^T (T W^-1 T^T)^-1 tau)``, ``W = diag(w)``.
    f : ndarray, shape (k,)
        Output: the thrusts (N).
    """
    n, k = T.shape
    A, V, beta, piv, b, z, f0, r, c, lam, y, free, excl, strict = _scratch(n, k)
    for j in range(k):
        free[j] = True
    _min_norm(T, tau, w, free, n, k, A, V, beta, piv, b, z, lam)
    for j in range(k):
        f[j] = min(max(z[j], f_min[j]), f_max[j])
    return 0 if _residual(T, tau, f, n, k, r) <= _attain_tol(T, tau, f_min, f_max, n, k) else 1
