"""Thrust allocation, the engine's build: ``qv_alloc.c`` compiled by the C compiler, called by name.

The compiled engine allocates with the C transcription of :mod:`.allocation_kernel`
(``qv_alloc.c`` next to this module, the file the generated C law carries too,
:mod:`quasivel.codegen.c_alloc`): :func:`library` builds it once per cache directory with the C
compiler into a shared library (half a second), and loads it into the process, where numba's
JIT resolves the symbol :data:`SYMBOL`; the kernel calls it through :data:`allocate_c` (a
``numba.types.ExternalFunction``: a call by name, so the kernel's cached machine code stays valid
in every process that has loaded the library).

Why: compiled by numba, the allocation's seventeen functions took 23-30 s of a first
``quasivel run bluerov2_current``, and every level of the loop above them re-optimized their code,
46 s in all (``benchmarks/README.md``, "The allocation in C"). Here numba compiles one call.

The shape of the call, ``quasivel_allocate(n, k, T, f_min, f_max, w, method, tau, f) -> int``:
``T`` (n x k, row-major), ``f_min``, ``f_max``, ``w`` (k) and ``tau`` (n) are read, ``f`` (k)
written; ``method`` 0 is the exact two-stage QP (``allocate_qp``), 1 the clipped pseudo-inverse
(``allocate_pinv``); the return value is theirs (0: ``T f = tau``). Every array C-contiguous
float64; at most :data:`K_MAX` thrusters (the scratch lives on the caller's stack). The
arguments live in thread-local variables during the call: the batch's threads may call at once.

Without a C compiler, or with ``QUASIVEL_C_ALLOCATION=0`` (:func:`quasivel._cache.c_allocation`),
:data:`ENABLED` is False and the engine compiles the numba form: the same operations in the same
order, the same thrusts to the bit (``tests/test_allocation_c.py``).
"""

from __future__ import annotations

import threading
from pathlib import Path

from .. import _cache, _cbuild
from ..errors import QuasivelError
from .allocation import ATTAIN_RTOL, MULT_RTOL, STRICT_RTOL
from .allocation_kernel import CHOL_RESIDUAL, CHOL_RTOL, RANK_RTOL

__all__ = ["ENABLED", "K_MAX", "SOURCE", "SYMBOL", "allocate_c", "engine_source", "library", "tolerance_defines"]

#: The C text of the allocation, shared with the generated law.
SOURCE = Path(__file__).with_name("qv_alloc.c")
#: The entry point of the engine's build.
SYMBOL = "quasivel_allocate"
#: The most thrusters the engine allocates to (``QV_MM``, the scratch's size).
K_MAX = 32
#: The compiler's options: C99, position-independent, no contraction of a * b + c (the numba form's operations).
CFLAGS = ("-std=c99", "-O2", "-ffp-contract=off", "-fPIC", "-shared")

_WRAPPER = """\
/* The compiled engine's thrust allocation (quasivel.model.allocation_c): qv_alloc.c with the
 * configuration given at each call, held in thread-local variables while it runs. */
#include <math.h>
#define QV_MM {k_max}
#define QV_NS QV_MM
#define QV_KS QV_MM
static __thread int qv_n_, qv_k_, qv_alloc_method;
static __thread const double *qv_T, *qv_f_min, *qv_f_max, *qv_w;
#define QV_N qv_n_
#define QV_K qv_k_
#define QV_TM(i, j) qv_T[(i) * QV_K + (j)]
{tolerances}
"""

_ENTRY = """
long long quasivel_allocate(long long n, long long k, const double *T, const double *f_min, const double *f_max,
                            const double *w, long long method, const double *tau, double *f)
{
    qv_n_ = (int)n;
    qv_k_ = (int)k;
    qv_alloc_method = (int)method;
    qv_T = T;
    qv_f_min = f_min;
    qv_f_max = f_max;
    qv_w = w;
    return qv_allocate(tau, f);
}
"""


def tolerance_defines() -> str:
    """The ``#define QV_*_RTOL`` lines ``qv_alloc.c`` reads: the numba form's tolerances, exact (``repr``).

    Both builds use them: the engine's (:func:`engine_source`) and the generated law's
    (:mod:`quasivel.codegen.c_alloc`).
    """
    return "\n".join(f"#define {name} {value!r}" for name, value in (
        ("QV_ATTAIN_RTOL", ATTAIN_RTOL), ("QV_MULT_RTOL", MULT_RTOL), ("QV_STRICT_RTOL", STRICT_RTOL),
        ("QV_RANK_RTOL", RANK_RTOL), ("QV_CHOL_RTOL", CHOL_RTOL), ("QV_CHOL_RESIDUAL", CHOL_RESIDUAL)))


def engine_source() -> str:
    """The C text of the engine's build: the wrapper, the tolerances of the numba form, ``qv_alloc.c``, the entry."""
    return _WRAPPER.format(k_max=K_MAX, tolerances=tolerance_defines()) + SOURCE.read_text() + _ENTRY


_LOCK = threading.Lock()
_LOADED: dict[str, Path] = {}


def library(cc: str | None = None, quiet: bool = False) -> Path:
    """Build the engine's allocation (if this cache directory has no build of this source yet) and load it.

    Parameters
    ----------
    cc : str, optional
        The C compiler (default :func:`quasivel._cache.c_allocation`).
    quiet : bool
        Build without a line on stderr (in the background).

    Returns
    -------
    pathlib.Path
        The shared library, ``<cache>/qv_alloc-<hash of the source>.so``.

    Raises
    ------
    QuasivelError
        No compiler, or it failed: the message gives its first line and ``QUASIVEL_C_ALLOCATION=0``.
    """
    import llvmlite.binding as llvm

    cc = cc or _cache.c_allocation()
    if not cc:
        raise QuasivelError("no C compiler for the thrust allocation: install gcc or set CC, "
                            f"or set {_cache.C_ALLOCATION_ENV}=0")
    with _LOCK:  # one build at a time in a process (a background build may be on, quasivel.engine.run_c)
        if cc not in _LOADED:
            out = _cbuild.build(engine_source(), "qv_alloc", cc, CFLAGS, "the thrust allocation",
                                f"set {_cache.C_ALLOCATION_ENV}=0 to compile its numba form", quiet=quiet)
            llvm.load_library_permanently(str(out))
            _LOADED[cc] = out
        return _LOADED[cc]


def _declare():
    from numba import types

    p = types.CPointer(types.float64)
    return types.ExternalFunction(SYMBOL, types.int64(types.int64, types.int64, p, p, p, p, types.int64, p, p))


#: Whether the engine allocates with this build (else with the numba form); the engine calls
#: :func:`library` when it is imported.
ENABLED = _cache.c_allocation() is not None
#: ``allocate_c(n, k, T, f_min, f_max, w, method, tau, f)``, for compiled code (arrays as ``a.ctypes``).
allocate_c = _declare()
