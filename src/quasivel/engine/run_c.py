"""The single run in C: ``qv_run.c``, built by the C compiler once per cache directory, called through ctypes.

A first ``quasivel run`` used to wait 17-27 s while numba compiled the closed loop for this
machine (``benchmarks/README.md``). ``qv_run.c`` is the C transcription of the numba single-run
entry (``quasivel.engine.entries.RUN``), every variant and feature a branch taken at run time,
so that one build (about a second with gcc) serves every scenario; the thrust allocation in it is
``qv_alloc.c``'s (:mod:`quasivel.model.allocation_c`). The batch and the vectorized engine stay in
numba. ``tests/test_run_c.py`` holds every shipped scenario and each feature, variant and stopping
rule to the numba entry.

The call's one argument is the structure :data:`ARGS` (name and type of each field, in order),
from which both the C ``typedef struct qv_run_args`` prepended to the C text and the ctypes
structure are written; the law's offsets and a log row's columns come from
:mod:`quasivel.engine.layout`. :func:`entry` gives a callable with the numba entry's signature.

Which engine a single run uses (:func:`engine`): ``"c"`` when a C compiler is found
(:func:`quasivel._cache.c_compiler`), else ``"numba"``; ``QUASIVEL_RUN_ENGINE=numba`` (or ``c``)
chooses. The two agree to rounding (``tests/test_run_c.py``: 1e-9 of each signal's scale over
every shipped scenario), not to the bit: numba reassociates sums, the C keeps the written order.
"""

from __future__ import annotations

import ctypes
import os
import sys
import threading
from pathlib import Path

import numpy as np

from .. import _cache, _cbuild
from ..errors import ConfigError, QuasivelError
from ..model import allocation_c

__all__ = ["ARGS", "ENGINES", "ENGINE_ENV", "SOURCE", "c_text", "engine", "entry", "library", "prebuild"]

#: The C text of the run.
SOURCE = Path(__file__).with_name("qv_run.c")
#: The engines a single run may use, and the variable that chooses (default: ``c`` where a compiler is found).
ENGINES = ("c", "numba")
ENGINE_ENV = "QUASIVEL_RUN_ENGINE"
#: The compiler's options: C99, no contraction of a * b + c, no assumption about nan or inf.
CFLAGS = ("-std=c99", "-O2", "-ffp-contract=off", "-fPIC", "-shared")

#: The fields of ``qv_run_args``, in order: ``i`` a 64-bit integer, ``f`` a double, ``p`` a pointer to
#: doubles, ``l`` a pointer to 64-bit integers.
ARGS = (
    ("variant", "i"), ("n", "i"), ("ne", "i"), ("k", "i"), ("n_steps", "i"), ("hold", "i"), ("log_every", "i"),
    ("log_width", "i"), ("t0", "f"), ("dt", "f"), ("x", "p"),
    # the plant (quasivel.engine.entries.Plant)
    ("M", "p"), ("Minv", "p"), ("M_RB", "p"), ("M_A", "p"), ("D_lin", "p"), ("D_quad", "p"), ("d_terms", "p"),
    ("n_d_terms", "i"), ("restoring", "p"),
    # the law: the packed array, its offsets (layout.law_offsets), LawX
    ("c", "p"), ("law_offsets", "l"), ("lx_M_A", "p"), ("lx_d_terms", "p"), ("n_lx_d_terms", "i"),
    # the current (Env), the thrusters (Act), the sensors (Sens), the flags
    ("env_times", "p"), ("env_values", "p"), ("n_env_times", "i"),
    ("T", "p"), ("f_min", "p"), ("f_max", "p"), ("weights", "p"), ("alpha", "p"), ("rate", "p"), ("method", "i"),
    ("noise", "p"), ("n_noise", "i"), ("delay", "i"), ("discrete", "i"), ("feedforward", "i"),
    # the reference (RefArrays)
    ("ref_offset", "p"), ("ref_terms", "p"), ("n_ref_terms", "i"), ("ref_times", "p"), ("ref_values", "p"),
    ("n_ref_times", "i"), ("pose", "p"), ("n_pose", "i"), ("K_p", "p"),
    # the log (layout.log_fields: nu_d, tau_cmd, tau, lyapunov, thrust, thrust_cmd), the stopping rule
    ("log_t", "p"), ("log", "p"), ("log_offsets", "l"), ("lim", "p"), ("info", "p"),
)
_C_TYPES = {"i": "long long", "f": "double", "p": "double *", "l": "long long *"}
_CTYPES = {"i": ctypes.c_longlong, "f": ctypes.c_double, "p": ctypes.POINTER(ctypes.c_double),
           "l": ctypes.POINTER(ctypes.c_longlong)}


class _Args(ctypes.Structure):
    _fields_ = [(name, _CTYPES[kind]) for name, kind in ARGS]


def c_text() -> str:
    """The whole translation unit: the allocation's engine build, ``typedef struct qv_run_args``, ``qv_run.c``."""
    struct = "\n".join(f"    {_C_TYPES[kind]} {name};" for name, kind in ARGS)
    return (allocation_c.engine_source() + "\n/* the argument of qv_run, from quasivel.engine.run_c.ARGS */\n"
            f"typedef struct {{\n{struct}\n}} qv_run_args;\n\n" + SOURCE.read_text())


def engine(chosen: str | None = None) -> str:
    """The engine of a single run: ``chosen``, else ``$QUASIVEL_RUN_ENGINE``, else ``"c"`` where a C compiler is
    found, else ``"numba"``.

    Parameters
    ----------
    chosen : {"c", "numba"}, optional
        The caller's choice (``simulate_closed_loop(engine=...)``).

    Raises
    ------
    ConfigError
        The choice is not one of :data:`ENGINES`, or is ``c`` with no C compiler; the error names the
        keyword ``engine`` or the variable.
    """
    where = {"key": "engine"} if chosen is not None else {"source": ENGINE_ENV}
    chosen = (os.environ.get(ENGINE_ENV, "") if chosen is None else str(chosen)).strip().lower()
    if chosen and chosen not in ENGINES:
        raise ConfigError(f"must be one of {', '.join(ENGINES)}, got {chosen!r}", **where)
    cc = _cache.c_compiler()
    if chosen == "numba" or (not chosen and cc is None):
        return "numba"
    if cc is None:
        raise ConfigError("is c, but no C compiler was found: install gcc or set CC", **where)
    return "c"


_LOCK = threading.Lock()
_LOADED: dict[str, ctypes.CDLL] = {}
_background: list[threading.Thread] = []


def _load(cc: str, quiet: bool = False) -> ctypes.CDLL:
    """The library built by ``cc``, built (if this cache directory has none) and loaded once per process."""
    with _LOCK:
        if cc not in _LOADED:
            path = _cbuild.build(c_text(), "qv_run", cc, CFLAGS, "the single-run engine",
                                 f"set {ENGINE_ENV}=numba to run the numba engine", quiet=quiet)
            lib = ctypes.CDLL(str(path))
            lib.qv_run.restype = ctypes.c_longlong
            lib.qv_run.argtypes = [ctypes.POINTER(_Args), ctypes.POINTER(ctypes.c_longlong),
                                   ctypes.POINTER(ctypes.c_longlong)]
            _LOADED[cc] = lib
        return _LOADED[cc]


def library() -> ctypes.CDLL:
    """The built run, loaded (built first if this cache directory has no build of this text).

    Raises
    ------
    QuasivelError
        No C compiler, or it failed.
    """
    cc = _cache.c_compiler()
    if cc is None:
        raise QuasivelError(f"no C compiler for the single-run engine: install gcc or set CC, or set {ENGINE_ENV}=numba")
    for t in _background:  # a build started by prebuild: wait for it, and say so if it takes a while
        t.join(_cbuild.NOTICE_AFTER)
        if t.is_alive():
            if os.environ.get(_cbuild.NOTICE_ENV, "").strip() != "0":
                print(f"quasivel: building the single-run engine for this machine with {cc} (once) ...",
                      file=sys.stderr, flush=True)
            t.join()
    return _load(cc)


def _build_quietly(cc: str) -> None:
    try:
        if allocation_c.ENABLED:  # the numba engine's allocation, which importing the engine builds
            allocation_c.library(quiet=True)
        _load(cc, True)
    except Exception:  # noqa: BLE001 - library() builds again in the foreground and reports the error
        pass


def prebuild() -> None:
    """Start building the C run in a background thread, quietly, where this process will run one.

    A command that is about to run a closed loop (``quasivel run``, ``compare``, ``paper``) calls
    this first, so that the C compiler works on one core while Python imports the rest (half of a
    first ``quasivel run``'s two seconds of imports); :func:`library` then waits for it. Nothing
    happens on the numba engine, or where the build is loaded already. A failed build is reported
    by :func:`library`, which tries again in the foreground.
    """
    try:
        if engine() != "c" or _background:
            return
    except ConfigError:
        return  # the run reports a bad QUASIVEL_RUN_ENGINE itself
    t = threading.Thread(target=_build_quietly, args=(_cache.c_compiler(),), name="quasivel-prebuild")
    _background.append(t)
    t.start()


def _f64(a) -> np.ndarray:
    out = np.ascontiguousarray(a, dtype=np.float64)
    return out if out.size else np.zeros(1)  # a valid pointer for an empty table (its count is 0)


def entry(v: int):
    """The C run of variant ``v`` with the numba entry's signature (``quasivel.engine.entries.RUN``).

    ``entry(v)(x, t0, dt, n_steps, hold, log_every, p, c, lx, env, act, sens, flags, ref, log_t, log, mt,
    use_metrics, lim, info) -> (status, steps_done, rows_written)``, ``x``, ``log_t``, ``log`` and
    ``info`` written in place. The metrics (``use_metrics``) are the batch's and are refused here.

    Parameters
    ----------
    v : int
        The variant (``quasivel.engine.entries.variant``).
    """
    from . import layout  # (imports the numba engine, which builds its allocation: not at this module's import)
    from ._kernel_plant import H3, V3, eta_length

    n = 3 if v in (H3, V3) else 6
    ne = eta_length(v)

    def run(x, t0, dt, n_steps, hold, log_every, p, c, lx, env, act, sens, flags, ref, log_t, log, mt, use_metrics,
            lim, info):
        if use_metrics:
            raise ValueError("the C run has no per-run metrics: they are the batch's (quasivel.engine.entries.BATCH)")
        for name, a in (("x", x), ("log_t", log_t), ("log", log), ("info", info)):
            if not (isinstance(a, np.ndarray) and a.dtype == np.float64 and a.flags.c_contiguous and a.flags.writeable):
                raise ValueError(f"{name} must be a writable C-contiguous float64 array")
        k = act.T.shape[1]
        width = layout.log_width(n, ne, k)
        if log_every > 0 and (log.ndim != 2 or log.shape[1] != width
                              or log.shape[0] < layout.n_log_samples(n_steps, log_every) or log_t.size < log.shape[0]):
            raise ValueError(f"log must have {layout.n_log_samples(n_steps, log_every)} rows of {width}")
        if x.size != ne + 2 * n or act.T.shape[1] > allocation_c.K_MAX:
            raise ValueError(f"x must have {ne + 2 * n} entries and at most {allocation_c.K_MAX} thrusters")
        col = layout.log_fields(n, ne, k)
        keep = []  # every array the structure points to, alive until the call returns

        def ptr(a):
            a = _f64(a)
            keep.append(a)
            return a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))

        def lptr(values):
            a = np.ascontiguousarray(values, dtype=np.int64)
            keep.append(a)
            return a.ctypes.data_as(ctypes.POINTER(ctypes.c_longlong))

        noise = np.asarray(sens.noise)
        if noise.shape[0] and noise.shape[0] <= (n_steps // hold):
            raise ValueError(f"the sensors' table has {noise.shape[0]} rows, the run {n_steps // hold + 1} ticks")
        if np.shape(ref.pose)[0] and np.shape(ref.pose)[0] <= n_steps // hold:
            raise ValueError(f"the pose table has {np.shape(ref.pose)[0]} rows, the run {n_steps // hold + 1} ticks")
        args = _Args(
            variant=v, n=n, ne=ne, k=k, n_steps=int(n_steps), hold=int(hold), log_every=int(log_every),
            log_width=width, t0=float(t0), dt=float(dt), x=ptr(x),
            M=ptr(p.M), Minv=ptr(p.Minv), M_RB=ptr(p.M_RB), M_A=ptr(p.M_A), D_lin=ptr(p.D_lin), D_quad=ptr(p.D_quad),
            d_terms=ptr(p.d_terms), n_d_terms=np.shape(p.d_terms)[0], restoring=ptr(p.restoring),
            c=ptr(c), law_offsets=lptr(layout.law_offsets(n)), lx_M_A=ptr(lx.M_A), lx_d_terms=ptr(lx.d_terms),
            n_lx_d_terms=np.shape(lx.d_terms)[0],
            env_times=ptr(env.times), env_values=ptr(env.values), n_env_times=np.shape(env.times)[0],
            T=ptr(act.T), f_min=ptr(act.f_min), f_max=ptr(act.f_max), weights=ptr(act.weights), alpha=ptr(act.alpha),
            rate=ptr(act.rate), method=int(act.method),
            noise=ptr(noise), n_noise=noise.shape[0], delay=int(sens.delay), discrete=int(flags[0] != 0),
            feedforward=int(flags[1] != 0),
            ref_offset=ptr(ref.offset), ref_terms=ptr(ref.terms), n_ref_terms=np.shape(ref.terms)[0],
            ref_times=ptr(ref.times), ref_values=ptr(ref.values), n_ref_times=np.shape(ref.times)[0],
            pose=ptr(ref.pose), n_pose=np.shape(ref.pose)[0], K_p=ptr(ref.K_p),
            log_t=ptr(log_t), log=ptr(log),
            log_offsets=lptr([col[f].start for f in ("nu_d", "tau_cmd", "tau", "lyapunov", "thrust", "thrust_cmd")]),
            lim=ptr(lim), info=ptr(info),
        )
        steps, rows = ctypes.c_longlong(0), ctypes.c_longlong(0)
        status = library().qv_run(ctypes.byref(args), ctypes.byref(steps), ctypes.byref(rows))
        if status < 0:
            raise MemoryError("the C run could not allocate its tables")
        return int(status), int(steps.value), int(rows.value)

    run.__name__ = run.__qualname__ = f"qv_run_{v}"
    return run
