"""Run outputs and the paper report: Cases 1-3 of Herman & Adamski (2017), Sec. 4.

:func:`write_run` writes one run's ``trajectory.csv``, ``summary.json`` and
figures; :func:`paper` runs the three built-in cases and writes ``report.md``,
checking every claim of Sec. 4 against the measured values.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..sim import metrics
from ..errors import SimulationError
from .plots import save_figures
from .style import PAPER_CASES
from ..sim.scenarios import Scenario, load_scenario
from ..sim.simulate import Result

__all__ = ["write_run", "paper", "Claim", "PaperReport", "CaseFailure", "evaluate_claims", "THRESHOLDS",
           "PAPER_CASES", "PAPER_CSV_PERIOD", "every_kth_sample"]

#: Sampling period (s) of the CSVs written by :func:`paper` unless ``log_every`` is given:
#: 10 ms, every 10th step at the paper's 1 ms (the claims are checked on every step).
PAPER_CSV_PERIOD = 0.01

#: Numerical reading of the paper's words (Sec. 4). "Near zero" for a linear
#: velocity error: below 5 % of the 1 m/s amplitude of (39); for an angular
#: error: below 5 % of the 0.1 rad/s amplitude of r_d. "Much reduced": the peak
#: after the time is below 20 % of the peak before it. "Comparable" forces:
#: peak ratios within a factor 2. "No overshoot": the error never crosses zero by
#: more than 2 % of its initial value (:func:`quasivel.sim.metrics.overshoot_of`).
#: Times "after about T s" are settling times (:func:`quasivel.sim.metrics.settling_time_of`).
THRESHOLDS = {
    "linear_near_zero": 0.05,  # m/s
    "angular_near_zero": 0.005,  # rad/s
    "much_reduced": 0.2,
    "comparable": 2.0,
    "overshoot": 0.02,
    "force_band": 20.0,  # N, "below 20 N"
    "short_time": 10.0,  # s, "after short time"
    "ty_peak": 100.0,  # N m, "maximal value over 100 Nm"
    "slack": 1.5,  # a time "about T" holds up to 1.5 T
}


def every_kth_sample(result: Result, k: int) -> Result:
    """The samples 0, k, 2k, ... of ``result`` and always its last one.

    On a log of every step this is exactly the log that ``log_every = k`` gives.

    Parameters
    ----------
    result : Result
        A logged run.
    k : int
        Keep every k-th sample (k >= 1; 1 returns ``result`` itself).
    """
    if k == 1:
        return result
    idx = np.arange(0, len(result.t), k)
    if len(result.t) and idx[-1] != len(result.t) - 1:
        idx = np.append(idx, len(result.t) - 1)
    return result.samples(idx, {"log_every": k * int(result.metadata.get("log_every", 1))})


def write_run(scenario: Scenario, out_dir, *, plots: bool = True, csv_every: int = 1, html: bool | None = None,
              formats=("csv",), **overrides):
    """Simulate ``scenario`` and write ``trajectory.csv``, ``summary.json`` and figures to ``out_dir``.

    With thruster allocation, ``summary.json`` also holds ``thrusters`` (per thruster: ``name``,
    ``f_min``, ``f_max``, ``peak_abs_thrust`` N, ``impulse`` = ∫|f| dt N s, ``integral_f_squared``
    N² s, ``time_saturated`` s, ``saturated_fraction``) and ``thruster_saturated_fraction`` (the
    fraction of the time any thruster is at a bound): :meth:`quasivel.Result.thruster_summary`;
    the figures then include ``thrust.png`` (f_i(t) with its bounds dashed).

    On a diverged run the samples logged before the failure are written first
    (finished work is kept), then the :class:`SimulationError` is re-raised.
    Returns ``(result, summary)``; ``summary.json`` and the figures come from
    every logged sample, ``trajectory.csv`` from every ``csv_every``-th.

    Parameters
    ----------
    scenario : Scenario
        What to simulate.
    out_dir : str or Path
        Output directory (created).
    plots : bool
        Write the PNG figures of :func:`quasivel.io.plots.save_figures` (the paper's three,
        ``quasi_velocity_energy.png`` and, with thrusters, ``thrust.png``).
    csv_every : int
        Write every k-th logged sample (and the last) to ``trajectory.csv``.
    html : bool, optional
        Write ``report.html`` (:func:`quasivel.io.html.write_run_page`: parameters and interactive
        figures in one self-contained file); default: as ``plots``.
    formats : sequence of str
        The trajectory files: ``trajectory.<format>`` for each of ``csv``, ``mat``, ``parquet``
        (:func:`quasivel.io.formats.write_trajectory`), all from the same ``csv_every``-th samples.
    **overrides
        ``dt``, ``t_final``, ``log_every``, ... of :meth:`Scenario.simulate`.
    """
    from .formats import write_trajectory

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    try:
        result = scenario.simulate(**overrides)
    except SimulationError as exc:
        if exc.partial is not None and len(exc.partial.t):
            write_trajectory(every_kth_sample(exc.partial, csv_every), out, formats)
            (out / "summary.json").write_text(
                json.dumps({"status": "diverged", "message": str(exc), "time": exc.time,
                            "quantity": exc.quantity}, indent=2)
            )
        raise
    summary = {"status": "ok", **metrics.summary(result, scenario.controller), **result.thruster_summary()}
    if result.eta_d is not None:
        from ..guidance.metrics import position_metrics

        summary["position"] = position_metrics(result.t, result.eta, result.eta_d, scenario.reference)
    write_trajectory(every_kth_sample(result, csv_every), out, formats)
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    if plots:
        save_figures(result, out, description=scenario.description)
        if result.eta_d is not None:
            from .guidance_plots import save_guidance_figures

            save_guidance_figures(result, scenario.reference, out, description=scenario.description)
    if plots if html is None else html:
        from .html import write_run_page

        write_run_page(out / "report.html", result, scenario, summary)
    return result, summary


# ----------------------------------------------------------------------------- claims
@dataclass(frozen=True)
class Claim:
    """One statement of the paper's Sec. 4 and what we measure for it.

    ``holds`` is True or False when the claim was checked, None when it was not
    (a case it needs diverged; ``measured`` then says which and when).
    """

    case: str
    claim: str
    measured: str
    holds: bool | None
    note: str = ""

    @property
    def checked(self) -> bool:
        """Whether the claim was checked (every case it needs finished)."""
        return self.holds is not None


@dataclass(frozen=True)
class CaseFailure:
    """How a case of :func:`paper` ended early: the simulated time, the quantity and the message."""

    time: float
    quantity: str
    message: str


@dataclass(frozen=True, eq=False)
class PaperReport:
    """What :func:`paper` produced.

    Attributes
    ----------
    claims : list of Claim
        Every claim of Sec. 4, checked or (for a diverged case) not.
    path : Path
        ``report.md``.
    diverged : dict of str to CaseFailure
        The cases that stopped early (empty when all three finished).
    """

    claims: list
    path: Path
    diverged: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        """All three cases finished."""
        return not self.diverged


class _NotCheckable(Exception):
    """A claim cannot be checked on these runs (the reason is its message)."""


def _max_after(r, idx, t0):
    m = r.t >= t0 - 1e-12
    if not np.any(m):
        raise _NotCheckable(f"the horizon {r.t[-1]:g} s ends before t = {t0:g} s")
    return float(np.max(np.abs(r.error[m][:, idx])))


_LIN, _ANG = [0, 1, 2], [3, 4, 5]


def _c1_linear(r):
    T = THRESHOLDS
    e = _max_after(r["case1"], _LIN, 30.0)
    return (f"max |Δu,Δv,Δw| for t ≥ 30 s = {e:.3g} m/s (threshold {T['linear_near_zero']} m/s)",
            e < T["linear_near_zero"])


def _c1_angular(r):
    r1 = r["case1"]
    before = float(np.max(np.abs(r1.error[r1.t < 20.0][:, _ANG])))
    after = _max_after(r1, _ANG, 20.0)
    return (f"max |Δp,Δq,Δr|: {before:.3g} rad/s before 20 s, {after:.3g} rad/s after "
            f"(ratio {after / before:.2g}, threshold {THRESHOLDS['much_reduced']})",
            after < THRESHOLDS["much_reduced"] * before)


def _c1_forces(r):
    r1 = r["case1"]
    t20 = metrics.settling_time_of(r1.t, np.max(np.abs(r1.tau[:, _LIN]), axis=1), THRESHOLDS["force_band"])
    return (f"all |f| < 20 N from t = {t20:.3g} s on (short: ≤ {THRESHOLDS['short_time']:g} s)",
            bool(t20 <= THRESHOLDS["short_time"]))


def _c1_ty(r):
    ty = float(np.max(np.abs(r["case1"].tau[:, 4])))
    return f"max |T_y| = {ty:.4g} N m", ty > THRESHOLDS["ty_peak"]


def _c2_after30(idx, unit, thr):
    def check(r):
        a1, a2 = _max_after(r["case1"], idx, 30.0), _max_after(r["case2"], idx, 30.0)
        return (f"max |error| for t ≥ 30 s: Case 1 {a1:.3g}, Case 2 {a2:.3g} {unit} "
                f"(acceptable: < {2 * thr:g} {unit})", a2 >= a1 and a2 < 2 * thr)

    return check


def _c2_forces(r):
    p1, p2 = np.max(np.abs(r["case1"].tau), axis=0), np.max(np.abs(r["case2"].tau), axis=0)
    ratio = p2 / np.maximum(p1, 1e-12)
    return ("peak |tau| ratio Case 2 / Case 1 per axis: " + ", ".join(f"{x:.2f}" for x in ratio),
            bool(np.all((ratio <= THRESHOLDS["comparable"]) & (ratio >= 1 / THRESHOLDS["comparable"]))))


def _c3_u(r):
    r3, T = r["case3"], THRESHOLDS
    tu = metrics.settling_time_of(r3.t, r3.error[:, 0], T["linear_near_zero"])
    return (f"|Δu| < {T['linear_near_zero']} m/s from t = {tu:.3g} s on (initial {abs(r3.error[0, 0]):.3g} m/s)",
            bool(tu <= 7.0 * T["slack"]))


def _c3_angular(r):
    r3, T = r["case3"], THRESHOLDS
    ta = float(np.max(metrics.settling_time_of(r3.t, r3.error[:, _ANG], T["angular_near_zero"])))
    return f"|Δp|,|Δq|,|Δr| < {T['angular_near_zero']} rad/s from t = {ta:.3g} s on", ta <= 5.0 * T["slack"]


def _c3_overshoot(r):
    over = metrics.overshoot_of(r["case3"].error)
    ov = float(np.max(over))
    return (f"Δu undershoots by {100 * over[0]:.2g} % of its initial value; largest over the axes "
            f"{100 * ov:.2g} % (threshold {100 * THRESHOLDS['overshoot']:g} %)", ov <= THRESHOLDS["overshoot"])


def _c3_peaks(r):
    r3 = r["case3"]
    pf, pt = np.max(np.abs(r3.tau[:, _LIN]), axis=0), np.max(np.abs(r3.tau[:, _ANG]), axis=0)
    return ("peak |f| = " + ", ".join(f"{x:.3g}" for x in pf) + " N; peak |T| = "
            + ", ".join(f"{x:.3g}" for x in pt) + " N m",
            int(np.argmax(pf)) == 0 and int(np.argmax(pt)) == 1)


_NO_OVERSHOOT_NOTE = ("Strictly zero overshoot is impossible for this law from z(0) = 0: Theorem 1 drives "
                      "z = ∫ν~ dt to 0, so ∫₀^∞ ν~ dt = 0 and every error that starts non-zero changes sign.")

#: The claims of Sec. 4: (case, the paper's words, the cases the check needs, the check, note).
_CLAIMS = (
    ("1", "linear velocity errors close to zero after about 30 s", ("case1",), _c1_linear, ""),
    ("1", "angular velocity errors significantly reduced after about 20 s", ("case1",), _c1_angular, ""),
    ("1", "forces below 20 N after a short time", ("case1",), _c1_forces, ""),
    ("1", "applied torque T_y has a maximum over 100 N m", ("case1",), _c1_ty, ""),
    ("2", "linear errors after about 30 s slightly bigger than in Case 1, still acceptable", ("case1", "case2"),
     _c2_after30(_LIN, "m/s", THRESHOLDS["linear_near_zero"]), ""),
    ("2", "angular errors after about 30 s slightly bigger than in Case 1, still acceptable", ("case1", "case2"),
     _c2_after30(_ANG, "rad/s", THRESHOLDS["angular_near_zero"]), ""),
    ("2", "forces and torques comparable to Case 1", ("case1", "case2"), _c2_forces, ""),
    ("3", "Δu tends to zero after about 7 s", ("case3",), _c3_u, ""),
    ("3", "all angular velocity errors reduced to zero after about 5 s", ("case3",), _c3_angular, ""),
    ("3", "velocity tracking without overshoot", ("case3",), _c3_overshoot, _NO_OVERSHOOT_NOTE),
    ("3", "f_x has the greatest force changes, T_y the greatest torque", ("case3",), _c3_peaks, ""),
)


def evaluate_claims(r1, r2, r3, failures=None) -> list[Claim]:
    """Check each claim of Sec. 4 on the results of Cases 1, 2 and 3 (6 DOF).

    A claim that needs a case whose result is None is "not checked"
    (``holds`` None), its ``measured`` naming the case and, from ``failures``,
    when and in which quantity it diverged; so is a claim about times after
    the horizon (a run shorter than 30 s).

    Parameters
    ----------
    r1, r2, r3 : Result or None
        The runs of Cases 1, 2 and 3 (None for a case that did not finish).
    failures : dict of str to CaseFailure, optional
        Why a case is missing, by name (``"case1"`` ...).
    """
    results = dict(zip(PAPER_CASES, (r1, r2, r3)))
    failures = failures or {}
    claims = []
    for case, words, needs, check, note in _CLAIMS:
        missing = [c for c in needs if results[c] is None]
        if missing:
            why = []
            for c in missing:
                f = failures.get(c)
                why.append(f"{c} diverged at t = {f.time:.6g} s ({f.quantity})" if f else f"{c} did not run")
            claims.append(Claim(case, words, "not checked: " + "; ".join(why), None, note))
            continue
        try:
            measured, holds = check(results)
        except _NotCheckable as exc:
            claims.append(Claim(case, words, f"not checked: {exc}", None, note))
            continue
        claims.append(Claim(case, words, measured, bool(holds), note))
    return claims


_DIFFERENCES = """\
## Where our reconstruction differs from the paper

- The paper's parameter tables (AS500 report [62], the underwater vehicle of [58]) are not public.
  Our airship is a 15 m³ prolate spheroid with Lamb added mass and drag from cited coefficients; our
  underwater vehicle is the public RexROV model scaled to 250 kg. Both are derived in `docs/vehicles.md`.
  Figures match the paper in shape, not line for line.
- The paper does not give its integration scheme or step; we use RK4 with a zero-order hold at the
  step given above.
- The paper states no actuator limits for the underwater vehicle; Case 3 runs unsaturated.
- "Near zero", "much reduced", "comparable" and "about T s" are read with the thresholds listed in
  the table; they are defined once in `quasivel.io.report.THRESHOLDS`.
"""


def paper(out_dir, *, dt: float | None = None, t_final: float | None = None, log_every: int | None = None,
          plots: bool = True, progress=None) -> PaperReport:
    """Run Cases 1-3 into ``out_dir/case1..3`` and write ``out_dir/report.md``.

    A case that diverges keeps what it logged (``trajectory.csv``, ``summary.json``
    with status ``diverged``); the others run as usual; ``report.md`` is written
    with that case marked diverged (time and quantity) and the claims that need it
    "not checked". Check ``PaperReport.diverged`` (the CLI exits with code 3).

    Parameters
    ----------
    out_dir : str or Path
        Output directory (created).
    dt, t_final : float, optional
        RK4 step and horizon (s) for all cases; default the scenarios' 1 ms and 60 s.
    log_every : int, optional
        Log (and write to the CSVs) every k-th step. Default: the claims and
        ``summary.json`` use every step and ``trajectory.csv`` keeps one sample per
        ``PAPER_CSV_PERIOD`` (10 ms); ``log_every = 1`` writes every step.
    plots : bool
        Write the PNG figures and ``out_dir/report.html`` (one self-contained page: every claim,
        then a section per case with each claim beside the figure that shows it).
    progress : callable, optional
        Called with each case's name before it runs.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    results, summaries, failures = {}, {}, {}
    scenarios = {name: load_scenario(name) for name in PAPER_CASES}
    step = {name: float(dt or sc.options.get("dt") or 1e-3) for name, sc in scenarios.items()}
    csv_every = {name: 1 if log_every is not None else max(1, round(PAPER_CSV_PERIOD / step[name]))
                 for name in PAPER_CASES}
    for name in PAPER_CASES:
        if progress:
            progress(name)
        try:
            results[name], summaries[name] = write_run(
                scenarios[name], out / name, plots=plots, csv_every=csv_every[name], dt=dt, t_final=t_final,
                log_every=1 if log_every is None else log_every, html=False)
        except SimulationError as exc:
            results[name] = summaries[name] = None
            failures[name] = CaseFailure(float(exc.time), exc.quantity, str(exc))
    claims = evaluate_claims(*(results[c] for c in PAPER_CASES), failures=failures)
    ran = next((results[c] for c in PAPER_CASES if results[c] is not None), None)
    horizon = f"horizon {ran.t[-1]:g} s" if ran is not None else f"horizon {t_final or 60:g} s"
    sampling = (f"every {log_every} step{'s' if log_every != 1 else ''} (`--log-every {log_every}`)"
                if log_every is not None else "every step")
    if log_every is not None:
        csv_rate = f"every {log_every} step{'s' if log_every != 1 else ''}"
    elif csv_every["case1"] > 1:
        csv_rate = f"every {PAPER_CSV_PERIOD * 1000:g} ms (`--log-every 1` for every step)"
    else:
        csv_rate = "every step (the step is not shorter than 10 ms)"
    lines = [
        "# Herman & Adamski (2017), Sec. 4, reproduced by quasivel",
        "",
        f"Produced by `quasivel paper --out {out_dir}"
        + (f" --dt {dt}" if dt else "") + (f" --t-final {t_final}" if t_final else "")
        + (f" --log-every {log_every}" if log_every is not None else "")
        + f"`. Step dt = {step['case1']:g} s (RK4, zero-order hold), {horizon}. "
        f"Claims and `caseN/summary.json` are checked on {sampling}; `caseN/trajectory.csv` "
        f"holds a sample {csv_rate}; figures `caseN/*.png`.",
        "",
    ]
    for name, f in failures.items():
        lines += [f"**{name} diverged** at t = {f.time:.6g} s ({f.quantity}): its claims are not checked. "
                  f"{f.message}", ""]
    lines += [
        "| case | the paper says | we measure | holds | note |",
        "|---|---|---|---|---|",
    ]
    cell = lambda text: text.replace("|", "\\|")  # noqa: E731  a literal | inside a table cell
    verdict = {True: "yes", False: "**no**", None: "not checked"}
    for c in claims:
        lines.append(f"| {c.case} | {cell(c.claim)} | {cell(c.measured)} | {verdict[c.holds]} "
                     f"| {cell(c.note)} |")
    n_ok = sum(c.holds is True for c in claims)
    n_unchecked = sum(c.holds is None for c in claims)
    lines += ["", f"{n_ok} of {len(claims)} claims hold"
              + (f"; {n_unchecked} not checked (a case diverged)" if n_unchecked else "") + ".", ""]
    lines.append("## Scenarios\n")
    for name in PAPER_CASES:
        sc, s = scenarios[name], summaries[name]
        if s is None:
            f = failures[name]
            lines.append(f"- **{name}**: {sc.description}. **Diverged** at t = {f.time:.6g} s ({f.quantity}).")
            continue
        lines.append(f"- **{name}**: {sc.description}. Final L = {s['final_lyapunov']:.3g} J; "
                     "peak |tau| = " + ", ".join(f"{a['max_abs_tau']:.3g}" for a in s["axes"].values())
                     + "; time saturated (max over axes) = "
                     + f"{100 * max(a['saturated_fraction'] for a in s['axes'].values()):.2g} %.")
    lines += ["", _DIFFERENCES]
    path = out / "report.md"
    path.write_text("\n".join(lines))
    if plots:  # OUT/report.html: the claims beside the figures that show them, a section per case
        from .html import write_paper_page

        write_paper_page(out / "report.html", claims, results, scenarios, summaries, failures,
                         intro=lines[2].replace("`", ""))
    return PaperReport(claims=claims, path=path, diverged=failures)
