"""Figures in the style of Herman & Adamski (2017), Figs. 3-9, from a Result only.

Each figure has two panels, a) linear and b) angular quantities (the errors a third, c) |error| on a
log scale), quantity names and units on the axes, legends beside the axes, the case in the title and,
for the paper's Cases 1-3 only (:func:`quasivel.io.style.paper_case`), the paper's figure number and
the claims' t = 30 s dashed; colours from :data:`quasivel.io.style.PALETTE`, as in ``report.html``;
PNG at 300 dpi and a vector PDF of each:
``desired_velocities.png`` (Fig. 3), ``velocity_errors.png`` (Figs. 4, 6, 8) and
``control.png`` (Figs. 5, 7, 9); ``quasi_velocity_energy.png`` shows the kinetic energy
``K_i = 1/2 N_i xi_i^2`` carried by each quasi-velocity (Sec. 3.3 point 2); with thruster
allocation ``thrust.png`` shows each thruster's actual thrust f_i(t) with its bounds dashed.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from .style import CLAIM_TIME, PAPER_FIGURES, color, overlay_labels, paper_case, paper_figure

__all__ = ["plot_desired", "plot_errors", "plot_control", "plot_quasi_velocity_energy", "plot_thrust",
           "save_figures", "DPI", "PAPER_FIGURES", "MAX_POINTS"]

_TAU_NAMES = {6: ("f_x", "f_y", "f_z", "T_x", "T_y", "T_z"), 3: ("f_x", "f_y", "T_z")}
_TAU_NAMES_VERTICAL = ("f_x", "f_z", "T_y")


def _tau_names(result):
    """The force / torque names of ``result``'s axes (``f_x, f_z, T_y`` in the vertical plane)."""
    return _TAU_NAMES_VERTICAL if getattr(result, "plane", None) == "vertical" else _TAU_NAMES[result.dof]


def _split(dof):
    return ([0, 1, 2], [3, 4, 5]) if dof == 6 else ([0, 1], [2])


#: Most points drawn per line; longer logs are thinned evenly (the figures are ~800 px wide).
MAX_POINTS = 4000

#: Resolution of the PNG files; every figure is also written as a vector PDF.
DPI = 300

def _suptitle(fig, result, key: str, description: str | None):
    """The case (description when given) and, for a paper case only, the paper's figure number it corresponds to
    (:func:`quasivel.io.style.paper_figure`; :data:`PAPER_FIGURES` is re-exported from there)."""
    md = result.metadata
    scen = md.get("scenario") or md.get("vehicle", "")
    number = paper_figure(md, key)
    head = f"{scen}: {description}" if description else str(scen)
    tail = f"{md.get('controller', '')}, dt = {md.get('dt')} s" + (f"; Fig. {number} of the paper" if number else "")
    fig.suptitle(f"{head}\n{tail}", fontsize=9.5)


def _legend_outside(ax, ncol=1):
    """The legend to the right of the axes, where it covers no data."""
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8.5, ncol=ncol, borderaxespad=0.0)


def _two_panels(result, data, names, units, quantity, key, description=None, log_panel=False):
    lin, ang = _split(result.dof)
    step = max(1, len(result.t) // MAX_POINTS)
    t, data = result.t[::step], data[::step]
    rows = 3 if log_panel else 2
    fig = Figure(figsize=(7.5, 6.0 if rows == 2 else 8.2))
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, 1, sharex=True)
    fig.subplots_adjust(left=0.12, right=0.82, top=0.9, bottom=0.08, hspace=0.3)
    for ax, idx, tag, what in zip(axes, (lin, ang), ("a)", "b)"), ("linear", "angular")):
        for i in idx:
            ax.plot(t, data[:, i], label=names[i], lw=1.2, color=color(i))
        ax.set_ylabel(f"{', '.join(names[i] for i in idx)} [{units[idx[0]]}]")
        ax.grid(True, alpha=0.3)
        _legend_outside(ax)
        ax.set_title(f"{tag} {what} {quantity}", loc="left", fontsize=10)
    if log_panel:
        ax = axes[2]
        mag = np.abs(data)
        for i in range(result.dof):
            ax.semilogy(t, np.where(mag[:, i] > 0, mag[:, i], np.nan), lw=0.9, color=color(i),
                        label=f"|{names[i]}| [{units[i]}]")
        paper_run = paper_case(result.metadata) is not None
        if paper_run:  # the claims of Sec. 4 speak of the errors after t = 30 s
            ax.axvline(CLAIM_TIME, color="k", lw=0.6, ls="--")
        ax.set_ylabel("|error| [m/s], [rad/s]")
        ax.grid(True, which="major", alpha=0.3)
        _legend_outside(ax)
        ax.set_title("c) |velocity error| of every axis, log scale"
                     + (f" (dashed: t = {CLAIM_TIME:g} s of the claims)" if paper_run else ""), loc="left", fontsize=10)
    axes[-1].set_xlabel("time t [s]")
    _suptitle(fig, result, key, description)
    return fig


_NU_UNITS = {6: ("m/s",) * 3 + ("rad/s",) * 3, 3: ("m/s", "m/s", "rad/s")}
_TAU_UNITS = {6: ("N",) * 3 + ("N m",) * 3, 3: ("N", "N", "N m")}


def plot_desired(result, description=None):
    """Fig. 3: desired linear and angular velocities.

    Parameters
    ----------
    result : Result
        A logged run (:func:`quasivel.sim.simulate`).
    description : str, optional
        The case's description, shown in the title.
    """
    names = [f"{k}_d" for k in result.labels]
    return _two_panels(result, result.nu_d, names, _NU_UNITS[result.dof], "desired velocities",
                       "desired_velocities", description)


def plot_errors(result, description=None):
    """Figs. 4, 6, 8: velocity errors Delta nu = nu_d - nu, with a log-scale |error| panel c).

    Parameters
    ----------
    result : Result
        A logged run (:func:`quasivel.sim.simulate`).
    description : str, optional
        The case's description, shown in the title.
    """
    names = [f"Δ{k}" for k in result.labels]
    return _two_panels(result, result.error, names, _NU_UNITS[result.dof], "velocity errors Δν = ν_d − ν",
                       "velocity_errors", description, log_panel=True)


def plot_control(result, description=None):
    """Figs. 5, 7, 9: applied forces and torques (after saturation).

    Parameters
    ----------
    result : Result
        A logged run (:func:`quasivel.sim.simulate`).
    description : str, optional
        The case's description, shown in the title.
    """
    return _two_panels(result, result.tau, _tau_names(result), _TAU_UNITS[result.dof],
                       "applied forces / torques τ", "control", description)


def plot_thrust(result, description=None):
    """The actual thrust f_i(t) of each thruster (N), one panel per thruster, its bounds dashed.

    Each panel's title gives the thruster's name and its share of the time at a bound
    (:meth:`quasivel.Result.thruster_summary`); the figure's title the share of the time any
    thruster is at a bound and the largest ``|tau_cmd - T f_cmd|``, what the allocation alone
    could not deliver.

    Parameters
    ----------
    result : Result
        A logged run with thruster allocation (``result.thrust`` not None).
    description : str, optional
        The case's description, shown in the title.
    """
    f = np.asarray(result.thrust, dtype=float)
    k = f.shape[1]
    summary = result.thruster_summary()
    info = summary["thrusters"]
    step = max(1, len(result.t) // MAX_POINTS)
    t, f = result.t[::step], f[::step]
    cols = 2 if k > 4 else 1
    rows = -(-k // cols)
    fig = Figure(figsize=(7.5 if cols == 1 else 10.0, 1.2 + 1.6 * rows))
    FigureCanvasAgg(fig)
    axes = np.atleast_1d(fig.subplots(rows, cols, sharex=True, squeeze=False)).T.ravel()
    fig.subplots_adjust(left=0.1, right=0.97, top=1 - 1.1 / (1.2 + 1.6 * rows), bottom=0.45 / (1.2 + 1.6 * rows),
                        hspace=0.55, wspace=0.25)
    for i, ax in enumerate(axes):
        if i >= k:
            ax.set_visible(False)
            continue
        d = info[i]
        ax.plot(t, f[:, i], lw=1.1, color=color(i), label=f"f{i + 1}")
        for b in (d["f_min"], d["f_max"]):
            if b is not None:
                ax.axhline(b, color="k", lw=0.8, ls="--")
        sat = "" if d["saturated_fraction"] is None else f", at a bound {100 * d['saturated_fraction']:.3g} % of the time"
        ax.set_title(f"f{i + 1} ({d['name']}){sat}", loc="left", fontsize=9)
        ax.set_ylabel("thrust [N]")
        ax.grid(True, alpha=0.3)
    for c in range(cols):
        last = min(k, (c + 1) * rows) - 1
        axes[last].set_xlabel("time t [s]")
        axes[last].xaxis.set_tick_params(labelbottom=True)
    _suptitle(fig, result, "thrust", description)
    line = f"any thruster at a bound {100 * summary['thruster_saturated_fraction']:.3g} % of the time"
    if "allocation_residual" in summary:
        worst = max(summary["allocation_residual"].items(), key=lambda kv: kv[1])
        unit = _TAU_UNITS[result.dof][list(summary["allocation_residual"]).index(worst[0])]
        line += f"; largest |tau_cmd - T f_cmd| (the allocation alone): {worst[1]:.3g} {unit} in {worst[0]}"
    fig.suptitle(fig._suptitle.get_text() + "\n" + line, fontsize=9.5)
    return fig


def plot_quasi_velocity_energy(result, description=None):
    """Kinetic energy carried by each quasi-velocity, ``K_i = 1/2 N_i xi_i^2`` (Sec. 3.3 point 2).

    Panels a) and b) split the quasi-velocities ``xi = Upsilon^-1 nu`` (3) of the linear and angular
    axes; panel c) is their sum, the plant's kinetic energy ``1/2 nu^T M nu``.

    Parameters
    ----------
    result : Result
        A logged run (:func:`quasivel.sim.simulate`) with the plant's decomposition in its metadata.
    description : str, optional
        The case's description, shown in the title.
    """
    K = result.quasi_velocity_energy
    lin, ang = _split(result.dof)
    step = max(1, len(result.t) // MAX_POINTS)
    t, K = result.t[::step], K[::step]
    fig = Figure(figsize=(7.5, 7.5))
    FigureCanvasAgg(fig)
    axes = fig.subplots(3, 1, sharex=True)
    fig.subplots_adjust(left=0.11, right=0.8, top=0.91, bottom=0.07, hspace=0.3)
    for ax, idx, tag, what in zip(axes, (lin, ang), ("a)", "b)"), ("linear", "angular")):
        for i in idx:
            ax.plot(t, K[:, i], label=f"K{i + 1} (ξ_{result.labels[i]})", lw=1.2, color=color(i))
        _legend_outside(ax)
        ax.set_title(f"{tag} K_i = ½ N_i ξ_i², quasi-velocities of the {what} axes", loc="left", fontsize=10)
    axes[2].plot(t, K.sum(axis=1), color="k", lw=1.2, label="Σ K_i")
    axes[2].set_title("c) kinetic energy Σ K_i = ½ νᵀ M ν", loc="left", fontsize=10)
    _legend_outside(axes[2])
    for ax in axes:
        ax.set_ylabel("kinetic energy [J]")
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time t [s]")
    _suptitle(fig, result, "quasi_velocity_energy", description)
    return fig


def save_figures(result, out_dir, description=None) -> list[Path]:
    """Write the figures as PNG files (:data:`DPI` dpi) and vector PDFs of the same names into ``out_dir``.

    Returns the PNG paths.

    Parameters
    ----------
    result : Result
        A logged run (:func:`quasivel.sim.simulate`).
    out_dir : str or Path
        Folder of ``desired_velocities.png``, ``velocity_errors.png``, ``control.png``, when
        the result records the plant's decomposition (every run of quasivel does)
        ``quasi_velocity_energy.png``, and with thrusters ``thrust.png`` (:func:`plot_thrust`) (created).
    description : str, optional
        The case's description, shown in each title (the paper's figure number is added for case1-3).
    """
    out = Path(out_dir)
    paths = []
    figures = [("desired_velocities", plot_desired), ("velocity_errors", plot_errors), ("control", plot_control)]
    if result.has_plant_decomposition:
        figures.append(("quasi_velocity_energy", plot_quasi_velocity_energy))
    if getattr(result, "thrust", None) is not None and np.shape(result.thrust)[1] > 0:
        figures.append(("thrust", plot_thrust))
    for name, fn in figures:
        fig = fn(result, description)
        p = out / f"{name}.png"
        fig.savefig(p, dpi=DPI)
        fig.savefig(out / f"{name}.pdf")
        paths.append(p)
    return paths


def plot_comparison(results: dict, quantity: str = "error"):
    """Overlay of several controllers: one panel per axis of the velocity error (or applied tau).

    Each controller keeps its colour of :data:`quasivel.io.style.PALETTE` in both figures and in
    ``report.html``; the legend stands right of the panels (it covers no data), and a run whose traces
    equal an earlier run's is drawn dashed over it and labelled so
    (:func:`quasivel.io.style.overlay_labels`: "slotine_li = gvc here: Upsilon = I").

    Parameters
    ----------
    results : dict of str to Result
        The runs, by controller, in drawing order (:func:`quasivel.studies.compare.compare`).
    quantity : {"error", "tau"}
        The velocity error ``nu_d - nu`` or the applied forces and torques.
    """
    first = next(iter(results.values()))
    n = first.dof
    rows, cols = 3, (2 if n == 6 else 1)
    height = 7.8
    fig = Figure(figsize=(11.0 if n == 6 else 7.0, height))
    FigureCanvasAgg(fig)
    axes = np.atleast_1d(fig.subplots(rows, cols, sharex=True, squeeze=False)).T.ravel()
    names = _tau_names(first) if quantity == "tau" else [f"Δ{k}" for k in first.labels]
    units = (_TAU_UNITS if quantity == "tau" else _NU_UNITS)[n]
    labels = overlay_labels(results)
    for k, (name, r) in enumerate(results.items()):
        step = max(1, len(r.t) // MAX_POINTS)
        data = r.tau if quantity == "tau" else r.error
        label, earlier = labels[name]
        for i in range(n):
            axes[i].plot(r.t[::step], data[::step, i], lw=1.1, label=label, color=color(k),
                         ls="--" if earlier else "-")
    for i in range(n):
        axes[i].set_title(names[i], loc="left", fontsize=10)
        axes[i].set_ylabel(f"{names[i]} [{units[i]}]")
        axes[i].grid(True, alpha=0.3)
    for ax in axes[rows - 1 :: rows]:
        ax.set_xlabel("time t [s]")
    fig.suptitle(f"{first.metadata.get('scenario', '')}: "
                 f"{'applied forces / torques' if quantity == 'tau' else 'velocity errors'} by controller",
                 fontsize=10, y=1 - 0.12 / height, va="top")
    # the title's line, then 0.45 in before the panels' titles; the legend right of the top-right panel, in a
    # margin as wide as it is (measured once drawn), so the panels keep their width whatever the labels
    left, panels = 0.85, (8.6 if n == 6 else 5.2)  # in
    fig.subplots_adjust(top=1 - 0.75 / height, bottom=0.07, hspace=0.4, wspace=0.35)
    _legend_outside(axes[rows * (cols - 1)])
    fig.canvas.draw()
    legend_w = axes[rows * (cols - 1)].get_legend().get_window_extent().width / fig.dpi
    width = left + panels + 0.1 * panels / cols + legend_w + 0.2
    fig.set_size_inches(width, height)
    fig.subplots_adjust(left=left / width, right=(left + panels) / width)
    return fig


def save_comparison(results: dict, out_dir) -> list[Path]:
    """``compare_errors.png`` and ``compare_control.png`` (:data:`DPI` dpi) and their PDFs in ``out_dir``.

    Parameters
    ----------
    results : dict of str to Result
        The runs, by controller (:func:`plot_comparison`).
    out_dir : str or Path
        The folder (it exists).
    """
    out = Path(out_dir)
    paths = []
    for name, q in (("compare_errors", "error"), ("compare_control", "tau")):
        fig = plot_comparison(results, q)
        p = out / f"{name}.png"
        fig.savefig(p, dpi=DPI)
        fig.savefig(out / f"{name}.pdf")
        paths.append(p)
    return paths
