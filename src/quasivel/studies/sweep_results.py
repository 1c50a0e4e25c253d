"""Reading a sweep back: the SQLite file of :func:`quasivel.studies.sweep.run_sweep` as arrays, re-runs, envelopes.

:func:`read_sweep` loads a sweep file into a :class:`SweepTable`; :func:`rerun`
re-simulates one run with full logging (its metrics equal the stored ones);
:func:`error_envelopes` gives the median and 5-95 % bands of the velocity errors
over a sample of runs. Used by ``quasivel sweep-report``.
"""

from __future__ import annotations

import json
import math
import sqlite3
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import ConfigError, SimulationError
from ..sim.simulate import Result, simulate_closed_loop
from .sweep import _Context, _conditions, _draw, load_sweep_scenario, sweep_controller
from .sweep_store import (AXIS_METRICS, RUN_COLUMNS, SCALAR_METRICS, check_sqlite, connect, model_sha256, read_meta,
                          scenario_sha256, tables)
from ..model.uncertainty import parse_spec

__all__ = ["SweepTable", "Envelope", "read_sweep", "rerun", "error_envelopes"]


# ----------------------------------------------------------------------------- reading a sweep back
@dataclass(frozen=True, eq=False)
class SweepTable:
    """The rows of a sweep file, sorted by sample then controller (as in ``meta``).

    Attributes
    ----------
    meta : dict of str
        The ``meta`` table.
    sample : ndarray of int, shape (R,)
    controller, status : ndarray of str, shape (R,)
    steps : ndarray of int, shape (R,)
    params : list of dict
        The draws of each row's plant (see :meth:`UncertaintySpec.sample`).
    reason : list of str or None
    engine : ndarray of str, shape (R,)
        The batch engine that ran each row (``vectorized`` or ``scalar``; ``""`` for an invalid draw
        or a file written before schema 4).
        Why an ``invalid`` draw is not a vehicle.
    metrics : dict of ndarray
        :data:`AXIS_METRICS`, shape (R, n), and :data:`SCALAR_METRICS`, shape (R,);
        nan where a run did not finish.
    """

    meta: dict
    sample: np.ndarray
    controller: np.ndarray
    status: np.ndarray
    steps: np.ndarray
    params: list
    reason: list
    metrics: dict
    engine: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.sample)

    @property
    def controllers(self) -> tuple[str, ...]:
        return tuple(self.meta["controllers"].split(","))

    @property
    def labels(self) -> tuple[str, ...]:
        return tuple(self.meta["labels"].split(","))

    def mask(self, controller: str | None = None, status: str | None = None) -> np.ndarray:
        """Boolean mask, shape (R,), of the rows of one controller and/or one status.

        Parameters
        ----------
        controller : str, optional
            A law name of ``meta["controllers"]``; None: all.
        status : {"ok", "diverged", "singular", "invalid"}, optional
            None: all.
        """
        m = np.ones(len(self), dtype=bool)
        if controller is not None:
            m &= self.controller == controller
        if status is not None:
            m &= self.status == status
        return m


def read_sweep(path) -> SweepTable:
    """Read a sweep file written by :func:`run_sweep` (without changing it).

    Parameters
    ----------
    path : str or Path
        The SQLite file.

    Returns
    -------
    SweepTable

    Raises
    ------
    ConfigError
        The file is missing, not SQLite, or not a sweep.
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError("no such file", source=str(path))
    check_sqlite(path)
    con = connect(path, readonly=True)
    try:
        found = tables(con, path)
        if not {"meta", "runs"} <= found:
            raise ConfigError("is a SQLite file but not a quasivel sweep (no meta/runs tables)", source=str(path))
        meta = read_meta(con)
        order = {c: k for k, c in enumerate(meta["controllers"].split(","))}
        have = {r[1] for r in con.execute("PRAGMA table_info(runs)")}  # a file of an older layout lacks metrics
        cols = ", ".join(c if c in have else f"NULL AS {c}" for c in RUN_COLUMNS)
        rows = con.execute(f"SELECT {cols} FROM runs ORDER BY sample").fetchall()
    except sqlite3.DatabaseError as exc:
        raise ConfigError(f"cannot read: {exc}", source=str(path)) from None
    finally:
        con.close()
    rows.sort(key=lambda r: (r[0], order.get(r[1], len(order))))
    n = int(meta["dof"])
    col = {c: j for j, c in enumerate(RUN_COLUMNS)}
    nan_row = [math.nan] * n
    metrics = {m: np.array([math.nan if r[col[m]] is None else r[col[m]] for r in rows], dtype=float)
               for m in SCALAR_METRICS}
    for m in AXIS_METRICS:
        vals = [nan_row if r[col[m]] is None else [math.nan if x is None else x for x in json.loads(r[col[m]])]
                for r in rows]
        metrics[m] = np.array(vals, dtype=float).reshape(len(rows), n)
    return SweepTable(
        meta=meta,
        sample=np.array([r[0] for r in rows], dtype=np.int64),
        controller=np.array([r[1] for r in rows], dtype=str),
        status=np.array([r[3] for r in rows], dtype=str),
        steps=np.array([r[4] for r in rows], dtype=np.int64),
        params=[json.loads(r[col["params"]]) for r in rows],
        reason=[r[col["reason"]] for r in rows],
        engine=np.array([r[col["engine"]] or "" for r in rows], dtype=str),
        metrics=metrics,
    )


def _context_from_meta(meta: dict) -> _Context:
    """Rebuild what produced a file; refuses if the scenario changed since."""
    source = meta.get("scenario_source") or meta["scenario"]
    if meta.get("scenario_source") and not Path(source).is_file():
        source = meta["scenario"]
    scenario, _ = load_sweep_scenario(source)
    names = tuple(meta["controllers"].split(","))
    laws = tuple(sweep_controller(n, scenario) for n in names)
    if (scenario_sha256(scenario) != meta["scenario_sha256"]
            or model_sha256(scenario, laws) != meta["model_sha256"]):
        raise ConfigError(f"scenario {source} changed since the sweep was run; its runs cannot be re-simulated")
    return _Context(scenario, parse_spec(meta["spec"]), int(meta["seed"]), names, laws,
                    float(meta["dt"]), float(meta["t_final"]))


def rerun(sweep, sample: int, controller: str | None = None, *, log_every: int = 1) -> Result:
    """Re-simulate one run of a sweep with :func:`quasivel.sim.simulate`, logging its trajectory.

    Parameters
    ----------
    sweep : SweepTable, str or Path
    sample : int
    controller : str, optional
        Default: the sweep's first controller.
    log_every : int
        Log every k-th RK4 step.

    Raises
    ------
    ConfigError
        The scenario changed since the sweep, or the draw is not a valid vehicle.
    SimulationError
        The run diverges (as it did in the sweep).
    """
    meta = sweep.meta if isinstance(sweep, SweepTable) else read_sweep(sweep).meta
    ctx = _context_from_meta(meta)
    name = controller or ctx.names[0]
    if name not in ctx.names:
        raise ConfigError(f"the sweep has no controller '{name}' (it has {', '.join(ctx.names)})")
    return _rerun(ctx, sample, name, log_every)


def _rerun(ctx: _Context, sample: int, name: str, log_every: int) -> Result:
    plant, params, _ = _draw(ctx, sample)
    if plant is None:
        raise ConfigError(f"sample {sample} is not a valid vehicle: {params.get('reason')}")
    opts = {k: ctx.scenario.options.get(k) for k in ("control_period", "eta0", "nu0")}
    # the issue-8 options of the scenario (current, thrusters, sensors, ...), with this sample's condition draws
    opts.update({k: v for k, v in ctx.scenario.options.items() if k in ("environment", "actuators", "sensors",
                                                                        "integrator", "current_feedforward", "attitude")})
    env, sens, _ = _conditions(ctx, sample)
    opts.update({k: v for k, v in (("environment", env), ("sensors", sens)) if v is not None})
    return simulate_closed_loop(plant, ctx.controllers[ctx.names.index(name)], ctx.scenario.reference,
                                t_final=ctx.t_final, dt=ctx.dt, log_every=log_every,
                                metadata={"scenario": ctx.scenario.name, "sweep_sample": sample}, **opts)


#: Relative tolerance of a re-simulated run's final error against the stored one (:func:`error_envelopes`).
RERUN_RTOL = 1e-9


@dataclass(frozen=True, eq=False)
class Envelope:
    """Quantiles over runs of the velocity error ``nu_d - nu`` of one controller.

    Attributes
    ----------
    t : ndarray, shape (K,)
        Time (s).
    quantiles : tuple of float
    values : ndarray, shape (len(quantiles), K, n)
        The error quantiles at each time, per axis (m/s, rad/s).
    runs : int
        Runs the quantiles are over.
    samples : ndarray of int
        Their sample indices.
    mismatches : int
        Re-simulated runs whose final error differs from the stored one by more than
        :data:`RERUN_RTOL` (expected 0: a re-run is a single run, the stored one came from the batch
        engine, and the two agree within about 1e-11 of each quantity's scale: the re-run is the single run in C).
    """

    controller: str
    t: np.ndarray
    quantiles: tuple
    values: np.ndarray
    runs: int
    samples: np.ndarray
    mismatches: int


def error_envelopes(table: SweepTable, *, max_runs: int = 200, quantiles: Iterable[float] = (0.05, 0.5, 0.95),
                    points: int = 600) -> dict[str, Envelope]:
    """Re-simulate up to ``max_runs`` runs per controller and take quantiles of their errors.

    The runs are the ``ok`` runs of the lowest sample indices (the samples are
    independent, so they are a random subset), logged on about ``points`` times.

    Parameters
    ----------
    table : SweepTable
        From :func:`read_sweep`.
    max_runs : int
        Most runs re-simulated per controller.
    quantiles : iterable of float
        In [0, 1]; the default gives the 5-95 % band and the median.
    points : int
        About how many times the errors are logged at (every k-th RK4 step).

    Returns
    -------
    dict of str to Envelope
        One per controller of the sweep.

    Raises
    ------
    ConfigError
        The scenario changed since the sweep.
    """
    ctx = _context_from_meta(table.meta)
    n_steps = round(ctx.t_final / ctx.dt)
    log_every = max(1, n_steps // max(1, points))
    qs = tuple(float(q) for q in quantiles)
    out = {}
    for name in ctx.names:
        rows = np.flatnonzero(table.mask(name, "ok"))[:max_runs]
        errors, used, bad = [], [], 0
        for r in rows:
            try:
                res = _rerun(ctx, int(table.sample[r]), name, log_every)
            except (SimulationError, ConfigError):
                bad += 1
                continue
            stored = table.metrics["final_error"][r]
            scale = RERUN_RTOL * np.max(np.abs(stored))
            bad += int(not np.allclose(res.error[-1], stored, rtol=RERUN_RTOL, atol=scale))
            errors.append(res.error)
            used.append(int(table.sample[r]))
        if errors:
            E = np.stack(errors)
            t = res.t
            values = np.quantile(E, qs, axis=0)
        else:
            t, values = np.zeros(0), np.zeros((len(qs), 0, int(table.meta["dof"])))
        out[name] = Envelope(controller=name, t=t, quantiles=qs, values=values, runs=len(errors),
                             samples=np.array(used, dtype=np.int64), mismatches=bad)
    return out
