"""Figures in the style of Herman & Adamski (2017), Figs. 3-9, from a Result only.

Each figure has two panels, a) linear and b) angular quantities:
``desired_velocities.png`` (Fig. 3), ``velocity_errors.png`` (Figs. 4, 6, 8) and
``control.png`` (Figs. 5, 7, 9); ``quasi_velocity_energy.png`` shows the kinetic energy
``K_i = 1/2 N_i xi_i^2`` carried by each quasi-velocity (Sec. 3.3 point 2).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

__all__ = ["plot_desired", "plot_errors", "plot_control", "plot_quasi_velocity_energy", "save_figures"]

_TAU_NAMES = {6: ("f_x", "f_y", "f_z", "T_x", "T_y", "T_z"), 3: ("f_x", "f_y", "T_z")}


def _split(dof):
    return ([0, 1, 2], [3, 4, 5]) if dof == 6 else ([0, 1], [2])


#: Most points drawn per line; longer logs are thinned evenly (the figures are ~800 px wide).
MAX_POINTS = 4000


def _two_panels(result, data, names, ylabels, title):
    lin, ang = _split(result.dof)
    step = max(1, len(result.t) // MAX_POINTS)
    t, data = result.t[::step], data[::step]
    fig = Figure(figsize=(7.5, 6.0))
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, 1, sharex=True)
    fig.subplots_adjust(left=0.11, right=0.97, top=0.91, bottom=0.09, hspace=0.25)
    for ax, idx, ylab, tag in zip(axes, (lin, ang), ylabels, ("a)", "b)")):
        for i in idx:
            ax.plot(t, data[:, i], label=names[i], lw=1.2)
        ax.set_ylabel(ylab)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", ncol=len(idx), fontsize=9)
        ax.set_title(f"{tag} {title}", loc="left", fontsize=10)
    axes[-1].set_xlabel("t [s]")
    scen = result.metadata.get("scenario") or result.metadata.get("vehicle", "")
    fig.suptitle(f"{scen}: {result.metadata.get('controller', '')}, dt = {result.metadata.get('dt')} s", fontsize=10)
    return fig


def plot_desired(result):
    """Fig. 3: desired linear and angular velocities.

    Parameters
    ----------
    result : Result
        A logged run (:func:`quasivel.simulate`).
    """
    names = [f"{k}_d" for k in result.labels]
    return _two_panels(result, result.nu_d, names, ("[m/s]", "[rad/s]"), "desired velocities")


def plot_errors(result):
    """Figs. 4, 6, 8: velocity errors Delta nu = nu_d - nu.

    Parameters
    ----------
    result : Result
        A logged run (:func:`quasivel.simulate`).
    """
    names = [f"Δ{k}" for k in result.labels]
    return _two_panels(result, result.error, names, ("[m/s]", "[rad/s]"), "velocity errors")


def plot_control(result):
    """Figs. 5, 7, 9: applied forces and torques (after saturation).

    Parameters
    ----------
    result : Result
        A logged run (:func:`quasivel.simulate`).
    """
    return _two_panels(result, result.tau, _TAU_NAMES[result.dof], ("[N]", "[N m]"), "applied forces / torques")


def plot_quasi_velocity_energy(result):
    """Kinetic energy carried by each quasi-velocity, ``K_i = 1/2 N_i xi_i^2`` (Sec. 3.3 point 2).

    Panels a) and b) split the quasi-velocities ``xi = Upsilon^-1 nu`` (3) of the linear and angular
    axes; panel c) is their sum, the plant's kinetic energy ``1/2 nu^T M nu``.

    Parameters
    ----------
    result : Result
        A logged run (:func:`quasivel.simulate`) with the plant's decomposition in its metadata.
    """
    K = result.quasi_velocity_energy
    lin, ang = _split(result.dof)
    step = max(1, len(result.t) // MAX_POINTS)
    t, K = result.t[::step], K[::step]
    fig = Figure(figsize=(7.5, 7.5))
    FigureCanvasAgg(fig)
    axes = fig.subplots(3, 1, sharex=True)
    fig.subplots_adjust(left=0.11, right=0.97, top=0.93, bottom=0.07, hspace=0.3)
    for ax, idx, tag, what in zip(axes, (lin, ang), ("a)", "b)"), ("linear", "angular")):
        for i in idx:
            ax.plot(t, K[:, i], label=f"K{i + 1} (ξ_{result.labels[i]})", lw=1.2)
        ax.legend(loc="upper right", ncol=len(idx), fontsize=9)
        ax.set_title(f"{tag} K_i = ½ N_i ξ_i², quasi-velocities of the {what} axes", loc="left", fontsize=10)
    axes[2].plot(t, K.sum(axis=1), color="k", lw=1.2, label="Σ K_i")
    axes[2].set_title("c) kinetic energy Σ K_i = ½ νᵀ M ν", loc="left", fontsize=10)
    for ax in axes:
        ax.set_ylabel("[J]")
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    scen = result.metadata.get("scenario") or result.metadata.get("vehicle", "")
    fig.suptitle(f"{scen}: {result.metadata.get('controller', '')}, dt = {result.metadata.get('dt')} s", fontsize=10)
    return fig


def save_figures(result, out_dir) -> list[Path]:
    """Write the figures as PNG files into ``out_dir``; returns their paths.

    Parameters
    ----------
    result : Result
        A logged run (:func:`quasivel.simulate`).
    out_dir : str or Path
        Folder of ``desired_velocities.png``, ``velocity_errors.png``, ``control.png`` and, when
        the result records the plant's decomposition (every run of quasivel does),
        ``quasi_velocity_energy.png`` (created).
    """
    out = Path(out_dir)
    paths = []
    figures = [("desired_velocities", plot_desired), ("velocity_errors", plot_errors), ("control", plot_control)]
    if result.has_plant_decomposition:
        figures.append(("quasi_velocity_energy", plot_quasi_velocity_energy))
    for name, fn in figures:
        fig = fn(result)
        p = out / f"{name}.png"
        fig.savefig(p, dpi=110)
        paths.append(p)
    return paths


def plot_comparison(results: dict, quantity: str = "error"):
    """Overlay of several controllers: one panel per axis of the velocity error (or applied tau)."""
    first = next(iter(results.values()))
    n = first.dof
    rows = 3 if n == 6 else 3
    cols = 2 if n == 6 else 1
    fig = Figure(figsize=(10.0 if n == 6 else 6.5, 7.5))
    FigureCanvasAgg(fig)
    axes = np.atleast_1d(fig.subplots(rows, cols, sharex=True)).T.ravel()
    names = _TAU_NAMES[n] if quantity == "tau" else [f"Δ{k}" for k in first.labels]
    for name, r in results.items():
        step = max(1, len(r.t) // MAX_POINTS)
        data = r.tau if quantity == "tau" else r.error
        for i in range(n):
            axes[i].plot(r.t[::step], data[::step, i], lw=1.1, label=name)
    for i in range(n):
        axes[i].set_title(names[i], loc="left", fontsize=10)
        axes[i].grid(True, alpha=0.3)
    axes[0].legend(fontsize=8, loc="upper right")
    for ax in axes[rows - 1 :: rows]:
        ax.set_xlabel("t [s]")
    fig.suptitle(f"{first.metadata.get('scenario', '')}: "
                 f"{'applied forces / torques' if quantity == 'tau' else 'velocity errors'} by controller", fontsize=10)
    fig.subplots_adjust(left=0.08, right=0.98, top=0.92, bottom=0.07, hspace=0.35, wspace=0.2)
    return fig


def save_comparison(results: dict, out_dir) -> list[Path]:
    """``compare_errors.png`` and ``compare_control.png`` in ``out_dir``."""
    out = Path(out_dir)
    paths = []
    for name, q in (("compare_errors", "error"), ("compare_control", "tau")):
        fig = plot_comparison(results, q)
        p = out / f"{name}.png"
        fig.savefig(p, dpi=100)
        paths.append(p)
    return paths
