"""Per-run tracking metrics accumulated inside the compiled kernel (:mod:`quasivel.engine._kernel`).

The NumPy definitions, which these are tested against, are in :mod:`quasivel.sim.metrics`.
Layout of the metrics array ``mt`` (:func:`metrics_size` entries): the per-axis blocks of
:data:`AXIS_METRICS`, each ``n`` wide, then :data:`SCALAR_METRICS`, then the previous
sample's applied tau (``n``, working memory of the total variation).

These building blocks are called from the entry points of :mod:`quasivel.engine._kernel`; the
cache directory is keyed on this file too (:mod:`quasivel._cache`), so an edit recompiles them.
"""

from __future__ import annotations

import math

import llvmlite.binding as llvm
import numba as nb
import numpy as np

from . import compiling

#: Compiler flags of every compiled function of quasivel. Floating-point reassociation lets
#: LLVM interleave the short dot products; no assumption about nan/inf is made, so the
#: non-finite checks stay exact.
FLAGS = dict(nogil=True, error_model="numpy", fastmath={"reassoc", "contract"})
#: the small arithmetic pieces (a rotation, C(nu) nu, a thruster's step), inlined in numba's IR
#: into the block that uses them
inline = nb.njit(inline="always", **FLAGS)
#: the blocks (the plant's derivatives, the law, tables, allocation, sensors, metrics, the loop
#: itself): compiled once per signature, cached on disk, and called; one compile serves every entry
#: that calls them. The size n and the variant reach them as literal arguments, on which numba
#: specializes a called function as it does an inlined one (n is a constant in the machine code).
block = nb.njit(cache=True, **FLAGS)

#: LLVM's inlining threshold while the kernel is compiled (LLVM's own default at -O3 is 225-275).
#: numba's inliner copies the IR of an ``inline="always"`` function into its caller and then runs
#: its untyped passes (SSA reconstruction above all) over the whole; their cost grows faster than
#: the function, and the closed loop inlined into one function took 38 s of the 46 s of a first
#: ``quasivel run case3``. The blocks are therefore called, and LLVM inlines them into the loop
#: when it optimizes the entry's module (a called block's bitcode is linked into its callers). With
#: the default threshold they stayed calls and case3 ran 35 % slower; with this one the loop is one
#: function again, 4 % (case3) to 14 % (bluerov2_current) slower than numba's IR inlining made it,
#: for a third of the compile time (``benchmarks/run.py --only 9``, benchmarks/README.md). The option
#: is LLVM's, so it holds for everything numba compiles in the process, and LLVM keeps the first
#: value a process sets.
LLVM_INLINE_THRESHOLD = 5000
llvm.set_option("quasivel", f"-inline-threshold={LLVM_INLINE_THRESHOLD}")
compiling.install()  # a line on stderr while numba compiles, and the GC kept out of its way

#: Times (s) after which the maximum |error| is accumulated, as in metrics.AFTER_TIMES.
AFTER = (5.0, 10.0, 20.0, 30.0)
#: Length (s) of the closing window of ``rms_last_10s`` and ``max_abs_s_xi_last_10s``.
LAST = 10.0
#: Per-axis metric blocks, in order, each n wide. ``tau_variation`` is the chattering measure
#: ``sum_k |tau_k - tau_(k-1)| / T`` of the applied tau (N/s, N m/s); ``max_abs_s_xi_last_10s``
#: the largest ``|s_xi| = |Upsilon^-1 (nu~ + Lambda z)|`` over the last 10 s (has s_xi entered the
#: boundary layer?); ``max_abs_z`` the largest ``|z|`` of the run (is z bounded?).
AXIS_METRICS = ("iae", "ise", "itae", "max_abs_error_after_5s", "max_abs_error_after_10s",
                "max_abs_error_after_20s", "max_abs_error_after_30s", "rms_last_10s", "max_abs_tau",
                "saturated_fraction", "final_error", "tau_variation", "max_abs_s_xi_last_10s", "max_abs_z")
#: Scalars after the per-axis blocks.
SCALAR_METRICS = ("final_lyapunov", "max_lyapunov", "samples")

_NA = len(AXIS_METRICS)


def metrics_size(n: int) -> int:
    """Length of ``mt``: the named metrics and the previous tau (n).

    Parameters
    ----------
    n : int
        Degrees of freedom.
    """
    return _NA * n + len(SCALAR_METRICS) + n


@block
def accumulate(mt, t, t_end, dt, x, T, row, tau_cmd, tau_sat, tau, L, s_xi, first, n):
    """Add the sample at time t to the metrics ``mt``; the trapezoid weights come from ``first``/end.

    ``tau_cmd`` is the law's command, ``tau_sat`` its value clipped to ``+-tau_max`` (an axis is
    saturated when the two differ: a thruster's lag or an unattainable allocation is not clipping),
    ``tau`` the applied force (``T f`` with thrusters). ``s_xi`` (n) is the law's sliding variable
    at this sample.
    """
    wgt = 0.5 * dt if (first or t >= t_end - 0.25 * dt) else dt
    s = _NA * n
    last = t >= t_end - LAST - 1e-12
    for i in range(n):
        e = T[row, i] - x[n + i]
        ae = abs(e)
        mt[i] += wgt * ae
        mt[n + i] += wgt * e * e
        mt[2 * n + i] += wgt * t * ae
        for k in range(4):
            if t >= AFTER[k] - 1e-12 and ae > mt[(3 + k) * n + i]:
                mt[(3 + k) * n + i] = ae
        if last:
            mt[7 * n + i] += e * e
        at = abs(tau[i])
        if at > mt[8 * n + i]:
            mt[8 * n + i] = at
        if abs(tau_cmd[i] - tau_sat[i]) > 1e-12 * (1.0 + abs(tau_cmd[i])):
            mt[9 * n + i] += 1.0
        mt[10 * n + i] = e
        if not first:
            mt[11 * n + i] += abs(tau[i] - mt[s + 3 + i])
        mt[s + 3 + i] = tau[i]
        if last and abs(s_xi[i]) > mt[12 * n + i]:
            mt[12 * n + i] = abs(s_xi[i])
        az = abs(x[2 * n + i])
        if az > mt[13 * n + i]:
            mt[13 * n + i] = az
    mt[s] = L
    if L > mt[s + 1]:
        mt[s + 1] = L
    mt[s + 2] += 1.0


@block
def finish_metrics(mt, t_end, dt, n_steps, n):
    """Turn sums into the reported values (RMS, fractions, variation per second)."""
    s = _NA * n
    n_samples = mt[s + 2]
    n_last = 0.0
    t0 = t_end - n_steps * dt  # sample i is at t0 + i dt, as in accumulate (not i dt: t0 may be != 0)
    for i in range(n_steps + 1):
        if t0 + i * dt >= t_end - LAST - 1e-12:
            n_last += 1.0
    for i in range(n):
        mt[7 * n + i] = math.sqrt(mt[7 * n + i] / n_last) if n_last > 0 else 0.0
        mt[9 * n + i] = mt[9 * n + i] / n_samples
        mt[11 * n + i] = mt[11 * n + i] / (n_steps * dt) if n_steps > 0 else 0.0
        for k in range(4):
            if AFTER[k] > t_end + 1e-12:
                mt[(3 + k) * n + i] = np.nan
