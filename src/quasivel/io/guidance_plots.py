"""Figures of a run with a pose reference: the path in the plane, and the pose errors.

* ``path.png``: the vehicle's track and the desired one (the reference model's ``eta_d``) in the
  horizontal plane (north up, east right), the waypoints' polyline where there is one, and for
  6 DOF a second panel in the x-z plane (north against depth);
* ``position_errors.png``: ``e = eta - eta_d`` per component (m, rad; angles wrapped).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..guidance.outer_loop import pose_error

__all__ = ["plot_path", "plot_pose_errors", "save_guidance_figures"]


def plot_path(result, reference, description: str | None = None) -> Figure:
    """The track in the plane (and depth for 6 DOF) with the desired track and the path.

    Parameters
    ----------
    result : Result
        A run with ``eta_d``.
    reference : PoseReference
        Its reference (the waypoints' polyline).
    description : str, optional
        Shown in the title.
    """
    n = result.dof
    vertical = result.plane == "vertical"
    six = n == 6
    fig = Figure(figsize=(11.0 if six else 6.5, 5.5), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 2 if six else 1, squeeze=False)[0]
    ax = axes[0]
    # north up, east right (NED x north, y east); in the vertical plane x right, depth down
    east, north = (result.eta[:, 1], result.eta[:, 0]) if not vertical else (result.eta[:, 0], result.eta[:, 1])
    east_d, north_d = ((result.eta_d[:, 1], result.eta_d[:, 0]) if not vertical
                       else (result.eta_d[:, 0], result.eta_d[:, 1]))
    if reference.path is not None:
        P = reference.path
        px, py = (P[:, 1], P[:, 0]) if not vertical else (P[:, 0], P[:, 1])
        ax.plot(px, py, color="0.7", lw=1.0, ls=":", marker="o", ms=3, label="waypoints")
    ax.plot(east_d, north_d, color="C1", lw=1.2, ls="--", label="desired (reference model)")
    ax.plot(east, north, color="C0", lw=1.4, label="vehicle")
    ax.plot(east[:1], north[:1], "ks", ms=4, label="start")
    if vertical:
        ax.set_xlabel("x (north, m)")
        ax.set_ylabel("z (down, m)")
        ax.invert_yaxis()
    else:
        ax.set_xlabel("y (east, m)")
        ax.set_ylabel("x (north, m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    ax.set_title("track in the vertical plane" if vertical else "track seen from above")
    if six:  # the x-z plane: north against depth (down), the vertical profile of the track
        ax = axes[1]
        if reference.path is not None:
            ax.plot(reference.path[:, 0], reference.path[:, 2], color="0.7", lw=1.0, ls=":", marker="o", ms=3,
                    label="waypoints")
        ax.plot(result.eta_d[:, 0], result.eta_d[:, 2], color="C1", lw=1.2, ls="--", label="desired")
        ax.plot(result.eta[:, 0], result.eta[:, 2], color="C0", lw=1.4, label="vehicle")
        ax.plot(result.eta[:1, 0], result.eta[:1, 2], "ks", ms=4, label="start")
        ax.invert_yaxis()
        ax.set_xlabel("x (north, m)")
        ax.set_ylabel("z (depth, m)")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc="best")
        ax.set_title("track in the x-z plane (depth)")
    title = "Pose reference: the track"
    fig.suptitle(f"{title} — {description}" if description else title, fontsize=10)
    return fig


def plot_pose_errors(result, description: str | None = None) -> Figure:
    """``eta - eta_d`` per component against time.

    Parameters
    ----------
    result : Result
        A run with ``eta_d``.
    description : str, optional
        Shown in the title.
    """
    n = result.dof
    e = pose_error(result.eta, result.eta_d)
    fig = Figure(figsize=(10.0 if n == 6 else 6.5, 6.5), layout="constrained")
    FigureCanvasAgg(fig)
    lin = [0, 1, 2] if n == 6 else [0, 1]
    ang = [3, 4, 5] if n == 6 else [2]
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    for k in lin:
        ax1.plot(result.t, e[:, k], lw=1.1, label=result.eta_labels[k])
    for k in ang:
        ax2.plot(result.t, e[:, k], lw=1.1, label=result.eta_labels[k])
    ax1.set_ylabel("position error (m)")
    ax2.set_ylabel("attitude error (rad)")
    ax2.set_xlabel("t (s)")
    for ax in (ax1, ax2):
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc="upper right", ncol=len(lin))
    title = "Pose error eta - eta_d"
    fig.suptitle(f"{title} — {description}" if description else title, fontsize=10)
    return fig


def save_guidance_figures(result, reference, out_dir, description: str | None = None, dpi: int = 150) -> list[Path]:
    """Write ``path.png`` and ``position_errors.png`` (and PDFs of the same names) into ``out_dir``.

    Parameters
    ----------
    result : Result
        A run with ``eta_d``.
    reference : PoseReference
        Its reference.
    out_dir : str or Path
        The folder (exists).
    description : str, optional
        Shown in the titles.
    dpi : int
        Resolution of the PNGs.
    """
    out = Path(out_dir)
    paths = []
    for name, fig in (("path", plot_path(result, reference, description)),
                      ("position_errors", plot_pose_errors(result, description))):
        p = out / f"{name}.png"
        fig.savefig(p, dpi=dpi)
        fig.savefig(out / f"{name}.pdf")
        paths.append(p)
    return paths
