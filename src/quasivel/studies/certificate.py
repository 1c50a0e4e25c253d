"""The certificate of (37): a sweep with the robust term next to the same sweep without it.

Section 3.2 of Herman & Adamski (2017): with ``beta_i`` dominating the model errors
``|delta_i|`` (``quasivel robust-bound``, docs/robustness.md), every plant of the box
converges: ``s_xi`` enters the boundary layer ``|s_xi_i| <= phi_i`` (for the sign
function, ``phi = 0``, it goes to 0; a sampled law leaves a chattering of order
``beta_i dt / N_i``, hence a stated tolerance) and the integral ``z`` stays bounded.
:func:`check_convergence` states that verdict over the rows of a sweep file (every run
``ok``, ``max |s_xi_i|`` over the last 10 s within the layer, ``max |z|`` finite and
within its bound) and names the runs that fail it; :func:`compare_sweeps` puts the
worst final error, RMS error over the last 10 s, control effort and chattering of
the two sweeps side by side; :func:`certificate_markdown` writes both as a report.
These are pure functions of :class:`~quasivel.studies.sweep_results.SweepTable` rows.

:func:`write_baseline_scenario` writes the scenario without ``beta`` (the sweep to
compare with) and :func:`run_certificate` runs both sweeps and writes the report
(``quasivel certificate``).
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import features
from ..errors import ConfigError

__all__ = ["DEFAULT_TOLERANCE", "COMPARED_METRICS", "Failure", "Verdict", "Comparison", "check_convergence",
           "compare_sweeps", "certificate_markdown", "write_baseline_scenario", "run_certificate"]

#: Bound on ``max |s_xi_i|`` over the last 10 s on an axis without a boundary layer (``phi_i = 0``,
#: the sign function), in the units of ``s_xi``: the theorem promises 0, the sampled law chatters.
DEFAULT_TOLERANCE = 0.05

#: Per-axis metrics of the side-by-side table: (column name of the sweep, title, |.| first).
#: ``max_abs_tau`` is the control effort a sweep records (the peak applied force);
#: ``tau_variation`` the chattering measure ``sum_k |tau_k - tau_(k-1)| / T``.
COMPARED_METRICS = (
    ("final_error", "worst |error| at t_final", True),
    ("rms_last_10s", "worst RMS error, last 10 s", False),
    ("max_abs_tau", "control effort: worst max |tau|", False),
    ("saturated_fraction", "worst fraction of steps saturated", False),
    ("tau_variation", "chattering: worst tau_variation", False),
    ("max_abs_s_xi_last_10s", "worst max |s_xi|, last 10 s", False),
)


@dataclass(frozen=True)
class Failure:
    """One run that does not meet the verdict.

    Attributes
    ----------
    sample : int
        The plant index of the sweep.
    why : str
        What fails: its status, or the axis and the value beyond its bound.
    """

    sample: int
    why: str


@dataclass(frozen=True, eq=False)
class Verdict:
    """What the theorem of Sec. 3.2 promises, checked over one controller's runs of a sweep.

    Attributes
    ----------
    controller : str
    runs : int
        Runs that were simulated (``invalid`` draws excluded: they are not vehicles).
    invalid : int
        Draws that were not valid vehicles.
    bound : ndarray, shape (n,)
        The bound on ``max |s_xi_i|`` over the last 10 s: ``phi_i``, or the tolerance where ``phi_i = 0``.
    z_bound : ndarray, shape (n,), or None
        The bound on ``max |z_i|`` (the divergence bound), if given.
    worst_s_xi, worst_z : ndarray, shape (n,)
        The largest ``max |s_xi_i|`` (last 10 s) and ``max |z_i|`` over the ``ok`` runs (nan: none).
    failures : tuple of Failure
        Every run that fails, by sample.
    """

    controller: str
    runs: int
    invalid: int
    bound: np.ndarray
    z_bound: np.ndarray | None
    worst_s_xi: np.ndarray
    worst_z: np.ndarray
    failures: tuple

    @property
    def holds(self) -> bool:
        """True when there are runs and every one is ``ok`` and converged."""
        return self.runs > 0 and not self.failures


def _axis_bound(boundary_layer, tolerance: float, n: int) -> np.ndarray:
    phi = np.zeros(n) if boundary_layer is None else np.broadcast_to(np.asarray(boundary_layer, float), (n,))
    return np.where(phi > 0, phi, float(tolerance))


def check_convergence(table, *, boundary_layer=None, tolerance: float = DEFAULT_TOLERANCE, z_bound=None,
                      controller: str | None = None) -> Verdict:
    """The verdict of (37) over a sweep: every run ``ok``, ``s_xi`` in the boundary layer, ``z`` bounded.

    A run passes when its status is ``ok`` and, on every axis i,
    ``max |s_xi_i|`` over the last 10 s is at most ``phi_i`` (``tolerance`` where
    ``phi_i`` is 0 or not given) and ``max |z_i|`` is finite (and at most ``z_bound_i``).

    Parameters
    ----------
    table : SweepTable
        From :func:`quasivel.studies.sweep_results.read_sweep`.
    boundary_layer : float or array_like, shape (n,), optional
        ``phi`` of the law (``[controller] boundary_layer``); None or 0: the sign function.
    tolerance : float
        The bound on ``max |s_xi_i|`` where ``phi_i = 0`` (units of ``s_xi``), > 0.
    z_bound : array_like, shape (n,), optional
        Bound on ``max |z_i|`` (m, rad), e.g. the divergence bound of the scenario.
    controller : str, optional
        A law of the sweep; default its first.

    Returns
    -------
    Verdict
    """
    if not np.isfinite(tolerance) or tolerance <= 0:
        raise ConfigError(f"must be a number > 0, got {tolerance!r}", key="tolerance")
    name = table.controllers[0] if controller is None else controller
    if name not in table.controllers:
        raise ConfigError(f"the sweep has no controller '{name}' (it has {', '.join(table.controllers)})",
                          key="controller")
    n = int(table.meta["dof"])
    bound = _axis_bound(boundary_layer, tolerance, n)
    zb = None if z_bound is None else np.broadcast_to(np.asarray(z_bound, float), (n,)).copy()
    labels = table.labels
    rows = np.flatnonzero(table.mask(name) & (table.status != "invalid"))
    failures = []
    for r in rows:
        sample, status = int(table.sample[r]), str(table.status[r])
        if status != "ok":
            reason = table.reason[r]
            failures.append(Failure(sample, f"{status}" + (f" ({reason})" if reason else "")))
            continue
        s_xi = table.metrics["max_abs_s_xi_last_10s"][r]
        z = table.metrics["max_abs_z"][r]
        why = []
        for i in range(n):
            if not s_xi[i] <= bound[i]:  # nan fails too
                why.append(f"max |s_xi_{labels[i]}| = {s_xi[i]:.4g} > {bound[i]:.4g}")
            if not np.isfinite(z[i]) or (zb is not None and z[i] > zb[i]):
                why.append(f"max |z_{labels[i]}| = {z[i]:.4g}" + ("" if zb is None else f" > {zb[i]:.4g}"))
        if why:
            failures.append(Failure(sample, "; ".join(why)))
    ok = table.mask(name, "ok")

    def worst(m):
        v = table.metrics[m][ok]
        return np.full(n, np.nan) if not ok.any() else np.nanmax(np.abs(v), axis=0)

    return Verdict(name, int(rows.size), int(np.sum(table.mask(name, "invalid"))), bound, zb,
                   worst("max_abs_s_xi_last_10s"), worst("max_abs_z"), tuple(failures))


@dataclass(frozen=True, eq=False)
class Comparison:
    """The worst value per axis of :data:`COMPARED_METRICS` over the ``ok`` runs of two sweeps.

    Attributes
    ----------
    labels : tuple of str
    robust, baseline : dict of str to ndarray, shape (n,)
        Metric name to its worst (largest, of ``|.|`` for ``final_error``) value per axis;
        nan where no run is ``ok``.
    """

    labels: tuple
    robust: dict
    baseline: dict


def _worst_per_axis(table, controller: str | None) -> dict:
    name = table.controllers[0] if controller is None else controller
    ok = table.mask(name, "ok")
    n = int(table.meta["dof"])
    out = {}
    for m, _title, absolute in COMPARED_METRICS:
        v = table.metrics[m][ok]
        v = np.abs(v) if absolute else v
        with np.errstate(all="ignore"):
            out[m] = np.full(n, np.nan) if not ok.any() else np.nanmax(np.where(np.isnan(v), -np.inf, v), axis=0)
        out[m] = np.where(np.isneginf(out[m]), np.nan, out[m])
    return out


def compare_sweeps(robust, baseline, *, controller: str | None = None) -> Comparison:
    """The side-by-side numbers of the certificate: the sweep with beta and the sweep without.

    Parameters
    ----------
    robust, baseline : SweepTable
        The sweep of the scenario with ``beta`` and of the same scenario without it,
        over the same box (same SPEC, seed, dt and t_final: checked).
    controller : str, optional
        A law of both sweeps; default each one's first.

    Returns
    -------
    Comparison
    """
    for key in ("spec", "seed", "dt", "t_final", "dof"):
        a, b = robust.meta.get(key), baseline.meta.get(key)
        if a != b:
            raise ConfigError(f"the two sweeps differ: {key} is {a!r} with beta, {b!r} without; the certificate "
                              "compares the same box, seed, dt and t_final", key=key)
    return Comparison(robust.labels, _worst_per_axis(robust, controller), _worst_per_axis(baseline, controller))


def _g(x: float) -> str:
    return "-" if not np.isfinite(x) else f"{x:.3g}"


def _verdict_lines(v: Verdict, labels, what: str, max_listed: int) -> list[str]:
    if v.runs == 0:
        head = f"**{what}: no runs** (every draw invalid, or an empty sweep)."
    elif v.holds:
        head = f"**{what}: holds.** All {v.runs} runs are `ok` and converged."
    else:
        head = f"**{what}: fails in {len(v.failures)} of {v.runs} runs.**"
    L = [head, "", "| axis | bound on max \\|s_xi\\| | worst max \\|s_xi\\|, last 10 s | worst max \\|z\\| | bound on \\|z\\| |",
         "|---|---:|---:|---:|---:|"]
    for i, lab in enumerate(labels):
        zb = "-" if v.z_bound is None else _g(v.z_bound[i])
        L.append(f"| {lab} | {_g(v.bound[i])} | {_g(v.worst_s_xi[i])} | {_g(v.worst_z[i])} | {zb} |")
    if v.failures:
        L += ["", f"Runs that fail (sample: why){'' if len(v.failures) <= max_listed else f', the first {max_listed}'}:",
              ""]
        L += [f"- {f.sample}: {f.why}" for f in v.failures[:max_listed]]
    if v.invalid:
        L += ["", f"{v.invalid} draws are not valid vehicles (not run, not counted)."]
    return L


def certificate_markdown(verdict: Verdict, comparison: Comparison, *, baseline_verdict: Verdict | None = None,
                         meta: dict | None = None, files: tuple | None = None, boundary_layer=None,
                         max_listed: int = 20) -> str:
    """The certificate as Markdown: the verdict, its failures, and the two sweeps side by side.

    Parameters
    ----------
    verdict : Verdict
        Of the sweep with beta (:func:`check_convergence`).
    comparison : Comparison
        From :func:`compare_sweeps`.
    baseline_verdict : Verdict, optional
        The same check on the sweep without beta (for information: the theorem says nothing of it).
    meta : dict, optional
        The ``meta`` table of the sweep with beta (scenario, SPEC, seed, dt, t_final).
    files : tuple of (str, str), optional
        The two sweep files, with beta and without.
    boundary_layer : array_like, optional
        ``phi`` of the law, for the header.
    max_listed : int
        Failing runs listed at most.

    Returns
    -------
    str
    """
    L = ["# Certificate of (37): the robust term against the same sweep without it", ""]
    if meta:
        phi = "none (the sign function)" if boundary_layer is None or not np.any(np.asarray(boundary_layer) > 0) \
            else "[" + ", ".join(_g(x) for x in np.broadcast_to(np.asarray(boundary_layer, float),
                                                                 (len(comparison.labels),))) + "]"
        L += [f"Scenario `{meta.get('scenario')}`, box `{meta.get('spec')}`, seed {meta.get('seed')}, "
              f"dt {float(meta['dt']):g} s, t_final {float(meta['t_final']):g} s; boundary layer phi = {phi}.", ""]
    if files:
        L += [f"Sweep with beta: `{files[0]}`; without beta: `{files[1]}` (`quasivel sweep-report FILE` for "
              "the full report of each).", ""]
    L += ["## Verdict", "",
          "Herman & Adamski (2017), Sec. 3.2: with `beta_i >= |delta_i|` on the states the loop visits, every "
          "plant of the box converges: max |s_xi_i| over the last 10 s within the boundary layer phi_i (the "
          "stated tolerance where phi_i = 0) and z bounded (finite, within the bound). Saturation of tau "
          "(tau_max) is outside the theorem.", ""]
    L += _verdict_lines(verdict, comparison.labels, "With beta", max_listed)
    if baseline_verdict is not None:
        L += ["", "The same check on the sweep without beta (the theorem promises nothing there):", ""]
        L += _verdict_lines(baseline_verdict, comparison.labels, "Without beta", max_listed)
    L += ["", "## With beta / without beta", "",
          "Worst value over the `ok` runs, per axis, `with / without` (units: m/s or rad/s for errors and "
          "s_xi; N or N m for tau; N/s or N m/s for tau_variation).", "",
          "| axis | " + " | ".join(title.replace("|", "\\|") for _m, title, _a in COMPARED_METRICS) + " |",
          "|---|" + "---:|" * len(COMPARED_METRICS)]
    for i, lab in enumerate(comparison.labels):
        cells = [f"{_g(comparison.robust[m][i])} / {_g(comparison.baseline[m][i])}" for m, _t, _a in COMPARED_METRICS]
        L.append(f"| {lab} | " + " | ".join(cells) + " |")
    return "\n".join(L) + "\n"


# ----------------------------------------------------------------------------- files and runs
def write_baseline_scenario(source, out) -> Path:
    """The scenario file ``source`` without the robust term: ``beta`` and ``boundary_layer`` removed.

    Everything else is kept (tomlkit, comments included): the ``[uncertainty]`` box, so
    that its sweep draws the same plants; ``name`` gets the suffix ``_nobeta``; ``vehicle``
    and ``[controller] model`` are rewritten to resolve from the new folder.

    Parameters
    ----------
    source : str or Path
        A scenario file whose ``[controller]`` has ``beta``.
    out : str or Path
        The file to write (its folder is created).

    Returns
    -------
    Path
        ``out``.
    """
    import tomlkit

    from .tune_cli import portable_vehicle

    src, out = Path(source), Path(out)
    text = src.read_text(encoding="utf-8")
    data = tomllib.loads(text)
    doc = tomlkit.parse(text)
    out_dir = out.absolute().parent
    name = str(data.get("name") or src.stem)
    doc["name"] = name.removesuffix("_robust") + "_nobeta"
    doc["vehicle"] = portable_vehicle(data["vehicle"], src.parent, out_dir)
    table = doc["controller"]
    if "model" in table:
        table["model"] = portable_vehicle(data["controller"]["model"], src.parent, out_dir)
    for k in ("beta", "boundary_layer"):
        if k in table:
            del table[k]
    header = f"# Written by `quasivel certificate` from {src}: the same scenario without beta and boundary_layer.\n"
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(header + tomlkit.dumps(doc), encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"cannot write the scenario without beta to {out}: {exc.strerror or exc}") from None
    return out


def _z_bound(scenario, t_final: float) -> np.ndarray:
    """The divergence bound on ``|z|`` of the scenario's loop (:class:`~quasivel.sim.simulate.DivergenceBounds`)."""
    from ..sim.simulate import DivergenceBounds

    n = scenario.plant.dof
    x0 = np.concatenate([np.broadcast_to(np.asarray(scenario.options.get(k) if scenario.options.get(k) is not None
                                                    else 0.0, float), (n,)) for k in ("eta0", "nu0", "z0")])
    return DivergenceBounds.for_loop(scenario.plant, scenario.controller, scenario.reference, x0, t_final).z


def run_certificate(scenario, samples: int, seed: int, out_dir, *, dt=None, t_final=None, workers: int = 1,
                    tolerance: float = DEFAULT_TOLERANCE, progress: bool = False) -> tuple:
    """Run the certificate: the sweep of ``scenario`` (with beta) and of it without beta, and the report.

    Writes ``out_dir/nobeta.toml`` (:func:`write_baseline_scenario`), ``out_dir/robust.sqlite``
    and ``out_dir/nobeta.sqlite`` (both resumable: run again to add samples or to only
    rewrite the report) and ``out_dir/certificate.md``.

    Parameters
    ----------
    scenario : str or Path
        A scenario file with ``[controller] beta`` and an ``[uncertainty]`` box (as
        ``quasivel robust-bound`` writes).
    samples, seed : int
        As for :func:`quasivel.studies.sweep.run_sweep`, the same for both sweeps.
    out_dir : str or Path
        Created if needed.
    dt, t_final : float, optional
        RK4 step and horizon (s); default the scenario's.
    workers : int
        Local worker processes.
    tolerance : float
        Bound on ``max |s_xi_i|`` where ``phi_i = 0`` (:func:`check_convergence`).
    progress : bool
        Progress bars on a terminal.

    Returns
    -------
    (Verdict, Comparison, Path)
        The verdict of the sweep with beta, the comparison and ``certificate.md``.
    """
    from ..sim.scenarios import load_scenario
    from .sweep import run_sweep
    from .sweep_results import read_sweep

    sc = load_scenario(scenario)
    features.check("certificate", sc)
    beta = sc.controller.beta
    if beta is None or not np.any(beta > 0):
        raise ConfigError("the scenario has no beta of (37) in [controller]; write one with "
                          "`quasivel robust-bound SCENARIO --out FILE.toml`", source=str(scenario), key="beta")
    if sc.uncertainty is None:
        raise ConfigError("the scenario has no [uncertainty] box; the certificate sweeps the box the bound was "
                          "computed for (`quasivel robust-bound` writes it)", source=str(scenario), key="uncertainty")
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ConfigError("is a file; give a folder for the certificate", source=str(out))
    plain = write_baseline_scenario(sc.source, out / "nobeta.toml")
    files = (out / "robust.sqlite", out / "nobeta.sqlite")
    for src, f in zip((sc.source, plain), files):  # absolute: the files record it, for re-simulation from anywhere
        run_sweep(Path(src).absolute(), samples, seed, None, f, dt=dt, t_final=t_final, workers=workers,
                  progress=progress)
    robust, base = read_sweep(files[0]), read_sweep(files[1])
    zb = _z_bound(sc, float(robust.meta["t_final"]))
    phi = sc.controller.boundary_layer
    verdict = check_convergence(robust, boundary_layer=phi, tolerance=tolerance, z_bound=zb)
    plain_verdict = check_convergence(base, boundary_layer=phi, tolerance=tolerance, z_bound=zb)
    comparison = compare_sweeps(robust, base)
    path = out / "certificate.md"
    path.write_text(certificate_markdown(verdict, comparison, baseline_verdict=plain_verdict, meta=robust.meta,
                                         files=tuple(p.name for p in files), boundary_layer=phi), encoding="utf-8")
    return verdict, comparison, path
