"""``quasivel sweep`` and ``quasivel sweep-report``: Monte Carlo robustness sweeps from the shell.

``sweep`` runs :func:`quasivel.studies.sweep.run_sweep` into a SQLite file (resumable);
``sweep-report`` reads such a file and writes ``report.md`` with error
envelopes, metric histograms and the worst runs. The report writer,
:func:`write_sweep_report`, takes the file only: it re-simulates the runs the
envelopes need and never changes the database.

Both commands are registered on the main group in :mod:`quasivel.cli`, whose
group turns a :class:`~quasivel.errors.QuasivelError` or ``OSError`` into one
line on stderr and exit code 2.
"""

from __future__ import annotations

import signal
import sys
from pathlib import Path
from typing import TYPE_CHECKING

import click

from ..errors import ConfigError

if TYPE_CHECKING:  # numpy, matplotlib and the sweep engine load when a command runs, not with the CLI (--help)
    import numpy as np
    from matplotlib.figure import Figure

    from .sweep_results import SweepTable

__all__ = ["sweep", "sweep_report", "certificate", "write_sweep_report", "HISTOGRAM_METRICS"]

_positive = click.FloatRange(min=0.0, min_open=True)
EXIT_INTERRUPTED = 130
#: Exit code of ``quasivel certificate`` when the verdict fails (the files and the report are written).
EXIT_CERTIFICATE_FAILS = 1
#: ``certificate.DEFAULT_TOLERANCE``, written out so that ``--help`` imports no numpy (a test holds them equal).
DEFAULT_TOLERANCE = 0.05

#: Per-axis metrics drawn as histograms (``final_error`` as its absolute value).
HISTOGRAM_METRICS = ("rms_last_10s", "final_error", "iae", "max_abs_tau", "saturated_fraction")
_UNITS = {6: ("m/s", "m/s", "m/s", "rad/s", "rad/s", "rad/s"), 3: ("m/s", "m/s", "rad/s")}
_TAU_UNITS = {6: ("N", "N", "N", "N m", "N m", "N m"), 3: ("N", "N", "N m")}


class _Count(click.ParamType):
    """A whole number >= 1, also in scientific notation (``1e6``)."""

    name = "integer"

    def convert(self, value, param, ctx):
        try:
            n = int(value)
        except (TypeError, ValueError):
            try:
                f = float(value)
                n = int(f) if f.is_integer() else None
            except (TypeError, ValueError, OverflowError):
                n = None
        if n is None or n < 1:
            self.fail(f"{value!r} is not a whole number >= 1 (e.g. 2000 or 1e6)", param, ctx)
        return n


# ----------------------------------------------------------------------------- commands
@click.command()
@click.argument("scenario")
@click.option("--samples", type=_Count(), required=True, help="Number of sampled plants (e.g. 2000 or 1e6).")
@click.option("--seed", type=click.IntRange(min=0), required=True,
              help="Seed; sample i draws from numpy.random.default_rng([seed, i]).")
@click.option("--uncertainty", "spec", metavar="SPEC",
              help="key=range[:uniform|normal],... (e.g. mass=0.2,added_mass=0.3:normal,damping=50%), "
                   "'none', 'default', or a TOML file with an [uncertainty] table. "
                   "Default: the scenario file's [uncertainty] table, else the default SPEC.")
@click.option("--dt", type=_positive, help="RK4 step (s), overrides the scenario.")
@click.option("--t-final", type=_positive, help="Horizon (s), overrides the scenario.")
@click.option("--workers", type=click.IntRange(min=1), default=1, show_default=True,
              help="Local worker processes.")
@click.option("--cluster", metavar="tcp://HOST:PORT", help="Dask scheduler to send the chunks to.")
@click.option("--controllers", metavar="a,b", help="Run every sample under each of these laws (scenario gains).")
@click.option("--around", type=click.Choice(["plant", "model"]),
              help="Draw the plants around the scenario's plant or its controller's model "
                   "(default: the SPEC's 'around', else the plant).")
@click.option("--chunk-size", type=click.IntRange(min=1), default=64, show_default=True,
              help="Samples per work item and per database transaction.")
@click.option("--out", "out", type=click.Path(dir_okay=False, path_type=Path), required=True,
              help="SQLite file, created or resumed.")
def sweep(scenario, samples, seed, spec, dt, t_final, workers, cluster, controllers, around, chunk_size, out):
    """Monte Carlo sweep of SCENARIO over uncertain plant parameters, into a SQLite file.

    Running the same command again resumes: finished runs are skipped, a larger
    --samples adds runs. A file from a sweep with another scenario, SPEC, seed,
    dt, t_final or controllers, or written by other code or on another CPU, is
    refused; so is a file another sweep is writing. See docs/sweeps.md.
    """
    from .sweep import run_sweep

    def terminate(signum, frame):  # SIGTERM as Ctrl-C: the file is checkpointed and its lock removed
        raise KeyboardInterrupt

    try:
        previous = signal.signal(signal.SIGTERM, terminate)
    except ValueError:  # not the main thread
        previous = None
    try:
        s = run_sweep(scenario, samples, seed, spec, out, dt=dt, t_final=t_final, workers=workers,
                      cluster=cluster, chunk_size=chunk_size, progress=True, controllers=controllers,
                      around=around)
    except KeyboardInterrupt:
        click.echo(f"quasivel: interrupted; finished chunks are saved in {out}; run the same command to resume",
                   err=True)
        sys.exit(EXIT_INTERRUPTED)
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
    counts = ", ".join(f"{k} {v}" for k, v in sorted(s.status_counts.items()))
    click.echo(f"{s.samples} samples x {','.join(s.controllers)}: {s.new_runs} new runs; "
               f"file holds {s.samples_in_file} samples ({counts}); wrote {s.path}")


@click.command(name="sweep-report")
@click.argument("results", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--out", "out", type=click.Path(file_okay=False, path_type=Path), required=True,
              help="Output directory (created).")
@click.option("--max-runs", type=click.IntRange(min=0), default=200, show_default=True,
              help="Runs re-simulated per controller for the error envelopes.")
@click.option("--worst", type=click.IntRange(min=0), default=10, show_default=True,
              help="Worst runs listed per controller.")
def sweep_report(results, out, max_runs, worst):
    """Envelopes, histograms and worst runs of the sweep in RESULTS, into OUT/report.md.

    Also OUT/report.html: the tables (the certificate metrics among them) and interactive
    envelopes and histograms, in one file that needs no network.
    """
    path = write_sweep_report(results, out, max_runs=max_runs, worst=worst)
    click.echo(f"wrote {path}")


@click.command()
@click.argument("scenario")
@click.option("--samples", type=_Count(), required=True, help="Number of sampled plants of the box.")
@click.option("--seed", type=click.IntRange(min=0), required=True, help="Seed of the draws (both sweeps).")
@click.option("--dt", type=_positive, help="RK4 step (s), overrides the scenario.")
@click.option("--t-final", type=_positive, help="Horizon (s), overrides the scenario.")
@click.option("--workers", type=click.IntRange(min=1), default=1, show_default=True, help="Local worker processes.")
@click.option("--tolerance", type=_positive, default=DEFAULT_TOLERANCE, show_default=True,
              help="Bound on max |s_xi_i| over the last 10 s on an axis without a boundary layer.")
@click.option("--out", "out", type=click.Path(path_type=Path), required=True,
              help="Folder: nobeta.toml, robust.sqlite, nobeta.sqlite, certificate.md.")
def certificate(scenario, samples, seed, dt, t_final, workers, tolerance, out):
    """The certificate of (37): sweep SCENARIO (with beta) and the same scenario without beta over its box.

    SCENARIO is a file with [controller] beta and an [uncertainty] box, as
    `quasivel robust-bound` writes. The verdict (every run ok, max |s_xi| over the
    last 10 s within the boundary layer, z bounded) and the two sweeps side by side
    go to OUT/certificate.md. Running it again resumes both sweeps. Exit code 1
    when the verdict fails. See docs/robustness.md.
    """
    from .certificate import run_certificate

    try:
        v, _cmp, path = run_certificate(scenario, samples, seed, out, dt=dt, t_final=t_final, workers=workers,
                                        tolerance=tolerance, progress=True)
    except KeyboardInterrupt:
        click.echo(f"quasivel: interrupted; finished chunks are saved in {out}; run the same command to resume",
                   err=True)
        sys.exit(EXIT_INTERRUPTED)
    if v.holds:
        state = f"holds: all {v.runs} runs with beta ok and converged"
    else:
        first = ", ".join(str(f.sample) for f in v.failures[:5]) + (", ..." if len(v.failures) > 5 else "")
        state = f"fails in {len(v.failures)} of {v.runs} runs with beta (samples {first})"
    click.echo(f"certificate {state}; wrote {path}")
    if not v.holds:
        sys.exit(EXIT_CERTIFICATE_FAILS)


# ----------------------------------------------------------------------------- the report
def write_sweep_report(results, out_dir, *, max_runs: int = 200, worst: int = 10) -> Path:
    """Write ``report.md``, its PNG figures and ``report.html`` for a sweep file into ``out_dir``.

    Figures: ``error_envelopes.png`` (median and 5-95 % band of ``nu_d - nu``
    over up to ``max_runs`` re-simulated ``ok`` runs per controller),
    ``hist_<metric>.png`` for :data:`HISTOGRAM_METRICS` and ``hist_lyapunov.png``.
    Several controllers are drawn over each other and tabulated side by side.

    Parameters
    ----------
    results : str or Path
        A sweep file of :func:`quasivel.studies.sweep.run_sweep`; it is only read.
    out_dir : str or Path
        Created if needed; files of the same names are replaced.
    max_runs : int
        Runs re-simulated per controller for the envelopes (0: no envelopes).
    worst : int
        Worst runs listed per controller.

    Returns
    -------
    Path
        ``out_dir/report.md``.

    Raises
    ------
    ConfigError
        ``results`` is missing, not SQLite, or not a sweep file.
    OSError
        ``out_dir`` cannot be created or written.
    """
    import numpy as np
    from .sweep_results import error_envelopes, read_sweep

    table = read_sweep(results)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    n = int(table.meta["dof"])
    envelopes, note = {}, None
    if max_runs > 0 and np.any(table.status == "ok"):
        try:
            envelopes = error_envelopes(table, max_runs=max_runs)
        except ConfigError as exc:
            note = f"Error envelopes skipped: {exc}"
    figures = []
    if envelopes:
        figures.append(("Velocity errors: median and 5-95 % band", _save(_plot_envelopes(envelopes, table, n),
                                                                          out / "error_envelopes.png")))
    for m in HISTOGRAM_METRICS:
        fig = _plot_histograms(table, m, n)
        if fig is not None:
            figures.append((_metric_title(m), _save(fig, out / f"hist_{m}.png")))
    fig = _plot_lyapunov(table)
    if fig is not None:
        figures.append(("Lyapunov function L (30)", _save(fig, out / "hist_lyapunov.png")))
    path = out / "report.md"
    path.write_text(_markdown(table, envelopes, note, figures, worst, Path(results)))
    _write_html(table, envelopes, note, out / "report.html")
    return path


def _write_html(table: SweepTable, envelopes: dict, note: str | None, path: Path) -> Path:
    """``report.html``: the tables of report.md (the certificate metrics when the file has them) and
    interactive envelopes and histograms (:func:`quasivel.io.html.write_sweep_page`)."""
    import numpy as np
    from ..io.html import write_sweep_page

    n = int(table.meta["dof"])
    names = table.controllers
    outcomes = ["| status | " + " | ".join(names) + " |", "|---|" + "---:|" * len(names)]
    for st in ("ok", "diverged", "singular", "invalid"):
        outcomes.append(f"| {st} | " + " | ".join(str(int(np.sum(table.mask(c, st)))) for c in names) + " |")
    tables = {"Outcomes": outcomes,
              "RMS velocity error over the last 10 s (ok runs)": _distribution_table(table, "rms_last_10s"),
              "|Velocity error| at t_final (ok runs)": _distribution_table(table, "final_error")}
    certificate = {"max_abs_s_xi_last_10s": "Certificate of (37): max |s_xi| over the last 10 s",
                   "max_abs_z": "Certificate of (37): max |z| over the run",
                   "tau_variation": "Certificate of (37): chattering, total variation of tau per second"}
    for m, title in certificate.items():
        if m in table.metrics:
            tables[title] = _distribution_table(table, m)
    histograms = []
    for m in HISTOGRAM_METRICS:
        per = {c: _values(table, m, c) for c in names}
        if any(np.isfinite(v).any() for v in per.values()):
            units = _TAU_UNITS[n] if m == "max_abs_tau" else ("-",) * n if m == "saturated_fraction" else _UNITS[n]
            histograms.append((m, _metric_title(m), per, units))
    for m in ("final_lyapunov", "max_lyapunov"):
        per = {c: table.metrics[m][table.mask(c, "ok")] for c in names}
        if any(np.isfinite(v).any() for v in per.values()):
            histograms.append((m, f"{m} (Lyapunov function L (30))", per, ("J",)))
    return write_sweep_page(path, table, envelopes, tables, histograms, note)


def _save(fig: Figure, path: Path) -> Path:
    fig.savefig(path, dpi=100)
    return path


def _metric_title(m: str) -> str:
    return {"rms_last_10s": "RMS velocity error over the last 10 s", "final_error": "|velocity error| at t_final",
            "iae": "IAE (integral of |error|)", "max_abs_tau": "max |tau| (applied)",
            "saturated_fraction": "fraction of steps saturated"}.get(m, m)


def _values(table: SweepTable, m: str, controller: str) -> np.ndarray:
    """The metric over the ok runs of one controller (``final_error`` as |.|)."""
    import numpy as np
    v = table.metrics[m][table.mask(controller, "ok")]
    return np.abs(v) if m == "final_error" else v


def _figure(**kw) -> Figure:
    """A figure on the Agg canvas, outside pyplot's global state."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(**kw)
    FigureCanvasAgg(fig)
    return fig


def _grid(n: int):
    rows, cols = (2, 3) if n == 6 else (1, 3)
    fig = _figure(figsize=(11, 3.3 * rows))
    axes = fig.subplots(rows, cols, squeeze=False).ravel()
    return fig, axes


def _plot_envelopes(envelopes: dict, table: SweepTable, n: int) -> Figure:
    fig, axes = _grid(n)
    for k, (name, env) in enumerate(envelopes.items()):
        if env.runs == 0:
            continue
        color = f"C{k}"
        lo, mid, hi = env.values
        for i, ax in enumerate(axes[:n]):
            ax.fill_between(env.t, lo[:, i], hi[:, i], color=color, alpha=0.25, lw=0)
            ax.plot(env.t, mid[:, i], color=color, lw=1.2, label=f"{name} ({env.runs} runs)")
    for i, ax in enumerate(axes[:n]):
        ax.set_title(f"Δ{table.labels[i]} [{_UNITS[n][i]}]", fontsize=10)
        ax.grid(True, alpha=0.3)
        ax.axhline(0.0, color="k", lw=0.5)
    for ax in axes[-3:]:
        ax.set_xlabel("t [s]")
    axes[0].legend(fontsize=8, loc="upper right")
    fig.suptitle(f"{table.meta['scenario']}: nu_d - nu, median and 5-95 % band over runs", fontsize=11)
    fig.tight_layout()
    return fig


def _bins(data: list[np.ndarray]):
    import numpy as np
    allv = np.concatenate(data) if data else np.zeros(0)
    allv = allv[np.isfinite(allv)]
    if allv.size == 0:
        return None, False
    lo, hi = float(allv.min()), float(allv.max())
    if lo > 0 and hi / lo > 100:
        return np.geomspace(lo, hi, 41), True
    if hi == lo:
        lo, hi = lo - 0.5 * (abs(lo) or 1.0), hi + 0.5 * (abs(hi) or 1.0)
    return np.linspace(lo, hi, 41), False


def _plot_histograms(table: SweepTable, m: str, n: int) -> Figure | None:
    import numpy as np
    from matplotlib.ticker import MaxNLocator

    names = table.controllers
    per = {c: _values(table, m, c) for c in names}
    if not any(np.isfinite(v).any() for v in per.values()):
        return None
    fig, axes = _grid(n)
    units = _TAU_UNITS[n] if m == "max_abs_tau" else ("-",) * n if m == "saturated_fraction" else _UNITS[n]
    for i, ax in enumerate(axes[:n]):
        data = [per[c][:, i][np.isfinite(per[c][:, i])] for c in names]
        bins, log = _bins(data)
        if bins is None:
            continue
        for k, (c, d) in enumerate(zip(names, data)):
            ax.hist(d, bins=bins, histtype="step" if len(names) > 1 else "stepfilled", color=f"C{k}",
                    alpha=1.0 if len(names) > 1 else 0.6, lw=1.4, label=c)
        if log:
            ax.set_xscale("log")
        ax.set_title(f"{table.labels[i]} [{units[i]}]", fontsize=10)
        ax.yaxis.set_major_locator(MaxNLocator(integer=True))  # whole numbers of runs
        ax.grid(True, alpha=0.3)
    axes[0].set_ylabel("runs")
    if len(names) > 1:
        axes[0].legend(fontsize=8)
    fig.suptitle(f"{table.meta['scenario']}: {_metric_title(m)}, ok runs", fontsize=11)
    fig.tight_layout()
    return fig


def _plot_lyapunov(table: SweepTable) -> Figure | None:
    import numpy as np
    from matplotlib.ticker import MaxNLocator

    fig = _figure(figsize=(9, 3.3))
    axes = fig.subplots(1, 2)
    drawn = False
    for ax, m in zip(axes, ("final_lyapunov", "max_lyapunov")):
        data = [table.metrics[m][table.mask(c, "ok")] for c in table.controllers]
        data = [d[np.isfinite(d)] for d in data]
        bins, log = _bins(data)
        if bins is None:
            continue
        drawn = True
        for k, (c, d) in enumerate(zip(table.controllers, data)):
            ax.hist(d, bins=bins, histtype="step", color=f"C{k}", lw=1.4, label=c)
        if log:
            ax.set_xscale("log")
        ax.set_title(f"{m} [J]", fontsize=10)
        ax.yaxis.set_major_locator(MaxNLocator(integer=True))
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    return fig if drawn else None


# ----------------------------------------------------------------------------- markdown
def _fmt(x: float) -> str:
    import numpy as np
    return "-" if not np.isfinite(x) else f"{x:.3g}"


def _params_text(params: dict) -> str:
    """``mass ×1.041; r_g +[0.010 -0.020 0.000] m; added_mass ×[1.07 0.82 - ...]`` (``-``: a zero entry)."""
    from ..model.uncertainty import ABSOLUTE

    def nums(xs, digits):
        return " ".join("-" if x is None else f"{x:.{digits}f}" for x in xs)

    out = []
    for k, v in params.items():
        if isinstance(v, float):
            out.append(f"{k} ×{v:.3f}")
        elif k in ABSOLUTE:
            out.append(f"{k} +[{nums(v, 3)}] m")
        elif v and isinstance(v[0], list):
            out.append(f"{k} ×diag[{nums([v[i][i] for i in range(len(v))], 2)}] (full matrix in the file)")
        else:
            out.append(f"{k} ×[{nums(v, 2)}]")
    return "; ".join(out) if out else "nominal"


#: Units of the certificate's metrics in the report: the chattering measure, |s_xi| and |z|.
_METRIC_UNITS = {"tau_variation": {6: ("N/s",) * 3 + ("N m/s",) * 3, 3: ("N/s", "N/s", "N m/s")},
                 "max_abs_z": {6: ("m",) * 3 + ("rad",) * 3, 3: ("m", "m", "rad")}}


def _distribution_table(table: SweepTable, m: str) -> list[str]:
    import numpy as np
    names = table.controllers
    n = int(table.meta["dof"])
    units = _METRIC_UNITS.get(m, {}).get(n, _UNITS[n])
    head = "| axis | " + " | ".join(f"{c} median | {c} 95 % | {c} max" for c in names) + " |"
    lines = [head, "|---|" + "---:|" * (3 * len(names))]
    for i in range(n):
        cells = []
        for c in names:
            v = _values(table, m, c)[:, i]
            v = v[np.isfinite(v)]
            cells += [_fmt(np.median(v)), _fmt(np.quantile(v, 0.95)), _fmt(v.max())] if v.size else ["-"] * 3
        lines.append(f"| {table.labels[i]} [{units[i]}] | " + " | ".join(cells) + " |")
    return lines


def _worst_rows(table: SweepTable, controller: str, k: int) -> list[tuple[float, int]]:
    """(score, row) of the k worst runs: failed runs first, then max_j rms_j / median_j."""
    import numpy as np
    rms = table.metrics["rms_last_10s"]
    ok = table.status == "ok"
    med = np.nanmedian(rms[ok], axis=0) if ok.any() else np.ones(rms.shape[1])
    med = np.where(med > 0, med, 1.0)
    scored = []
    for r in np.flatnonzero(table.mask(controller) & (table.status != "invalid")):
        score = np.inf if table.status[r] != "ok" else float(np.nanmax(rms[r] / med))
        scored.append((score, int(r)))
    scored.sort(key=lambda sr: (-sr[0], table.sample[sr[1]]))
    return scored[:k]


def _markdown(table: SweepTable, envelopes: dict, note: str | None, figures: list, worst: int,
              results: Path) -> str:
    import numpy as np

    from ..model.uncertainty import parse_spec

    meta = table.meta
    names = table.controllers
    n = int(meta["dof"])
    samples = int(np.unique(table.sample).size) if len(table) else 0
    spec_text = parse_spec(meta["spec"]).describe()
    L = [f"# Sweep report: {meta['scenario']}", "",
         f"Monte Carlo sweep in `{results}`: {samples} sampled plants, each run under "
         f"{', '.join(f'`{c}`' for c in names)} with the scenario's controller model (law (34) of "
         "Herman & Adamski 2017: the controller keeps the nominal M, C, D, g).", "",
         "| | |", "|---|---|",
         f"| scenario | `{meta['scenario']}` (`{meta.get('scenario_source', '')}`, sha256 "
         f"`{meta['scenario_sha256'][:12]}`) |",
         f"| uncertainty SPEC | `{meta['spec']}` ({spec_text}) |",
         f"| seed | {meta['seed']} (sample i: `numpy.random.default_rng([seed, i])`) |",
         f"| dt, t_final | {float(meta['dt']):g} s, {float(meta['t_final']):g} s |",
         f"| quasivel | {meta['quasivel_version']} |", "",
         "## Outcomes", "",
         "| status | " + " | ".join(names) + " |", "|---|" + "---:|" * len(names)]
    for st in ("ok", "diverged", "singular", "invalid"):
        L.append(f"| {st} | " + " | ".join(str(int(np.sum(table.mask(c, st)))) for c in names) + " |")
    L += ["", "`invalid`: the draw is not a valid vehicle (e.g. M not positive definite), nothing was run; "
          "`diverged`: a state or force became non-finite or left its divergence bound; `singular`: the pitch "
          "reached the +-90 deg singularity (the worst runs below say what stopped each run, and when).", ""]
    L += ["## RMS velocity error over the last 10 s", "", "Over the `ok` runs.", ""]
    L += _distribution_table(table, "rms_last_10s")
    L += ["", "## |Velocity error| at t_final", ""]
    L += _distribution_table(table, "final_error")
    L += ["", "## Convergence and chattering (the certificate of (37))", "",
          "Max |s_xi| over the last 10 s (`s_xi = Upsilon^-1 (nu~ + Lambda z)`, Upsilon = I for laws without one): "
          "with beta of (37) dominating the model errors it ends inside the boundary layer. Over the `ok` runs.", ""]
    L += _distribution_table(table, "max_abs_s_xi_last_10s")
    L += ["", "Max |z| over the run (z bounded):", ""]
    L += _distribution_table(table, "max_abs_z")
    L += ["", "The chattering measure, total variation of the applied tau per second "
          "(`sum_k |tau_k - tau_(k-1)| / T`), which the boundary layer trades against accuracy:", ""]
    L += _distribution_table(table, "tau_variation")
    L += ["", "## Error envelopes", ""]
    if envelopes:
        for c, env in envelopes.items():
            check = ("equal to the stored ones (relative 1e-9)" if env.mismatches == 0
                     else f"differ from the stored ones in {env.mismatches} runs")
            L.append(f"- `{c}`: {env.runs} re-simulated runs (the `ok` runs with the lowest sample indices, at "
                     f"most the `--max-runs` limit); their final errors are {check}.")
        L.append("")
    elif note:
        L += [note, ""]
    else:
        L += ["No envelopes (no `ok` runs, or `--max-runs 0`).", ""]
    for title, p in figures:
        L += [f"### {title}", "", f"![{title}]({p.name})", ""]
    L += ["## Worst runs", "",
          "Ranked by the score max_j rms_j / median_j: the RMS error over the last 10 s of the worst axis, "
          "relative to that axis's median over all `ok` runs (of all controllers), so it compares axes with "
          "different units. Runs that diverged or hit the singularity come first (score inf). Parameters: "
          "relative factors (×), offsets in m (+). `quasivel.studies.sweep_results.rerun(file, sample, controller)` "
          "re-simulates one.", ""]
    for c in names:
        rows = _worst_rows(table, c, worst)
        if not rows:
            continue
        L += [f"### `{c}`", "",
              "| rank | sample | status | score | " + " | ".join(f"rms {a}" for a in table.labels)
              + " | parameters |", "|---:|---:|---|---:|" + "---:|" * n + "---|"]
        for k, (score, r) in enumerate(rows, 1):
            rms = table.metrics["rms_last_10s"][r]
            status = f"{table.status[r]} ({table.reason[r]})" if table.status[r] != "ok" and table.reason[r] \
                else table.status[r]
            L.append(f"| {k} | {table.sample[r]} | {status} | {_fmt(score) if np.isfinite(score) else 'inf'} | "
                     + " | ".join(_fmt(x) for x in rms) + f" | {_params_text(table.params[r])} |")
        L.append("")
    invalid = np.flatnonzero(table.mask(names[0], "invalid"))
    if invalid.size:
        L += ["## Invalid samples", "", f"{invalid.size} samples are not valid vehicles. The first:", ""]
        for r in invalid[:5]:
            L.append(f"- sample {table.sample[r]}: {table.reason[r]} ({_params_text(table.params[r])})")
        L.append("")
    return "\n".join(L)
