"""Position metrics of a run with a pose reference: errors, cross- and along-track errors, settling.

From the logged pose ``eta`` and the desired pose ``eta_d`` (:attr:`quasivel.sim.result.Result.eta_d`):

* per component of eta: RMS of ``e = eta - eta_d`` (angles wrapped) over the last 10 s, and its
  largest ``|e|`` over the run and over the last 10 s (m, rad);
* the position error's norm ``|p - p_d|`` (m; x, y, z, or the plane's two): the same three;
* for a path (waypoints and the patterns): the cross-track error, the distance from the vehicle to
  the path's polyline, and the along-track error, the component of ``p - p_d`` along the path's
  direction where the desired position is (positive: ahead of it), RMS and largest over the last
  10 s and the run (Fossen 2021, sec. 12.4: the errors in the path-tangential frame);
* for a setpoint: the time to reach the tolerance ``|p - p_target| < tolerance`` first, and to stay
  within it (None if it never does, or leaves it by the end).
"""

from __future__ import annotations

import numpy as np

from .outer_loop import pose_error

__all__ = ["position_metrics", "track_errors", "LAST_WINDOW"]

#: The closing window of the "last 10 s" metrics (s).
LAST_WINDOW = 10.0


def _position_columns(n: int, plane: str | None) -> list[int]:
    return [0, 1, 2] if n == 6 else [0, 1]


def track_errors(p, path) -> tuple[np.ndarray, np.ndarray]:
    """Distance of each point to the polyline, and the unit tangent of the segment nearest to it.

    Parameters
    ----------
    p : ndarray, shape (K, d)
        Points (m).
    path : ndarray, shape (P, d)
        The polyline's vertices (m).

    Returns
    -------
    distance : ndarray, shape (K,)
        Cross-track distance (m).
    tangent : ndarray, shape (K, d)
        The path's direction at the nearest point.
    """
    p, path = np.asarray(p, dtype=float), np.asarray(path, dtype=float)
    a, b = path[:-1], path[1:]
    d = b - a
    L2 = np.maximum(np.einsum("ij,ij->i", d, d), 1e-300)
    # per point and segment: the projection parameter, clipped to the segment
    u = np.clip(np.einsum("kij,ij->ki", p[:, None, :] - a[None], d) / L2, 0.0, 1.0)
    q = a[None] + u[..., None] * d[None]
    dist = np.linalg.norm(p[:, None, :] - q, axis=2)
    j = np.argmin(dist, axis=1)
    k = np.arange(p.shape[0])
    return dist[k, j], d[j] / np.sqrt(L2[j])[:, None]


def _stats(x, last) -> dict:
    x = np.abs(np.asarray(x, dtype=float))
    return {"rms_last_10s": float(np.sqrt(np.mean(x[last] ** 2))), "max_abs_last_10s": float(np.max(x[last])),
            "max_abs": float(np.max(x))}


def position_metrics(t, eta, eta_d, reference) -> dict:
    """The position metrics of a run (module docstring): the ``position`` entry of ``summary.json``.

    Parameters
    ----------
    t : ndarray, shape (K,)
        Sample times (s).
    eta, eta_d : ndarray, shape (K, n)
        Pose and desired pose (m, rad).
    reference : PoseReference
        The run's reference (its names, path, target and tolerance).
    """
    t = np.asarray(t, dtype=float)
    eta, eta_d = np.asarray(eta, dtype=float), np.asarray(eta_d, dtype=float)
    n = eta.shape[1]
    last = t >= t[-1] - LAST_WINDOW
    e = pose_error(eta, eta_d)
    out: dict = {"axes": {name: _stats(e[:, i], last) for i, name in enumerate(reference.names)}}
    pc = _position_columns(n, reference.plane)
    out["position_error"] = _stats(np.linalg.norm(e[:, pc], axis=1), last)
    if reference.path is not None:
        path = reference.path[:, pc]
        cross, _ = track_errors(eta[:, pc], path)
        _, tangent = track_errors(eta_d[:, pc], path)
        out["cross_track"] = _stats(cross, last)
        out["along_track"] = _stats(np.einsum("ki,ki->k", eta[:, pc] - eta_d[:, pc], tangent), last)
    if reference.kind == "pose":
        dist = np.linalg.norm(eta[:, pc] - reference.poses[0, pc], axis=1)
        inside = dist < reference.tolerance
        reach = float(t[np.argmax(inside)]) if inside.any() else None
        stay = None
        if inside[-1]:
            out_idx = np.flatnonzero(~inside)
            stay = float(t[0]) if out_idx.size == 0 else float(t[out_idx[-1] + 1])
        out["tolerance"] = reference.tolerance
        out["time_to_reach"] = reach
        out["time_to_stay_within"] = stay
        out["final_distance"] = float(dist[-1])
    return out
