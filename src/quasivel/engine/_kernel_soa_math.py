"""Building blocks of the structure-of-arrays batch kernel (:mod:`quasivel.engine._kernel_soa`): the block width and sin/cos.

The block width :data:`W` is the number of runs advanced together, one per vector lane: the
doubles of the host's widest vector register (LLVM's host features: 8 with AVX-512, 4 with AVX2,
2 with SSE2), times :data:`UNROLL` so that two independent vector chains hide the FMA latency.

numba vectorizes ``math.sin``/``math.cos`` only through Intel SVML, which needs an SVML-patched
LLVM (``numba -s``: "llvmlite Using SVML Patched LLVM"); the llvmlite wheels of numba >= 0.61 are
not patched, so installing ``intel-cmplr-lib-rt`` does not switch it on. :func:`sincos` is
therefore written out in arithmetic that LLVM vectorizes: the Cody-Waite reduction by pi/2 in
three 33-bit parts and the minimax polynomials of fdlibm's ``__kernel_sin``/``__kernel_cos``
(Sun Microsystems, 1993), within 2 ulp of the C library for ``|x| <= REDUCE_MAX`` (tested); larger
arguments (and NaN) are left to the caller's scalar fix-up (:func:`needs_libm`).
"""

from __future__ import annotations

import numba as nb
import numpy as np

from ._kernel_metrics import inline

#: Flags of the SoA kernel: contraction into FMA only. Reassociation buys nothing here (the vector
#: loops run across runs, not along a reduction) and would let LLVM rewrite the Cody-Waite reduction.
SOA_FLAGS = dict(nogil=True, error_model="numpy", fastmath={"contract"})
#: The SoA kernel's blocks (the plant's derivatives, the law, the metrics, the current, the
#: allocation, the sensors): each compiled once, with these flags, cached, and called from the
#: group's advance with the group's flat array and offsets, for LLVM to inline back into it
#: (``_kernel_metrics.LLVM_INLINE_THRESHOLD``: 1,000 bluerov2_current runs took 1.67 s so, 1.63 s
#: with the blocks inlined in numba's IR). Inlined in numba's IR, their untyped passes had run over
#: the whole closed loop at once (105.6 s for the features entry in ``quasivel warmup``).
soa_block = nb.njit(cache=True, **SOA_FLAGS)


def _host_vector_doubles() -> int:
    """Doubles per vector register of the host CPU, from LLVM's host features (1 if unknown)."""
    try:
        import llvmlite.binding as llvm

        feats = llvm.get_host_cpu_features()
    except Exception:  # pragma: no cover - llvmlite without host introspection
        return 2
    if feats.get("avx512f", False):
        return 8
    if feats.get("avx", False):
        return 4
    return 2


#: Vector registers per block: two independent chains per operation.
UNROLL = 2
#: Doubles per vector register of this machine.
LANES = _host_vector_doubles()
#: Runs per block (the lane index is innermost in every array of the kernel).
W = LANES * UNROLL

#: Largest |x| reduced by :func:`sincos` (q * PIO2_1 stays exact for |q| < 2^20).
REDUCE_MAX = 1.0e5

# pi/2 in three 33-bit parts and 2/pi (fdlibm e_rem_pio2.c)
_INVPIO2 = 6.36619772367581382433e-01
_PIO2_1 = 1.57079632673412561417e+00
_PIO2_2 = 6.07710050630396597660e-11
_PIO2_3 = 2.02226624871116645580e-21
# fdlibm k_sin.c, k_cos.c: minimax on [-pi/4, pi/4]
_S1, _S2, _S3 = -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04
_S4, _S5, _S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10
_C1, _C2, _C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05
_C4, _C5, _C6 = -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11


@inline
def ix(k):
    """The index ``k`` (>= 0) as unsigned: numba then emits no negative-index wraparound, whose select
    hides from LLVM that consecutive lanes are consecutive in memory (and stops it vectorizing)."""
    return np.uint64(k)


@inline
def needs_libm(x):
    """Whether :func:`sincos` does not cover ``x`` (``|x| > REDUCE_MAX`` or NaN)."""
    return not abs(x) <= REDUCE_MAX


@inline
def sincos(x):
    """``(sin x, cos x)`` for ``|x| <= REDUCE_MAX``, branch-free (selects only), within 2 ulp of libm.

    ``x = q pi/2 + r``, ``|r| <= pi/4``; the quadrant ``q mod 4`` picks ``(+-sin r, +-cos r)``.
    Outside the range the result is meaningless (the argument is clamped to 0): callers test
    :func:`needs_libm` and recompute those lanes with ``math.sin``/``math.cos``.
    """
    xr = x if abs(x) <= REDUCE_MAX else 0.0
    q = np.floor(xr * _INVPIO2 + 0.5)
    r = ((xr - q * _PIO2_1) - q * _PIO2_2) - q * _PIO2_3
    z = r * r
    s = r + (z * r) * (_S1 + z * (_S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * _S6)))))
    hz = 0.5 * z
    one_m = 1.0 - hz
    c = one_m + (((1.0 - one_m) - hz) + (z * z) * (_C1 + z * (_C2 + z * (_C3 + z * (_C4 + z * (_C5 + z * _C6))))))
    k = q - 4.0 * np.floor(0.25 * q)  # 0, 1, 2, 3
    odd = k == 1.0 or k == 3.0
    so = c if odd else s
    co = s if odd else c
    so = -so if k >= 2.0 else so
    co = -co if (k == 1.0 or k == 2.0) else co
    return so, co
