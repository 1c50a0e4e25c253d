"""Figures in the style of Herman & Adamski (2017), Figs. 3-9, from a Result only.

Each figure has two panels, a) linear and b) angular quantities:
``desired_velocities.png`` (Fig. 3), ``velocity_errors.png`` (Figs. 4, 6, 8) and
``control.png`` (Figs. 5, 7, 9).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

__all__ = ["plot_desired", "plot_errors", "plot_control", "save_figures"]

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


def save_figures(result, out_dir) -> list[Path]:
    """Write the three figures as PNG files into ``out_dir``; returns their paths.

    Parameters
    ----------
    result : Result
        A logged run (:func:`quasivel.simulate`).
    out_dir : str or Path
        Folder of ``desired_velocities.png``, ``velocity_errors.png`` and ``control.png`` (created).
    """
    out = Path(out_dir)
    paths = []
    for name, fn in (("desired_velocities", plot_desired), ("velocity_errors", plot_errors),
                     ("control", plot_control)):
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
