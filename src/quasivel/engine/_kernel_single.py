"""Single evaluations of the compiled blocks (for tests and the NumPy oracles) and the real-time law.

Part of :mod:`quasivel.engine._kernel`'s interface (re-exported there): :func:`derivatives`,
:func:`law`, :func:`law_v`, :func:`reference_table` and
:func:`law_rt`, which :class:`quasivel.control.RealTimeLaw` locks to one signature.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from ..model.kinematics import PITCH_SINGULARITY_MARGIN
from ._kernel_blocks import reference_row
from ._kernel_law import LawX, law_n
from ._kernel_metrics import FLAGS, inline
from ._kernel_plant import E6, H3, Q6, V3, derivatives_v
from ._kernel_state import new_work

jit = nb.njit(cache=True, **FLAGS)


@jit
def reference_table(ts, ref, n):
    """nu_d and its derivative at the times ``ts``: two arrays of shape (len(ts), n)."""
    out = np.empty((ts.shape[0], 2 * n))
    for k in range(ts.shape[0]):
        reference_row(ts[k], ref.offset, ref.terms, ref.times, ref.values, out, k, n)
    return out[:, :n].copy(), out[:, n:].copy()


@inline
def _law_any(x, nu_d, nu_d_dot, c, lx, tau_cmd, tau, cs, h, vert):
    n = tau.shape[0]
    T = np.empty((1, 2 * n))
    for i in range(n):
        T[0, i] = nu_d[i]
        T[0, n + i] = nu_d_dot[i]
    w, a, e = np.empty(3 * n), np.empty(n), np.empty(n)
    if n == 6:
        return law_n(x, T, 0, c, lx, False, e, tau_cmd, tau, w, a, e, cs, h, E6, 6)
    if vert:
        return law_n(x, T, 0, c, lx, False, e, tau_cmd, tau, w, a, e, cs, h, V3, 3)
    return law_n(x, T, 0, c, lx, False, e, tau_cmd, tau, w, a, e, cs, h, H3, 3)


@jit
def law_v(x, nu_d, nu_d_dot, c, lx, tau_cmd, tau, cs, h, vert):
    """One evaluation of the law with its extras ``lx`` (any n; ``vert``: the vertical plane); returns L."""
    return _law_any(x, nu_d, nu_d_dot, c, lx, tau_cmd, tau, cs, h, vert)


@jit
def law(x, nu_d, nu_d_dot, c, tau_cmd, tau, cs, h):
    """One evaluation of the law (any n, no extra damping terms), controller state ``cs`` updated; returns L."""
    n = tau.shape[0]
    lx = LawX(np.zeros(n * n), np.zeros((0, 5)))
    return _law_any(x, nu_d, nu_d_dot, c, lx, tau_cmd, tau, cs, h, False)


@inline
def _derivatives_any(x, tau, nu_d, p, dx, cos_min, vert, quat):
    n = tau.shape[0]
    T = np.zeros((1, 2 * n))
    for i in range(n):
        T[0, i] = nu_d[i]
    CT = np.zeros((1, 6))
    cs = np.ones(n)
    if n == 6:
        if quat:
            wk = new_work(6, 7)
            return derivatives_v(x, tau, T, 0, CT, False, p, dx, 0, wk, cs, cos_min, False, Q6, 6, 7)
        wk = new_work(6, 6)
        return derivatives_v(x, tau, T, 0, CT, False, p, dx, 0, wk, cs, cos_min, False, E6, 6, 6)
    wk = new_work(3, 3)
    if vert:
        return derivatives_v(x, tau, T, 0, CT, False, p, dx, 0, wk, cs, cos_min, False, V3, 3, 3)
    return derivatives_v(x, tau, T, 0, CT, False, p, dx, 0, wk, cs, cos_min, False, H3, 3, 3)


@jit
def derivatives(x, tau, nu_d, p, dx, cos_min=PITCH_SINGULARITY_MARGIN, vert=False, quat=False):
    """The closed-loop right-hand side in still water for a given nu_d (any n; ``vert``: the vertical plane;
    ``quat``: quaternion state); returns the status (SINGULAR inside ``cos_min``)."""
    return _derivatives_any(x, tau, nu_d, p, dx, cos_min, vert, quat)


# ----------------------------------------------------------------------------- real-time law
@jit
def law_rt(x, nu_d, nu_d_dot, c, M_A, d_terms, vert, buf, h, out):
    """The law for a real control loop, inputs checked: no allocation; returns a code.

    :class:`quasivel.control.RealTimeLaw` compiles it for one signature (1-D C-contiguous
    float64 arrays, ``h`` a float) and locks it there, so that any other argument type raises
    ``TypeError`` at the call instead of compiling a new version inside the loop (lazily, so
    that importing the package does not load it). ``buf`` (11n + 2) holds scratch, output and state:
    ``[T (2n), w (3n), a (n), tau_cmd (n), tau (n), cs (2n + 1), L, e (n)]``; tau is also written to
    ``out`` (n), after every input has been read (``out`` may alias an input).

    Returns 0; or ``-(k + 1)`` if argument k of ``(x, nu_d, nu_d_dot, out)`` does not have
    its length ``(3n, n, n, n)``; or ``k + 1`` if argument k of ``(x, nu_d, nu_d_dot)`` holds a
    non-finite number. On a non-zero code nothing is computed and ``buf`` is unchanged.
    """
    n = (buf.shape[0] - 2) // 11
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
    e = buf[10 * n + 2 : 11 * n + 2]
    lx = LawX(M_A, d_terms)
    if n == 6:
        buf[10 * n + 1] = law_n(x, T, 0, c, lx, False, a, tau_cmd, tau, w, a, e, cs, h, E6, 6)
    elif vert != 0:
        buf[10 * n + 1] = law_n(x, T, 0, c, lx, False, a, tau_cmd, tau, w, a, e, cs, h, V3, 3)
    else:
        buf[10 * n + 1] = law_n(x, T, 0, c, lx, False, a, tau_cmd, tau, w, a, e, cs, h, H3, 3)
    for i in range(n):
        out[i] = tau[i]
    return 0
