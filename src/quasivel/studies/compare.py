"""Controller comparisons: one plant, one reference, several control laws.

``quasivel compare SCENARIO --controllers gvc,slotine_li,pid,computed_torque,smc``
simulates each controller on the scenario's plant (gains from the scenario's
``[controllers.<name>]`` tables, else defaults matched in bandwidth to its GVC
controller, see :mod:`quasivel.control.baselines`) and tabulates
:func:`quasivel.sim.metrics.comparison_row` for each, with the RMS velocity error over the last
10 s (:func:`tracking_row`) and, with thruster allocation, the thruster saturation fraction.

Each controller runs through :meth:`Scenario.simulate`, so every option of the scenario
(``[environment]``, ``[actuators]``, ``[sensors]``, the integrator, the attitude) applies to
every controller alike.

``lqr`` (optional, not in :data:`~quasivel.studies.compare.DEFAULT_CONTROLLERS`) is python-control's LQR law on the plant
linearized about the reference's mean velocity (:func:`quasivel.interop.lqr.scenario_lqr`, needs
the ``control`` extra); it has no compiled form and runs by the NumPy closed loop
(:func:`quasivel.interop.lqr.simulate_lqr`, the same RK4 and zero-order hold), its row marked
``loop = numpy`` (the others ``kernel``).
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
from pathlib import Path

import numpy as np

from ..errors import ConfigError, SimulationError
from ..sim.metrics import LAST_WINDOW, comparison_row, rms_after
from ..sim.scenarios import Scenario

__all__ = ["compare", "write_comparison", "check_controller_names", "parse_controller_list", "tracking_row",
           "DEFAULT_CONTROLLERS"]

#: The laws ``quasivel compare`` runs by default (``lqr`` is optional: it has no compiled form).
DEFAULT_CONTROLLERS = ("gvc", "slotine_li", "pid", "computed_torque", "smc")
NUMPY_LOOP_CONTROLLERS = ("lqr",)  # no compiled form: run by the NumPy closed loop


def check_controller_names(names, *, source: str = "names") -> list[str]:
    """The controller names as a list, refusing an empty list, an unknown or a repeated name.

    Parameters
    ----------
    names : iterable of str
        Controller names (keys of :data:`quasivel.control.CONTROLLERS`, or ``"lqr"``).
    source : str
        Where the names came from, the start of the error message (``"--controllers"`` on the CLI).

    Raises
    ------
    ConfigError
        One line naming ``source`` and the problem.
    """
    from ..control import CONTROLLERS

    if isinstance(names, str):
        raise ConfigError(f"give a list of names, not the string {names!r}", source=source)
    names = list(names)
    known = ", ".join([*CONTROLLERS, *NUMPY_LOOP_CONTROLLERS])
    if not names:
        raise ConfigError(f"no controller given; choose one or more of {known}", source=source)
    for n in names:
        if not isinstance(n, str) or (n not in CONTROLLERS and n not in NUMPY_LOOP_CONTROLLERS):
            raise ConfigError(f"unknown controller {n!r} (known: {known})", source=source)
    seen = set()
    for n in names:
        if n in seen:
            raise ConfigError(f"controller '{n}' is given twice", source=source)
        seen.add(n)
    return names


def parse_controller_list(text: str, *, source: str = "--controllers") -> list[str]:
    """Split a comma-separated list such as ``"gvc,pid"`` and check it (:func:`check_controller_names`).

    Spaces around the names are ignored; an empty entry (``"gvc,,pid"``, a
    trailing comma, ``""``) is an error.

    Parameters
    ----------
    text : str
        The list as typed.
    source : str
        The start of the error message.
    """
    parts = [p.strip() for p in text.split(",")]
    if not text.strip():
        return check_controller_names([], source=source)
    if "" in parts:
        raise ConfigError(f"empty name in {text!r} (entry {parts.index('') + 1}); "
                          "separate names by single commas", source=source)
    return check_controller_names(parts, source=source)


def _linear_angular(dof: int):
    """Indices of the linear and the angular velocity axes (u, v, w / p, q, r; u, v or u, w / r or q)."""
    return ([0, 1, 2], [3, 4, 5]) if dof == 6 else ([0, 1], [2])


def tracking_row(result) -> dict:
    """The RMS velocity error over the last 10 s and the thruster saturation of one run.

    Parameters
    ----------
    result : Result
        A logged run.

    Returns
    -------
    dict
        ``rms_last_10s_<axis>`` per axis (m/s, rad/s; :func:`quasivel.sim.metrics.rms_after` from
        ``t_end - 10 s``), ``rms_last_10s_linear`` (m/s) and ``rms_last_10s_angular`` (rad/s): the RMS
        of the error vector's linear and angular parts, ``sqrt(mean_t sum_axes nu~_i^2)``; with
        thrusters also ``thruster_saturated_fraction`` (the fraction of the time any thruster is
        at a bound) and ``thruster_saturated_fraction_max`` (the largest single thruster's),
        from :meth:`quasivel.Result.thruster_summary`.
    """
    rms = rms_after(result, float(result.t[-1]) - LAST_WINDOW)
    row = {f"rms_last_10s_{lab}": float(x) for lab, x in zip(result.labels, rms)}
    lin, ang = _linear_angular(result.dof)
    row["rms_last_10s_linear"] = float(math.sqrt(np.sum(rms[lin] ** 2)))
    row["rms_last_10s_angular"] = float(math.sqrt(np.sum(rms[ang] ** 2)))
    thr = result.thruster_summary() if hasattr(result, "thruster_summary") else {}
    if thr:
        row["thruster_saturated_fraction"] = thr["thruster_saturated_fraction"]
        fracs = [d["saturated_fraction"] for d in thr["thrusters"] if d["saturated_fraction"] is not None]
        row["thruster_saturated_fraction_max"] = max(fracs) if fracs else None
    return row


def position_row(result, reference) -> dict:
    """The position metrics of a run with a pose reference (:func:`quasivel.guidance.metrics.position_metrics`).

    Parameters
    ----------
    result : Result
        A logged run; without ``eta_d`` (a velocity reference) the row is empty.
    reference : PoseReference or VelocityReference
        The scenario's reference.

    Returns
    -------
    dict
        ``position_rms_last_10s`` and ``position_max_abs`` (m, the norm of the position error), and
        for a path ``cross_track_rms_last_10s`` and ``cross_track_max_abs`` (m).
    """
    if getattr(result, "eta_d", None) is None:
        return {}
    from ..guidance.metrics import position_metrics

    m = position_metrics(result.t, result.eta, result.eta_d, reference)
    row = {"position_rms_last_10s": m["position_error"]["rms_last_10s"],
           "position_max_abs": m["position_error"]["max_abs"]}
    if "cross_track" in m:
        row["cross_track_rms_last_10s"] = m["cross_track"]["rms_last_10s"]
        row["cross_track_max_abs"] = m["cross_track"]["max_abs"]
    return row


def compare(scenario: Scenario, names=DEFAULT_CONTROLLERS, **overrides) -> tuple[dict, dict]:
    """Simulate ``scenario`` with each controller in ``names``.

    Returns ``(results, rows)``: the Result of each controller that finished, and a
    metrics row for every controller (``status`` ``diverged`` for a run that failed,
    with the time it stopped): :func:`quasivel.sim.metrics.comparison_row` and
    :func:`tracking_row`. Each controller runs by :meth:`Scenario.simulate` of the scenario
    with that controller, so the scenario's options (current, actuators and allocation,
    sensors, integrator, attitude) apply to every controller.

    Parameters
    ----------
    scenario : Scenario
        The plant, reference and run options.
    names : sequence of str
        Controllers to run, each once (:func:`check_controller_names`).
    **overrides
        ``dt``, ``t_final``, ``log_every``, ... of :meth:`Scenario.simulate` (None keeps the scenario's).
    """
    names = check_controller_names(names)
    overrides = {k: v for k, v in overrides.items() if v is not None}
    results, rows = {}, {}
    for name in names:
        loop = "numpy" if name in NUMPY_LOOP_CONTROLLERS else "kernel"
        if loop == "numpy":
            from ..interop.lqr import scenario_lqr, simulate_lqr

            c = scenario_lqr(scenario, t_final=overrides.get("t_final"))
            run_it = lambda c=c: simulate_lqr(scenario, c, **overrides)  # noqa: E731
        else:
            c = scenario.controller_for(name)
            run = scenario if c is scenario.controller else dataclasses.replace(scenario, controller=c)
            run_it = lambda run=run: run.simulate(**overrides)  # noqa: E731
        try:
            r = run_it()
        except SimulationError as exc:
            rows[name] = {"controller": name, "status": "diverged", "loop": loop, "stopped_at": exc.time,
                          "quantity": exc.quantity, "gains": c.gains}
            continue
        results[name] = r
        rows[name] = {"controller": name, "status": "ok", "loop": loop, **comparison_row(r, c), **tracking_row(r),
                      **position_row(r, scenario.reference), "gains": c.gains}
    return results, rows


def _plain(x):
    """``x`` with NumPy values as lists and numbers, and inf / nan as None (strict JSON)."""
    if isinstance(x, dict):
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple, np.ndarray)):
        return [_plain(v) for v in (x.tolist() if isinstance(x, np.ndarray) else x)]
    if isinstance(x, np.generic):
        x = x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def write_comparison(scenario: Scenario, out_dir, names=DEFAULT_CONTROLLERS, plots=True, **overrides):
    """Run :func:`compare` and write ``metrics.csv``, ``metrics.json``, ``gains.json`` and overlay figures to ``out_dir``.

    ``metrics.json`` holds the rows of :func:`compare` by controller (gains included), among them
    ``rms_last_10s_<axis>``, ``rms_last_10s_linear`` / ``_angular`` and, with thrusters,
    ``thruster_saturated_fraction`` (strict JSON: an infinite value, the settling time of an axis that
    never settled, is ``null``).

    The names are checked before anything is written.

    Parameters
    ----------
    scenario : Scenario
        The plant, reference and run options.
    out_dir : str or Path
        Output directory (created).
    names : sequence of str
        Controllers to run.
    plots : bool
        Write ``compare_errors.png``, ``compare_control.png`` and ``report.html`` (metrics and
        interactive overlays in one self-contained file).
    **overrides
        As in :func:`compare`.
    """
    names = check_controller_names(names)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    results, rows = compare(scenario, names, **overrides)
    keys = ["controller", "status"]
    for r in rows.values():
        keys += [k for k in r if k not in keys and k != "gains"]
    with open(out / "metrics.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys, restval="")
        w.writeheader()
        for r in rows.values():
            w.writerow({k: v for k, v in r.items() if k != "gains"})
    (out / "gains.json").write_text(json.dumps({n: r["gains"] for n, r in rows.items()}, indent=2))
    (out / "metrics.json").write_text(json.dumps(_plain(
        {"scenario": scenario.name, "source": scenario.source, "rms_window": LAST_WINDOW, "controllers": rows}),
        indent=2, allow_nan=False))
    if plots and results:
        from ..io.plots import save_comparison

        save_comparison(results, out)
    if plots:
        from ..io.html import write_compare_page

        write_compare_page(out / "report.html", scenario, results, rows)
    return results, rows
