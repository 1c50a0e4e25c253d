"""``report.html``: one self-contained page with interactive figures (issue 9 point 5).

Every page is a single file that needs no network access: the Plotly JavaScript is
inlined once in ``<head>`` (:func:`plotly.offline.get_plotlyjs`) and each figure is a
``<div class="plotly-graph-div">`` drawn from inline data (zoom, hover, click a legend
entry to toggle its trace). Traces are decimated evenly to at most :data:`MAX_POINTS`
samples (the last sample always kept), which keeps a page of a 60 s run at 1 ms near 5 MB.

Pages: :func:`write_run_page` (``quasivel run``), :func:`write_paper_page`
(``quasivel paper``: a section per case, each figure with the claims of Sec. 4 it
shows beside it, and a table of all claims at the top), :func:`write_compare_page`
(``quasivel compare``: overlays) and :func:`write_sweep_page` (``quasivel sweep-report``:
envelopes, histograms, the certificate metrics). Plotly is imported only when a page is written.

A run's parameter table names every feature that ran (:mod:`quasivel.io.describe`); the paper's figure numbers
stand only on its cases, the colours are the PNGs' (:mod:`quasivel.io.style`); wide tables scroll in their box.
"""

from __future__ import annotations

import html
import string
from pathlib import Path

import numpy as np

from .describe import number_text as _num, parameter_rows, rms_window, thruster_orientations
from .style import CLAIM_TIME, color, overlay_labels, paper_figure

__all__ = ["MAX_POINTS", "write_run_page", "write_paper_page", "write_compare_page", "write_sweep_page",
           "markdown_table", "claim_figure"]

#: Most samples drawn per trace; longer logs are thinned evenly (the last sample is kept).
MAX_POINTS = 2000

_TAU_NAMES = {6: ("f_x", "f_y", "f_z", "T_x", "T_y", "T_z"), 3: ("f_x", "f_y", "T_z")}
_TAU_NAMES_VERTICAL = ("f_x", "f_z", "T_y")
_NU_UNITS = {6: ("m/s",) * 3 + ("rad/s",) * 3, 3: ("m/s", "m/s", "rad/s")}
_TAU_UNITS = {6: ("N",) * 3 + ("N m",) * 3, 3: ("N", "N", "N m")}


def _tau_names(result):
    """The force / torque names of ``result``'s axes (``f_x, f_z, T_y`` in the vertical plane)."""
    return _TAU_NAMES_VERTICAL if getattr(result, "plane", None) == "vertical" else _TAU_NAMES[result.dof]

_PAGE = string.Template("""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>$title</title>
<style>
body { font-family: system-ui, sans-serif; margin: 1.5em auto; max-width: 1280px; padding: 0 1em; color: #222; }
h1 { font-size: 1.5em; } h2 { border-bottom: 1px solid #ccc; padding-bottom: .2em; margin-top: 1.6em; }
table { border-collapse: collapse; margin: .6em 0; font-size: .9em; }
th, td { border: 1px solid #ccc; padding: .25em .5em; text-align: left; vertical-align: top; }
th { background: #f3f3f3; }
table.params td { overflow-wrap: anywhere; }
.scroll { max-width: 100%; overflow-x: auto; }
.row { display: flex; gap: 1em; align-items: flex-start; flex-wrap: wrap; }
.row > .fig { flex: none; width: 66%; min-width: 0; }
.row > .side { flex: 1; min-width: 0; }
.side table { font-size: .85em; }
.fig { min-width: 0; max-width: 100%; }
@media (max-width: 900px) { .row > .fig { width: 100%; } }
.yes { color: #176117; font-weight: bold; } .no { color: #b00020; font-weight: bold; } .unchecked { color: #8a6d00; }
.note { color: #555; font-size: .9em; }
nav a { margin-right: 1em; }
</style>
<script type="text/javascript">$plotlyjs</script>
</head>
<body>
<h1>$title</h1>
$body
<p class="note">Written by quasivel $version. Traces are thinned evenly to at most $max_points samples each
(the last one kept); the CSV files hold the full log. Figures: drag to zoom, double-click to reset,
click a legend entry to hide or show its trace.</p>
</body>
</html>
""")


def _esc(x) -> str:
    return html.escape(str(x))


def _thin(n: int) -> np.ndarray:
    """Indices of at most :data:`MAX_POINTS` evenly spaced samples of ``n``, the last included."""
    step = max(1, int(np.ceil(n / MAX_POINTS)))
    idx = np.arange(0, n, step)
    if n and idx[-1] != n - 1:
        idx = np.append(idx[: MAX_POINTS - 1], n - 1)
    return idx


def _split(dof: int):
    return ([0, 1, 2], [3, 4, 5]) if dof == 6 else ([0, 1], [2])


def _fig_html(fig, div_id: str, legend: str = "top") -> str:
    """The figure's ``<div>``: the legend in a row above the panels (``top``), in a column right of them
    (``right``), or none (``none``)."""
    where = {"top": dict(orientation="h", yanchor="bottom", y=1.03, x=0),
             "right": dict(orientation="v", xanchor="left", x=1.02, yanchor="top", y=1.0), "none": {}}[legend]
    fig.update_layout(margin=dict(l=70, r=20, t=105 if legend == "top" else 80, b=50), template="plotly_white",
                      hovermode="x unified", legend=where, **({"showlegend": False} if legend == "none" else {}))
    fig.update_layout(title=dict(y=0.995, yanchor="top", x=0.01))
    return fig.to_html(full_html=False, include_plotlyjs=False, div_id=f"fig-{div_id}",  # not a heading's id
                       config={"displaylogo": False, "responsive": True})


def _figure(rows: int, titles, height: int, cols: int = 1, shared_x: bool = True):
    from plotly.subplots import make_subplots

    fig = make_subplots(rows=rows, cols=cols, shared_xaxes=shared_x, subplot_titles=titles,
                        vertical_spacing=0.08 if shared_x or rows == 1 else 0.2)
    fig.update_layout(height=height)
    return fig


def _table(head, rows, cls: str = "", tid: str = "") -> str:
    attrs = (f' class="{cls}"' if cls else "") + (f' id="{tid}"' if tid else "")
    h = "".join(f"<th>{_esc(c)}</th>" for c in head)
    body = "".join("<tr>" + "".join(f"<td>{c}</td>" for c in r) + "</tr>" for r in rows)
    # in a box of its own that scrolls sideways when the table is wider than its column (never the page)
    return f'<div class="scroll"><table{attrs}><thead><tr>{h}</tr></thead><tbody>{body}</tbody></table></div>'


def markdown_table(lines) -> str:
    """A pipe table in Markdown (header, ``|---|`` rule, rows) as an HTML table; cells are escaped.

    Parameters
    ----------
    lines : list of str
        The table's lines, e.g. from :func:`quasivel.studies.sweep_cli._distribution_table`.
    """
    cells = [[c.strip().replace("`", "") for c in ln.strip().strip("|").split("|")] for ln in lines if ln.strip()]
    return _table(cells[0], [[_esc(c) for c in r] for r in cells[2:]])


def _page(title: str, body: str) -> str:
    from plotly.offline import get_plotlyjs

    from .._version import version

    return _PAGE.substitute(title=_esc(title), body=body, plotlyjs=get_plotlyjs(), version=_esc(version()),
                            max_points=MAX_POINTS)


def _write(path, title: str, body: str) -> Path:
    path = Path(path)
    path.write_text(_page(title, body), encoding="utf-8")
    return path


# ----------------------------------------------------------------------------- one run
def _thrust_figure(result, idx, head: str, prefix: str, scenario=None) -> str:
    """Thrust f_i(t) of each thruster, bounds dashed: a grid of panels (two columns past four thrusters,
    filled column by column as ``thrust.png``), each panel as tall as a single-run panel."""
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots

    f = np.asarray(result.thrust, dtype=float)[idx]
    t = result.t[idx]
    info = result.thruster_summary()["thrusters"]
    k = f.shape[1]
    cols = 2 if k > 4 else 1
    rows = -(-k // cols)
    height = 130 + 250 * rows  # 80 px title, 50 px axis; 250 px a row, 65 of them between panels
    where = lambda i: (i % rows + 1, i // rows + 1)  # noqa: E731  column-major, as thrust.png
    groups = thruster_orientations(scenario)
    titles = [None] * (rows * cols)
    for i, d in enumerate(info):
        r, c = where(i)
        titles[(r - 1) * cols + c - 1] = f"f{i + 1} ({d['name']}{', ' + groups[i] if groups else ''}) [N]"
    fig = make_subplots(rows=rows, cols=cols, shared_xaxes=True, subplot_titles=titles,
                        vertical_spacing=65 / (height - 130), horizontal_spacing=0.1)
    fig.update_layout(height=height)
    for i, d in enumerate(info):
        r, c = where(i)
        fig.add_trace(go.Scatter(x=t, y=f[:, i], name=f"f{i + 1} ({d['name']})", mode="lines",
                                 line=dict(color=color(i))), row=r, col=c)
        bounds = [b for b in (d["f_min"], d["f_max"]) if b is not None]
        for b in bounds:
            fig.add_hline(y=b, line=dict(color="black", width=1, dash="dash"), row=r, col=c)
        lo, hi = min([*bounds, float(np.min(f[:, i]))]), max([*bounds, float(np.max(f[:, i]))])
        pad = 0.08 * (hi - lo) if hi > lo else 1.0  # the dashed bounds clear of the panel's title
        fig.update_yaxes(title_text="[N]", range=[lo - pad, hi + pad], row=r, col=c)
    for c in range(cols):
        fig.update_xaxes(title_text="t [s]", showticklabels=True, row=min(rows, k - c * rows), col=c + 1)
    fig.update_layout(title=dict(text=f"Thrust f_i of each thruster, bounds dashed — {head}", font=dict(size=14)))
    return _fig_html(fig, f"{prefix}thrust", legend="none")


def _run_figures(result, prefix: str, scenario=None) -> list[tuple[str, str, str]]:
    """``(key, heading, html)`` of the run's figures: desired velocities, errors (with |error| log), control, K_i,
    and with thrusters the thrust f_i(t) of each with its bounds dashed. The paper's figure numbers and the
    claims' time stand only on the paper's cases (:func:`quasivel.io.style.paper_case`)."""
    import plotly.graph_objects as go

    idx = _thin(len(result.t))
    t = result.t[idx]
    n = result.dof
    lin, ang = _split(n)
    labels = list(result.labels)
    md = result.metadata
    case = md.get("scenario") or md.get("vehicle", "")
    head = f"{case}: {md.get('controller', '')}, dt = {md.get('dt')} s"
    paper_run = paper_figure(md, "velocity_errors") is not None
    out = []

    def two(key, heading, data, names, units, what, extra_log=False):
        number = paper_figure(md, key)
        heading += f" (Fig. {number} of the paper)" if number else ""
        rows = 3 if extra_log else 2
        titles = [f"a) linear {what} [{units[lin[0]]}]", f"b) angular {what} [{units[ang[0]]}]"]
        if extra_log:
            titles.append("c) |velocity error| of every axis, log scale"
                          + (f" (dashed: t = {CLAIM_TIME:g} s of the claims)" if paper_run else ""))
        fig = _figure(rows, titles, 300 * rows)
        for row, ax in ((1, lin), (2, ang)):
            for i in ax:
                fig.add_trace(go.Scatter(x=t, y=data[idx, i], name=names[i], mode="lines", legendgroup=names[i],
                                         line=dict(color=color(i))), row=row, col=1)
            fig.update_yaxes(title_text=f"[{units[ax[0]]}]", row=row, col=1)
        if extra_log:
            mag = np.abs(data[idx])
            mag = np.where(mag > 0, mag, np.nan)
            for i in range(n):
                fig.add_trace(go.Scatter(x=t, y=mag[:, i], name=f"|{names[i]}| [{units[i]}]", mode="lines",
                                         legendgroup=names[i], showlegend=False, line=dict(width=1, color=color(i))),
                              row=3, col=1)
            fig.update_yaxes(type="log", title_text="|error|", row=3, col=1)
            if paper_run:
                fig.add_vline(x=CLAIM_TIME, line=dict(color="black", width=1, dash="dash"), row=3, col=1)
        fig.update_xaxes(title_text="t [s]", row=rows, col=1)
        fig.update_layout(title=dict(text=f"{heading} — {head}", font=dict(size=14)))
        out.append((key, heading, _fig_html(fig, f"{prefix}{key}")))

    two("desired_velocities", "Desired velocities ν_d", result.nu_d, [f"{k}_d" for k in labels],
        _NU_UNITS[n], "desired velocity")
    two("velocity_errors", "Velocity errors Δν = ν_d − ν", result.error,
        [f"Δ{k}" for k in labels], _NU_UNITS[n], "velocity error", extra_log=True)
    two("control", "Applied forces and torques τ", result.tau, list(_tau_names(result)),
        _TAU_UNITS[n], "force / torque")
    if result.has_plant_decomposition:
        K = result.quasi_velocity_energy[idx]
        fig = _figure(3, ["a) K_i of the linear quasi-velocities [J]", "b) K_i of the angular quasi-velocities [J]",
                          "c) kinetic energy Σ K_i = ½ νᵀ M ν [J]"], 900)
        for row, ax in ((1, lin), (2, ang)):
            for i in ax:
                fig.add_trace(go.Scatter(x=t, y=K[:, i], name=f"K{i + 1} (ξ_{labels[i]})", mode="lines",
                                         line=dict(color=color(i))), row=row, col=1)
        fig.add_trace(go.Scatter(x=t, y=K.sum(axis=1), name="Σ K_i", mode="lines", line=dict(color="black")),
                      row=3, col=1)
        for row in (1, 2, 3):
            fig.update_yaxes(title_text="[J]", row=row, col=1)
        fig.update_xaxes(title_text="t [s]", row=3, col=1)
        fig.update_layout(title=dict(text=f"Quasi-velocity energy K_i = ½ N_i ξ_i² (Sec. 3.3) — {head}",
                                     font=dict(size=14)))
        out.append(("quasi_velocity_energy", "Quasi-velocity energy K_i = ½ N_i ξ_i²",
                    _fig_html(fig, f"{prefix}quasi_velocity_energy")))
    if getattr(result, "thrust", None) is not None and np.shape(result.thrust)[1] > 0:
        out.append(("thrust", "Thrust f_i(t) of each thruster (bounds dashed)",
                    _thrust_figure(result, idx, head, prefix, scenario)))
    if getattr(result, "eta_d", None) is not None:
        out.extend(_pose_figures(result, idx, head, prefix))
    return out


def _pose_figures(result, idx, head: str, prefix: str) -> list[tuple[str, str, str]]:
    """The track seen from above (or in the vertical plane) with the desired one, and the pose errors."""
    import plotly.graph_objects as go

    from ..guidance.outer_loop import pose_error

    vertical = result.plane == "vertical"
    eta, eta_d = result.eta[idx], result.eta_d[idx]
    a, b = (1, 0) if not vertical else (0, 1)  # east right, north up; or x right, depth down
    fig = go.Figure()
    fig.add_trace(go.Scatter(x=eta_d[:, a], y=eta_d[:, b], name="desired (reference model)", mode="lines",
                             line=dict(color=color(1), dash="dash")))
    fig.add_trace(go.Scatter(x=eta[:, a], y=eta[:, b], name="vehicle", mode="lines", line=dict(color=color(0))))
    fig.update_xaxes(title_text="x (north) [m]" if vertical else "y (east) [m]")
    fig.update_yaxes(title_text="z (down) [m]" if vertical else "x (north) [m]", scaleanchor="x", scaleratio=1,
                     autorange="reversed" if vertical else True)
    fig.update_layout(height=600, title=dict(text=f"Track, {'vertical plane' if vertical else 'seen from above'} "
                                                  f"— {head}", font=dict(size=14)), hovermode="closest")
    track = _fig_html(fig, f"{prefix}track")
    e = pose_error(eta, eta_d)
    n = result.dof
    lin, ang = ([0, 1, 2], [3, 4, 5]) if n == 6 else ([0, 1], [2])
    fig = _figure(2, ["a) position error η − η_d [m]", "b) attitude error [rad]"], 600)
    for row, ax in ((1, lin), (2, ang)):
        for i in ax:
            fig.add_trace(go.Scatter(x=result.t[idx], y=e[:, i], name=f"e_{result.eta_labels[i]}", mode="lines",
                                     line=dict(color=color(i))), row=row, col=1)
    fig.update_xaxes(title_text="t [s]", row=2, col=1)
    fig.update_layout(title=dict(text=f"Pose error η − η_d — {head}", font=dict(size=14)))
    return [("track", "Track and desired track (pose reference)", track),
            ("pose_errors", "Pose error η − η_d", _fig_html(fig, f"{prefix}pose_errors"))]


def _position_table(position: dict) -> str:
    rows = [[_esc(k.replace("_", " ")), _num(v.get("rms_last_10s")), _num(v.get("max_abs"))]
            for k, v in position.items() if isinstance(v, dict) and "rms_last_10s" in v and k != "axes"]
    rows += [[_esc(f"e_{k}"), _num(v["rms_last_10s"]), _num(v["max_abs"])] for k, v in position["axes"].items()]
    text = _table(["", "RMS last 10 s", "largest"], rows)
    if "time_to_stay_within" in position:
        text += (f"<p>Within {position['tolerance']:g} m of the setpoint for good from t = "
                 f"{_num(position['time_to_stay_within'])} s (first reached at {_num(position['time_to_reach'])} s)</p>")
    return text


def _thruster_table(summary: dict) -> str:
    """Per thruster: bounds, peak |f|, impulse ∫|f| dt, time at a bound (``summary["thrusters"]``)."""
    head = ("thruster", "f_min [N]", "f_max [N]", "peak |f| [N]", "impulse ∫|f| dt [N s]", "at a bound [s]",
            "at a bound [%]")
    rows = []
    for i, d in enumerate(summary["thrusters"]):
        frac = d.get("saturated_fraction")
        rows.append([_esc(f"f{i + 1} ({d['name']})")] + [_esc(_num(d.get(k))) for k in
                    ("f_min", "f_max", "peak_abs_thrust", "impulse", "time_saturated")]
                    + [_esc("" if frac is None else f"{100 * frac:.3g}")])
    any_frac = summary.get("thruster_saturated_fraction")
    note = "" if any_frac is None else f"<p>Some thruster at a bound {100 * any_frac:.3g} % of the time.</p>"
    return _table(head, rows, cls="thrusters") + note


def _parameters(scenario, result) -> str:
    """The scenario's parameters and every feature of the run (:func:`quasivel.io.describe.parameter_rows`)."""
    rows = parameter_rows(result, scenario)
    return _table(("parameter", "value"), [(_esc(a), _esc(b)) for a, b in rows], cls="params")


def _summary_table(summary: dict, result) -> str:
    """Per axis, with its unit: RMS error over the closing window, final error, peak |tau|, time clipped."""
    axes = summary.get("axes", {})
    nu_u, tau_u = _NU_UNITS.get(result.dof, ()), _TAU_UNITS.get(result.dof, ())
    cols = [c for c in (("rms_last_10s", "RMS error", nu_u), ("final_error", "final error", nu_u),
                        ("max_abs_tau", "peak |τ|", tau_u), ("saturated_fraction", "τ clipped [%]", None))
            if axes and c[0] in next(iter(axes.values()))]
    cell = lambda x, units, i: (("" if x is None else f"{100 * x:.3g}") if units is None  # noqa: E731
                                else f"{x:.4g} {units[i]}" if isinstance(x, (int, float)) else _num(x))
    rows = [[_esc(a)] + [_esc(cell(v.get(key), units, i)) for key, _, units in cols]
            for i, (a, v) in enumerate(axes.items())]
    return (_table(["axis"] + [h for _, h, _ in cols], rows, cls="summary")
            + f'<p class="note">RMS error over {_esc(rms_window(result))}; τ clipped: the share of the time '
            "the command is cut by tau_max.</p>")


def write_run_page(path, result, scenario=None, summary: dict | None = None) -> Path:
    """Write ``report.html`` of one run: its parameters, figures and per-axis metrics.

    Parameters
    ----------
    path : str or Path
        The file to write.
    result : Result
        The logged run.
    scenario : Scenario, optional
        Where the run came from (vehicle description, reference); the metadata otherwise.
    summary : dict, optional
        ``summary.json`` of :func:`quasivel.io.report.write_run` (shown next to the error figure).
    """
    name = result.metadata.get("scenario") or result.metadata.get("vehicle", "run")
    body = [f"<h2>Parameters</h2>{_parameters(scenario, result)}"]
    for key, heading, fig in _run_figures(result, "run-", scenario):
        side = ""
        if key == "velocity_errors" and summary:
            side = f"<h3>Per-axis metrics</h3>{_summary_table(summary, result)}"
            if "final_lyapunov" in summary:
                side += f"<p>Final Lyapunov function L (30) = {summary['final_lyapunov']:.4g} J</p>"
        if key == "track" and summary and summary.get("position"):
            side = f"<h3>Position metrics (m, rad)</h3>{_position_table(summary['position'])}"
        if key == "thrust":  # the grid of panels takes the width, its table stands under it
            table = f"<h3>Per-thruster metrics</h3>{_thruster_table(summary)}" if summary and summary.get(
                "thrusters") else ""
            body.append(f'<h2 id="{key}">{_esc(heading)}</h2><div class="fig wide">{fig}</div>{table}')
            continue
        body.append(f'<h2 id="{key}">{_esc(heading)}</h2><div class="row"><div class="fig">{fig}</div>'
                    f'<div class="side">{side}</div></div>')
    return _write(path, f"quasivel run: {name}", "\n".join(body))


# ----------------------------------------------------------------------------- the paper
_VERDICT = {True: ('yes', "yes"), False: ("no", "no"), None: ("unchecked", "not checked")}


def claim_figure(claim) -> str:
    """The figure key that shows a claim of Sec. 4: ``control`` for forces and torques, else ``velocity_errors``.

    Parameters
    ----------
    claim : Claim
        A claim of :func:`quasivel.io.report.evaluate_claims`.
    """
    words = claim.claim.lower()
    return "control" if ("force" in words or "torque" in words) else "velocity_errors"


def _claim_row(c, link: bool) -> list[str]:
    cls, word = _VERDICT[c.holds]
    fig = claim_figure(c)
    row = [_esc(c.case), _esc(c.claim), _esc(c.measured), f'<span class="{cls}">{word}</span>']
    if link:
        row.append(f'<a href="#case{c.case}-{fig}">case{c.case} {fig.replace("_", " ")}</a>')
    if c.note:
        row[2] += f'<br><span class="note">{_esc(c.note)}</span>'
    return row


def write_paper_page(path, claims, results: dict, scenarios: dict, summaries: dict, failures: dict,
                     intro: str = "") -> Path:
    """Write the paper's ``report.html``: all claims, then a section per case with claims beside their figures.

    Parameters
    ----------
    path : str or Path
        The file to write.
    claims : list of Claim
        :func:`quasivel.io.report.evaluate_claims`.
    results, scenarios, summaries : dict of str
        By case name (``case1`` ...); a diverged case has result None.
    failures : dict of str to CaseFailure
        The cases that diverged.
    intro : str
        A sentence on how the report was produced (plain text).
    """
    n_ok = sum(c.holds is True for c in claims)
    nav = " ".join(f'<a href="#{n}">{_esc(n)}</a>' for n in results)
    body = [f"<nav>{nav}</nav>", f"<p>{_esc(intro)}</p>" if intro else "",
            f"<h2>Claims of Sec. 4</h2><p>{n_ok} of {len(claims)} claims hold.</p>",
            _table(("case", "the paper says", "we measure", "holds", "figure"),
                   [_claim_row(c, True) for c in claims], tid="claims", cls="claims")]
    for name, r in results.items():
        sc = scenarios[name]
        body.append(f'<h2 id="{name}">{_esc(name)}: {_esc(sc.description)}</h2>')
        if r is None:
            f = failures.get(name)
            body.append(f'<p class="no">Diverged at t = {f.time:.6g} s ({_esc(f.quantity)}): {_esc(f.message)}</p>'
                        if f else "<p>Not run.</p>")
            continue
        body.append(f"<details><summary>Parameters</summary>{_parameters(sc, r)}</details>")
        mine = [c for c in claims if f"case{c.case}" == name]
        for key, heading, fig in _run_figures(r, f"{name}-", sc):
            shown = [c for c in mine if claim_figure(c) == key]
            side = ""
            if shown:
                side = "<h3>Claims this figure shows</h3>" + _table(
                    ("case", "the paper says", "we measure", "holds"), [_claim_row(c, False) for c in shown],
                    cls="figure-claims")
            if key == "velocity_errors" and summaries.get(name):
                side += f"<h3>Per-axis metrics</h3>{_summary_table(summaries[name], r)}"
            body.append(f'<h3 id="{name}-{key}">{_esc(heading)}</h3><div class="row"><div class="fig">{fig}</div>'
                        f'<div class="side">{side}</div></div>')
    return _write(path, "Herman & Adamski (2017), Sec. 4, reproduced by quasivel", "\n".join(body))


# ----------------------------------------------------------------------------- compare
def write_compare_page(path, scenario, results: dict, rows: dict) -> Path:
    """Write ``report.html`` of ``quasivel compare``: metrics table and overlays of errors and tau.

    Parameters
    ----------
    path : str or Path
        The file to write.
    scenario : Scenario
        The compared scenario.
    results : dict of str to Result
        The runs that finished, by controller.
    rows : dict of str to dict
        :func:`quasivel.studies.compare.compare`'s metrics rows (every controller).
    """
    import plotly.graph_objects as go

    keys = ["controller", "status", "iae_total", "ise_total", "settling_time_max", "control_energy_total"]
    keys += [k for k in ("rms_last_10s_linear", "rms_last_10s_angular", "thruster_saturated_fraction")
             if any(k in r for r in rows.values())]
    table = _table(keys, [[_esc(_num(r.get(k, ""))) for k in keys] for r in rows.values()], cls="metrics")
    body = [f"<p>{_esc(scenario.description)}. {_esc(scenario.describe_reference())}</p>",
            f"<h2>Metrics</h2>{table}"]
    diverged = [f"{n} (stopped at t = {r['stopped_at']:.3g} s: {r['quantity']})" for n, r in rows.items()
                if r["status"] != "ok"]
    if diverged:
        body.append(f'<p class="no">Diverged: {_esc("; ".join(diverged))}</p>')
    if results:
        first = next(iter(results.values()))
        n = first.dof
        cols = 2 if n == 6 else 1
        nrows = 3
        labels = overlay_labels(results)
        same = [label for label, earlier in labels.values() if earlier is not None]
        if same:
            body.append(f'<p class="note">{_esc("; ".join(same))}: the traces coincide to round-off '
                        "(drawn dashed over the first).</p>")
        for key, what, names, units in (("errors", "velocity error", [f"Δ{k}" for k in first.labels],
                                         _NU_UNITS[n]), ("control", "applied force / torque", _tau_names(first),
                                                         _TAU_UNITS[n])):
            order = [i for c in range(cols) for i in range(c * nrows, min(n, (c + 1) * nrows))]
            titles = [None] * (nrows * cols)
            for i in order:
                titles[(i % nrows) * cols + i // nrows] = f"{names[i]} [{units[i]}]"
            fig = _figure(nrows, titles, 850, cols=cols)
            for k, (ctrl, r) in enumerate(results.items()):
                idx = _thin(len(r.t))
                data = r.tau if key == "control" else r.error
                label, earlier = labels[ctrl]
                line = dict(color=color(k), width=1.3, dash="dash" if earlier else None)
                for i in range(n):
                    fig.add_trace(go.Scatter(x=r.t[idx], y=data[idx, i], mode="lines", name=label, legendgroup=ctrl,
                                             showlegend=i == 0, line=line), row=i % nrows + 1, col=i // nrows + 1)
                    fig.update_yaxes(title_text=f"[{units[i]}]", row=i % nrows + 1, col=i // nrows + 1)
            for c in range(cols):
                fig.update_xaxes(title_text="t [s]", row=nrows, col=c + 1)
            fig.update_layout(title=dict(text=f"{scenario.name}: {what} by controller", font=dict(size=14)))
            body.append(f'<h2 id="compare-{key}">{_esc(what.capitalize())} by controller</h2>'
                        f'<div class="fig">{_fig_html(fig, "compare-" + key, legend="right")}</div>')
    return _write(path, f"quasivel compare: {scenario.name}", "\n".join(body))


# ----------------------------------------------------------------------------- sweep-report
def write_sweep_page(path, table, envelopes: dict, tables: dict, histograms, note: str | None = None) -> Path:
    """Write ``report.html`` of ``quasivel sweep-report``: parameters, outcomes, envelopes, histograms.

    Parameters
    ----------
    path : str or Path
        The file to write.
    table : SweepTable
        :func:`quasivel.studies.sweep_results.read_sweep` of the sweep file.
    envelopes : dict of str to envelope
        :func:`quasivel.studies.sweep_results.error_envelopes` (may be empty).
    tables : dict of str to list of str
        Section heading to Markdown pipe-table lines (outcomes, distributions, the certificate metrics).
    histograms : list of (str, str, dict of str to ndarray, tuple of str)
        ``(metric, title, values by controller (runs x axes), units by axis)`` of each histogram.
    note : str, optional
        Why the envelopes are missing.
    """
    import plotly.graph_objects as go

    meta = table.meta
    n = int(meta["dof"])
    params = [("scenario", f"{meta['scenario']} ({meta.get('scenario_source', '')})"), ("uncertainty SPEC", meta["spec"]),
              ("seed", meta["seed"]), ("dt", f"{float(meta['dt']):g} s"), ("t_final", f"{float(meta['t_final']):g} s"),
              ("controllers", ", ".join(table.controllers)), ("samples", int(np.unique(table.sample).size))]
    body = [f"<h2>Parameters</h2>{_table(('parameter', 'value'), [(_esc(a), _esc(b)) for a, b in params])}"]
    for heading, lines in tables.items():
        body.append(f"<h2>{_esc(heading)}</h2>{markdown_table(lines)}")
    labels = list(table.labels)
    rows, cols = (2, 3) if n == 6 else (1, 3)
    colors = [color(k) for k in range(len(table.controllers))]
    body.append('<h2 id="envelopes">Error envelopes</h2>')
    if envelopes:
        fig = _figure(rows, [f"Δ{labels[i]} [{_NU_UNITS[n][i]}]" for i in range(n)], 320 * rows, cols=cols,
                      shared_x=False)
        for k, (ctrl, env) in enumerate(envelopes.items()):
            if env.runs == 0:
                continue
            lo, mid, hi = env.values
            idx = _thin(len(env.t))
            t = env.t[idx]
            for i in range(n):
                r, c = i // cols + 1, i % cols + 1
                fig.add_trace(go.Scatter(x=np.concatenate([t, t[::-1]]), y=np.concatenate([hi[idx, i], lo[idx, i][::-1]]),
                                         fill="toself", mode="lines", line=dict(width=0), fillcolor=colors[k],
                                         opacity=0.25, name=f"{ctrl} 5-95 %", legendgroup=ctrl + "band",
                                         showlegend=i == 0, hoverinfo="skip"), row=r, col=c)
                fig.add_trace(go.Scatter(x=t, y=mid[idx, i], mode="lines", line=dict(color=colors[k], width=1.3),
                                         name=f"{ctrl} median ({env.runs} runs)", legendgroup=ctrl,
                                         showlegend=i == 0), row=r, col=c)
                fig.update_xaxes(title_text="t [s]", row=r, col=c)
        fig.update_layout(title=dict(text=f"{meta['scenario']}: ν_d − ν, median and 5-95 % band over runs",
                                     font=dict(size=14)))
        body.append(f'<div class="fig">{_fig_html(fig, "sweep-envelopes")}</div>')
    else:
        body.append(f"<p>{_esc(note or 'No envelopes (no ok runs, or --max-runs 0).')}</p>")
    body.append('<h2 id="histograms">Histograms over the ok runs</h2>')
    for metric, title, per, units in histograms:
        hr, hc = (rows, cols) if len(units) == n else (1, len(units))
        names = labels if len(units) == n else [metric] * len(units)
        fig = _figure(hr, [f"{lab} [{u}]" for lab, u in zip(names, units)], 300 * hr, cols=hc, shared_x=False)
        for k, (ctrl, v) in enumerate(per.items()):
            v = np.asarray(v, dtype=float).reshape(len(v), -1)
            for i in range(v.shape[1]):
                d = v[:, i][np.isfinite(v[:, i])]
                if d.size == 0:
                    continue
                lo, hi = float(d.min()), float(d.max())
                size = (hi - lo) / 40 if hi > lo else max(abs(lo), 1.0) / 40
                peak = int(np.histogram(d, bins=np.arange(lo, hi + 1.5 * size, size))[0].max())
                fig.add_trace(go.Histogram(x=d, xbins=dict(start=lo, end=hi + size, size=size), name=ctrl,
                                           legendgroup=ctrl, showlegend=i == 0, marker=dict(color=colors[k]),
                                           opacity=0.6), row=i // hc + 1, col=i % hc + 1)
                # whole numbers of runs on the count axis
                fig.update_yaxes(title_text="runs", tickformat="d", tick0=0, dtick=max(1, -(-peak // 5)),
                                 row=i // hc + 1, col=i % hc + 1)
        fig.update_layout(barmode="overlay", title=dict(text=f"{meta['scenario']}: {title}", font=dict(size=14)))
        body.append(f'<h3>{_esc(title)}</h3><div class="fig">{_fig_html(fig, "sweep-hist-" + metric)}</div>')
    return _write(path, f"quasivel sweep report: {meta['scenario']}", "\n".join(body))
