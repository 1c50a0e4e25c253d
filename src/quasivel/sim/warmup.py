"""Compile every entry point of the compiled engine ahead of use, in parallel worker processes.

Numba compiles an entry on its first call and keeps it in the on-disk cache
(:mod:`quasivel._cache`); a user's first ``quasivel run`` then pays for it. :func:`warmup`
compiles (or loads) each entry of :data:`ENTRIES` by calling it once through the public API on
a tiny problem, so the signatures are exactly the ones users get, one worker process per core,
and reports each entry's wall time. ``quasivel warmup`` is its command; ``make test`` runs it
before the test suite so that the test processes load the engine instead of compiling it
twice side by side.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor, as_completed

__all__ = ["ENTRIES", "warmup", "compile_entry"]

#: variant -> (a shipped scenario of that form of the model, the options that select it)
_VARIANTS = {
    "E6": ("case3", {}),
    "Q6": ("case3", {"attitude": "quaternion"}),
    "H3": ("hovercraft", {}),
    "V3": ("case3_vertical", {}),
}


#: The scenario options of the real-vehicle features.
_FEATURES = ("environment", "actuators", "sensors", "integrator", "current_feedforward")


def _scenario(name, **options):
    from .scenarios import load_scenario

    sc = load_scenario(name)
    sc.options.update(options)
    return sc


def _variant(variant: str, features: bool):
    """The scenario of ``variant``: its features off (plain), or on (at least the discrete integrator)."""
    name, opts = _VARIANTS[variant]
    sc = _scenario(name, **opts)
    if features:
        sc.options["integrator"] = "discrete"
    else:
        for k in _FEATURES:
            sc.options.pop(k, None)
    return sc


def _numba_run(sc, **options) -> None:
    """``sc.simulate(**options)`` on the numba single-run engine (the default is the C run where a compiler is found)."""
    sc.options["engine"] = "numba"
    sc.simulate(**options)


def _single(variant: str, features: bool) -> None:
    _numba_run(_variant(variant, features), t_final=0.01, dt=1e-3)


def _run_c() -> None:
    from ..engine import run_c

    if run_c.engine() == "c":
        run_c.library()


def _batch(variant: str, features: bool, engine: str) -> None:
    from .batch import simulate_batch

    sc = _variant(variant, features)
    simulate_batch(sc, [sc.plant, sc.plant], t_final=0.01, dt=1e-3, engine=engine)


def _bluerov2(engine: str | None) -> None:
    from .batch import simulate_batch

    sc = _scenario("bluerov2_current")
    if engine is None:
        _numba_run(sc, t_final=0.05)
    else:
        simulate_batch(sc, [sc.plant, sc.plant], t_final=0.05, engine=engine)


def _realtime() -> None:
    import numpy as np

    from ..control.realtime import RealTimeLaw

    rt = RealTimeLaw.from_scenario(_scenario("case3"))
    rt(np.zeros(18), np.zeros(6), np.zeros(6))


#: Entry name -> what compiles it. The single run in C (one build for every variant, the default
#: where a C compiler is found, :mod:`quasivel.engine.run_c`); the numba single runs
#: (``QUASIVEL_RUN_ENGINE=numba``, and the engine without a compiler) and scalar batches of every
#: variant with the real-vehicle features compiled out (plain) and in; the vectorized batches; the
#: real-time law. The slowest (the vectorized batches) come first, so that the workers finish together.
ENTRIES: dict[str, Callable[[], None]] = {
    **{f"batch {v} (vectorized)": (lambda v=v: _batch(v, False, "soa")) for v in ("E6", "H3", "V3")},
    "batch E6 features (vectorized; thrusters, current, sensors)": lambda: _bluerov2("soa"),
    **{f"run {v} plain (numba)": (lambda v=v: _single(v, False)) for v in _VARIANTS},
    **{f"run {v} features (numba)": (lambda v=v: _single(v, True)) for v in _VARIANTS},
    "run E6 features (numba; thrusters, current, sensors)": lambda: _bluerov2(None),
    **{f"batch {v} plain (scalar)": (lambda v=v: _batch(v, False, "scalar")) for v in _VARIANTS},
    **{f"batch {v} features (scalar)": (lambda v=v: _batch(v, True, "scalar")) for v in _VARIANTS},
    "batch E6 features (scalar; thrusters, current, sensors)": lambda: _bluerov2("scalar"),
    "real-time law": _realtime,
    "run (C, every variant and feature)": _run_c,
}


def compile_entry(name: str) -> tuple[str, float, str | None]:
    """Compile (or load from the cache) one entry of :data:`ENTRIES` in this process.

    Parameters
    ----------
    name : str
        A key of :data:`ENTRIES`.

    Returns
    -------
    (str, float, str or None)
        The entry's name, the wall time (s), and the error's one line if it failed.
    """
    t0 = time.perf_counter()
    try:
        ENTRIES[name]()
    except Exception as exc:  # reported by the caller, the other entries go on
        return name, time.perf_counter() - t0, f"{type(exc).__name__}: {exc}"
    return name, time.perf_counter() - t0, None


def _quiet_worker() -> None:
    """A warmup worker's initializer: :func:`warmup` reports each entry's time, the engine's notice stays silent."""
    from ..engine.compiling import NOTICE_ENV

    os.environ[NOTICE_ENV] = "0"


def warmup(names: Iterable[str] | None = None, workers: int | None = None,
           report: Callable[[str, float, str | None], None] | None = None) -> dict[str, float]:
    """Compile the entries ``names`` (default all of :data:`ENTRIES`), ``workers`` processes at once.

    Parameters
    ----------
    names : iterable of str, optional
        Keys of :data:`ENTRIES`.
    workers : int, optional
        Worker processes (default: the cores this process may use).
    report : callable, optional
        Called as ``report(name, seconds, error)`` as each entry finishes.

    Returns
    -------
    dict
        Entry -> wall time (s) in its worker.

    Raises
    ------
    KeyError
        For a name not in :data:`ENTRIES`.
    RuntimeError
        When an entry failed to compile (after the others finished).
    """
    names = list(ENTRIES) if names is None else list(names)
    for n in names:
        if n not in ENTRIES:
            raise KeyError(n)
    if workers is None:
        workers = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    import multiprocessing as mp

    times, errors = {}, []
    # spawn, and a new process per entry: each compiles in a fresh interpreter (numba's threading
    # layer is not fork-safe, and numba's IR inliner grows slow in a process that compiled much before)
    with ProcessPoolExecutor(max_workers=max(1, workers), mp_context=mp.get_context("spawn"),
                             max_tasks_per_child=1, initializer=_quiet_worker) as ex:
        futures = [ex.submit(compile_entry, n) for n in names]
        for fut in as_completed(futures):
            name, sec, err = fut.result()
            times[name] = sec
            if err:
                errors.append(f"{name}: {err}")
            if report is not None:
                report(name, sec, err)
    if errors:
        raise RuntimeError("; ".join(errors))
    return times
