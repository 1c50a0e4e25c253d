"""Monte Carlo robustness sweeps: many perturbed plants, one resumable SQLite file.

:func:`run_sweep` draws ``samples`` plants from an
:class:`~quasivel.model.uncertainty.UncertaintySpec` around a scenario's plant (or, with
``around = "model"``, around its controller's model), runs
each under one or more controllers that keep the scenario's model (law (34) of
Herman & Adamski 2017, with ``M_hat`` the nominal M), and writes one row per run
(sample, controller) to a SQLite file. Chunks of samples go through
:func:`quasivel.sim.batch.simulate_batch`, in this process, in local worker processes
or on a Dask cluster (:mod:`quasivel.studies.sweep_dask`); only this process writes the
file, one transaction per chunk, so a sweep killed at any moment keeps every
finished chunk and is resumed by running it again. A worker killed mid-chunk
costs only that chunk, run again; a second sweep on the same file is refused
(the file, its identity and its lock: :mod:`quasivel.studies.sweep_store`).

Run ``i`` draws its plant from ``numpy.random.default_rng([seed, i])`` alone, so
the results do not depend on the number of workers, the backend or the chunking,
and the samples are planned lazily, chunk by chunk: memory does not grow with
``samples``. The database schema is in ``docs/sweeps.md``.
"""

from __future__ import annotations

import dataclasses
import json
import math
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections import deque
from collections.abc import Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import ExitStack
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import sweep_store as store
from ..sim.batch import simulate_batch
from .. import features
from ..control import LawController
from ..errors import ConfigError, GainError, QuasivelError
from ..sim.scenarios import Scenario, load_scenario
from ..sim.simulate import _steps
from .sweep_store import AXIS_METRICS, SCALAR_METRICS, SCHEMA_VERSION
from .worker_threads import limit_worker_threads, worker_threads
from ..model.uncertainty import UncertaintySpec, load_spec

__all__ = [
    "SweepSummary", "run_sweep", "sweep_controller", "load_sweep_scenario", "SCHEMA_VERSION",
    "AXIS_METRICS", "SCALAR_METRICS",
]

#: One chunk at a time per process: the kernel is already parallel, and the BLAS
#: thread limit of the sampling is process-wide.
_CHUNK_LOCK = threading.Lock()


# ----------------------------------------------------------------------------- controllers
def sweep_controller(name: str, scenario: Scenario) -> LawController:
    """The law ``name`` as a sweep runs it: the scenario's controller model, limits and gains.

    The scenario's own law as it is; another law with the gains of the
    scenario's ``[controllers.<name>]`` table, else defaults matched in bandwidth
    to its GVC law (Slotine-Li (38): the GVC gains themselves), see
    :meth:`~quasivel.sim.scenarios.Scenario.controller_for`. The one place to change
    how a sweep builds its controllers.

    Parameters
    ----------
    name : str
        A key of :data:`quasivel.CONTROLLERS`.
    scenario : Scenario
        Supplies the controller model, actuator limits and gains.

    Raises
    ------
    ConfigError
        Unknown name, or no usable gains (key ``controllers``).
    """
    try:
        return scenario.controller_for(name)
    except (ConfigError, GainError, TypeError) as exc:
        raise ConfigError(str(exc.problem if isinstance(exc, ConfigError) else exc), key="controllers") from None


def _controller_names(controllers, scenario: Scenario) -> tuple[str, ...]:
    if controllers is None:
        return (scenario.controller.name,)
    names = [controllers] if isinstance(controllers, str) else list(controllers)
    names = [s.strip() for n in names for s in str(n).split(",")]
    if not names or any(not n for n in names):
        raise ConfigError("give one or more controller names separated by commas, e.g. gvc,slotine_li",
                          key="controllers")
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ConfigError(f"controller '{dup[0]}' is given twice", key="controllers")
    return tuple(names)


# ----------------------------------------------------------------------------- scenario identity
def load_sweep_scenario(name_or_path) -> tuple[Scenario, UncertaintySpec | None]:
    """A scenario and the SPEC of its ``[uncertainty]`` table, if it has one.

    Parameters
    ----------
    name_or_path : str or Path
        A built-in scenario name or a scenario TOML file.
    """
    sc = load_scenario(name_or_path)
    return sc, sc.uncertainty


# ----------------------------------------------------------------------------- the work of one chunk
@dataclass(frozen=True, eq=False)
class _Context:
    """What a worker needs to run chunks; pickled once per task (a few kB)."""

    scenario: Scenario
    spec: UncertaintySpec
    seed: int
    names: tuple[str, ...]
    controllers: tuple[LawController, ...]
    dt: float
    t_final: float

    def __setstate__(self, state):
        # Pickling drops the read-only flag that the frozen reference puts on its arrays;
        # numba types read-only and writable arrays apart, so a worker would compile the
        # kernel once more for the same runs. Restore the flags.
        self.__dict__.update(state)
        for k in ("offset", "terms", "times", "values"):
            a = getattr(self.scenario.reference, k, None)
            if isinstance(a, np.ndarray):
                a.setflags(write=False)


def _json(a) -> str:
    """An array as JSON with exact floats; nan and inf become null."""
    return json.dumps([float(x) if math.isfinite(x) else None for x in np.ravel(a)])


def _finite(x) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


def _draw(ctx: _Context, sample: int):
    nominal = ctx.spec.nominal(ctx.scenario)  # the scenario's plant, or its controller's model (around = "model")
    return ctx.spec.sample(nominal, np.random.default_rng([ctx.seed, sample]))


def _conditions(ctx: _Context, sample: int):
    """The current and sensors of run ``sample`` with the SPEC's condition draws, and the draws; ``{}`` if none."""
    if not ctx.spec.conditions:
        return None, None, {}
    return ctx.spec.sample_conditions(ctx.scenario, np.random.default_rng([ctx.seed, sample]))


def _condition_lists(ctx: _Context, conds: list, valid: list, K: int) -> dict:
    """``environments=`` / ``sensors=`` of simulate_batch, one per run, for the condition keys the SPEC varies."""
    out = {}
    if "current_speed" in ctx.spec.conditions:
        out["environments"] = [conds[k][0] for k in valid for _ in range(K)]
    if {"noise_eta", "noise_nu"} & set(ctx.spec.conditions):
        out["sensors"] = [conds[k][1] for k in valid for _ in range(K)]
    return out


def _stop_reason(res, b: int) -> str | None:
    """What stopped run ``b`` early, as the batch engine reports it (``nu[2] (w) at t = 3.5 s``); None if it finished."""
    quantity = getattr(res, "quantity", None)
    if str(res.status[b]) == "ok" or quantity is None or not str(quantity[b]):
        return None
    return f"{quantity[b]} at t = {float(res.stopped_at[b]):g} s"


def _run_chunk(ctx: _Context, samples: Sequence[int]) -> list[tuple]:
    """Draw the plants of ``samples``, run them under each controller in a batch of its own, return DB rows.

    One batch per controller: each law's runs go to the engine that carries it (the vectorized kernel
    for the law (28), the scalar one for the baselines), so a law's rows do not depend on which other
    controllers the sweep has; each row records the engine that ran it.
    """
    from threadpoolctl import threadpool_limits

    # one chunk at a time per process; tiny matrices (6 x 6): BLAS threads only cost
    with _CHUNK_LOCK, threadpool_limits(1, user_api="blas"):
        cap = worker_threads()
        if cap is not None:
            import numba

            numba.set_num_threads(cap)
        draws = [_draw(ctx, i) for i in samples]
        conds = [_conditions(ctx, i) for i in samples]
        valid = [k for k, (v, _, _) in enumerate(draws) if v is not None]
        results = []
        if valid:
            plants = [draws[k][0] for k in valid]
            per_run = _condition_lists(ctx, conds, valid, 1)
            results = [simulate_batch(ctx.scenario, plants=plants, controllers=[law] * len(plants), dt=ctx.dt,
                                      t_final=ctx.t_final, **per_run) for law in ctx.controllers]
    position = {k: j for j, k in enumerate(valid)}
    rows = []
    for k, i in enumerate(samples):
        _, params, status = draws[k]
        reason = params.pop("reason", None)
        pjson = json.dumps({**params, **conds[k][2]}, sort_keys=True)
        for c, name in enumerate(ctx.names):
            if k not in position:
                rows.append((int(i), name, ctx.seed, status, 0, reason, pjson, None,
                             *([None] * len(SCALAR_METRICS)), *([None] * len(AXIS_METRICS))))
                continue
            res, b = results[c], position[k]
            rows.append((int(i), name, ctx.seed, str(res.status[b]), int(res.steps[b]), _stop_reason(res, b), pjson,
                         str(getattr(res, "metadata", {}).get("engine", "")),
                         *(_finite(res.metrics[m][b]) for m in SCALAR_METRICS),
                         *(_json(res.metrics[m][b]) for m in AXIS_METRICS)))
    return rows


def _init_worker(threads: int):
    """Local worker process: Ctrl-C is the parent's business; share the cores; die with the parent."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    limit_worker_threads(threads)
    parent = os.getppid()

    def watch():  # a parent killed by SIGKILL cannot stop its pool: leave on its own
        while os.getppid() == parent:
            time.sleep(1.0)
        os._exit(0)

    threading.Thread(target=watch, daemon=True, name="quasivel-parent-watch").start()


# ----------------------------------------------------------------------------- local workers
#: Times a chunk may be in flight when its pool breaks (a worker killed) before the sweep gives up.
_MAX_ATTEMPTS = 3


def _new_pool(workers: int) -> ProcessPoolExecutor:
    import numba

    threads = max(1, numba.config.NUMBA_NUM_THREADS // workers)
    return ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"),
                               initializer=_init_worker, initargs=(threads,))


def _run_local(ctx, chunks, workers, on_rows):
    """Run ``chunks`` here (``workers == 1``) or in a pool of spawned processes, committing as they finish.

    A worker that dies (SIGKILL, out of memory) breaks the pool: a new pool
    runs the chunks that were in flight again, one at a time, so that a chunk
    which kills its worker is found; one that does so ``_MAX_ATTEMPTS`` times
    alone ends the sweep with a one-line error naming its samples.
    """
    chunks = iter(chunks)
    if workers == 1:
        for ch in chunks:
            on_rows(_run_chunk(ctx, ch))
        return
    retry: deque = deque()  # chunks of a broken pool, run again before new ones
    isolate: set[int] = set()  # ... and one at a time (by first sample) until each has finished
    deaths: dict[int, int] = {}
    pending: dict = {}
    pool, clean = None, False

    def next_chunk():
        return retry.popleft() if retry else next(chunks, None)

    try:
        while True:
            if pool is None:
                pool = _new_pool(workers)
            broken = False
            while len(pending) < (1 if isolate else 2 * workers) and (ch := next_chunk()) is not None:
                try:
                    pending[pool.submit(_run_chunk, ctx, ch)] = ch
                except BrokenProcessPool:  # a worker died while the pool was being filled: ch never ran
                    retry.appendleft(ch)
                    broken = True
                    break
            if not pending:
                if broken:  # (a pool breaks only with work in flight; kept safe all the same)
                    pool.shutdown(wait=True, cancel_futures=True)
                    pool = None
                    continue
                break
            finished, _ = wait(pending, return_when=FIRST_COMPLETED)
            if not any(isinstance(f.exception(), BrokenProcessPool) for f in finished):
                for fut in finished:
                    on_rows(fut.result())
                    isolate.discard(pending.pop(fut)[0])
                continue
            pool.shutdown(wait=True, cancel_futures=True)  # a broken pool: every future is now done
            pool = None
            alone = len(pending) == 1
            for fut, ch in sorted(pending.items(), key=lambda fc: fc[1][0]):
                if fut.done() and not fut.cancelled() and fut.exception() is None:
                    on_rows(fut.result())
                    isolate.discard(ch[0])
                    continue
                if fut.done() and not fut.cancelled() and not isinstance(fut.exception(), BrokenProcessPool):
                    raise fut.exception()
                if alone:
                    deaths[ch[0]] = deaths.get(ch[0], 0) + 1
                    if deaths[ch[0]] >= _MAX_ATTEMPTS:
                        raise QuasivelError(
                            f"a worker process died {_MAX_ATTEMPTS} times while running samples {ch[0]}..{ch[-1]} "
                            "(killed, out of memory, or started from a script without `if __name__ == "
                            "'__main__':`, which the spawned workers re-import); finished chunks are saved")
                retry.append(ch)
                isolate.add(ch[0])
            pending.clear()
        clean = True
    finally:
        if pool is not None:
            pool.shutdown(wait=clean, cancel_futures=True)


# ----------------------------------------------------------------------------- the sweep
@dataclass(frozen=True)
class SweepSummary:
    """What :func:`run_sweep` did.

    Attributes
    ----------
    path : Path
        The SQLite file.
    samples : int
        Samples requested; ``samples_in_file`` may be more (an earlier, longer sweep).
    controllers : tuple of str
    new_runs : int
        Rows this call inserted (a row already in the file is not counted); 0 if the file was complete.
    status_counts : dict
        Rows of the file by status (``ok``, ``diverged``, ``singular``, ``invalid``).
    """

    path: Path
    samples: int
    controllers: tuple[str, ...]
    new_runs: int
    samples_in_file: int
    status_counts: dict = field(default_factory=dict)


def _check_int(value, key: str, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise ConfigError(f"must be an integer >= {minimum}, got {value!r}", key=key)
    return int(value)


def run_sweep(
    scenario,
    samples: int,
    seed: int,
    spec: UncertaintySpec | str | Path | None,
    out_path,
    *,
    dt: float | None = None,
    t_final: float | None = None,
    workers: int = 1,
    cluster=None,
    chunk_size: int = 64,
    progress: bool = True,
    controllers: Sequence[str] | str | None = None,
    around: str | None = None,
) -> SweepSummary:
    """Run (or resume) a Monte Carlo sweep into a SQLite file.

    Parameters
    ----------
    scenario : Scenario, str or Path
        Its plant is the nominal plant of the draws (its controller's model with
        ``around = "model"``); its controller (or each of
        ``controllers``) keeps its own model. A scenario file may hold an
        ``[uncertainty]`` table, used when ``spec`` is None.
    samples : int
        Number of plants; sample ``i`` uses ``numpy.random.default_rng([seed, i])``.
    seed : int
        >= 0.
    spec : UncertaintySpec, str, Path or None
        A SPEC string (``"mass=0.2,added_mass=0.3:normal"``), a TOML file with an
        ``[uncertainty]`` table, or None: the scenario's table, else
        :data:`~quasivel.model.uncertainty.DEFAULT_SPEC`.
    out_path : str or Path
        SQLite file, created (with its directory) or resumed.
    dt, t_final : float, optional
        RK4 step and horizon (s); default the scenario's.
    workers : int
        Local processes (``1``: this process).
    cluster : str or distributed.Client, optional
        Dask scheduler address ``tcp://host:port`` (or a client); excludes ``workers``.
    chunk_size : int
        Samples per work item and per transaction: a killed sweep loses at most
        the chunks in flight.
    progress : bool
        Show a progress bar (only when stderr is a terminal).
    controllers : sequence of str or str, optional
        Law names (``"gvc,slotine_li"``); each sample runs under every one. Default:
        the scenario's law.
    around : {"plant", "model"}, optional
        Draw the plants around the scenario's plant or around its controller's model
        (the hats of (34)); overrides the SPEC's ``around``, whose default is the plant.

    Returns
    -------
    SweepSummary

    Raises
    ------
    ConfigError
        Malformed SPEC or option; a file that is not SQLite, not a sweep, in use
        by another sweep, or written by a sweep with another scenario, SPEC,
        seed, dt, t_final, controllers, model, code version or CPU (the message
        names the field).
    QuasivelError
        A chunk killed its worker process repeatedly; Dask workers with other
        code or CPUs.
    OSError
        The output path cannot be created.
    """
    samples = _check_int(samples, "samples", 1)
    seed = _check_int(seed, "seed", 0)
    workers = _check_int(workers, "workers", 1)
    chunk_size = _check_int(chunk_size, "chunk_size", 1)
    if cluster is not None and workers != 1:
        raise ConfigError("give either workers or a cluster, not both", key="workers")
    embedded = None
    if not isinstance(scenario, Scenario):
        scenario, embedded = load_sweep_scenario(scenario)
    spec = load_spec(spec if spec is not None else embedded)
    if around is not None and around not in ("plant", "model"):
        raise ConfigError(f"must be plant or model, got {around!r}", key="around")
    spec = spec.with_around(around)
    spec.check_conditions(scenario)
    if spec.around == "plant":  # the default, stored as before: a file of an older sweep still resumes
        spec = dataclasses.replace(spec, around=None)
    dt = float(scenario.options["dt"] if dt is None else dt)
    t_final = float(scenario.options["t_final"] if t_final is None else t_final)
    _steps(t_final, dt, scenario.options.get("control_period"), 1)
    names = _controller_names(controllers, scenario)
    laws = tuple(sweep_controller(n, scenario) for n in names)
    for law in laws:
        features.check("sweep", scenario, law)
    from .._version import version

    path = Path(out_path)
    with ExitStack() as stack:
        client = None
        if cluster is not None:
            try:
                from . import sweep_dask
            except ImportError:
                raise ConfigError("a cluster needs the Dask distributed package: pip install 'dask[distributed]'",
                                  key="cluster") from None
            client, own_client = sweep_dask.dask_client(cluster)
            if own_client:
                stack.callback(client.close)
            code, cpu = sweep_dask.cluster_identity(client)
        else:
            code, cpu = store.process_identity()
        meta = {
            "schema_version": str(SCHEMA_VERSION),
            "scenario": scenario.name,
            "scenario_source": scenario.source or "",
            "scenario_sha256": store.scenario_sha256(scenario),
            "model_sha256": store.model_sha256(scenario, laws),
            "spec": spec.canonical(),
            "seed": str(seed),
            "dt": repr(dt),
            "t_final": repr(t_final),
            "controllers": ",".join(names),
            "dof": str(scenario.plant.dof),
            "labels": ",".join(scenario.plant.labels),
            "axis_metrics": ",".join(AXIS_METRICS),
            "quasivel_version": version(),
            "code": code,
            "cpu": cpu,
            "rng": "numpy.random.default_rng([seed, sample]); one spawned stream per uncertain parameter",
        }
        store.check_sqlite(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        stack.enter_context(store.SweepLock(path))
        con = store.open_for_sweep(path, meta)
        stack.callback(con.close)
        stack.callback(store.checkpoint, con)  # runs first: the finished chunks into the file, the WAL emptied
        ctx = _Context(scenario, spec, seed, names, laws, dt, t_final)
        new = 0
        chunks = store.plan_chunks(con, samples, len(names), chunk_size)
        from tqdm import tqdm

        bar = stack.enter_context(tqdm(
            total=samples * len(names), initial=store.done_count(con, samples, len(names)) * len(names),
            unit="run", desc=scenario.name, disable=not (progress and sys.stderr.isatty()), file=sys.stderr,
            dynamic_ncols=True))

        def on_rows(rows):
            nonlocal new
            new += store.commit(con, rows)
            bar.update(len(rows))

        if client is not None:
            sweep_dask.run_dask(_run_chunk, ctx, chunks, client, on_rows, (code, cpu))
        else:
            _run_local(ctx, chunks, workers, on_rows)
        counts = dict(con.execute("SELECT status, count(*) FROM runs GROUP BY status ORDER BY status"))
        in_file = con.execute("SELECT count(DISTINCT sample) FROM runs").fetchone()[0]
    return SweepSummary(path=path, samples=samples, controllers=names, new_runs=new, samples_in_file=in_file,
                        status_counts=counts)
