"""The ``[reference]`` pose types and the ``[guidance]`` table of a scenario file.

::

    [reference]
    type = "pose"                       # pose | waypoints | lawnmower | square | circle | trajectory
    setpoint = [0, 0, 2, 0, 0, 0]       # m, rad (NED, as eta)

    [guidance]
    K_p = [0.4, 0.4, 0.4, 1, 1, 0.5]    # 1/s, one per DOF (the outer loop)
    tolerance = 0.1                     # m: "within tolerance" of the position metrics
    [guidance.reference_model]          # optional: omega (rad/s), zeta, v_max (m/s, rad/s), a_max
    omega = 0.2                         # one number, or one per DOF; default K_p / 2, zeta 1, no limits

The keys of each type (every one checked, unknown ones refused):

* ``pose``: ``setpoint``;
* ``waypoints``: ``points``, ``speed``, optional ``heading`` ("path" or "points"), ``turn_rate``,
  ``stop`` (:func:`quasivel.guidance.references.waypoints`);
* ``lawnmower``: ``origin``, ``legs``, ``length``, ``spacing``, ``depth``, ``speed``;
  ``square``: ``origin``, ``side``, ``depth``, ``speed``, ``laps``; ``circle``: ``center``, ``radius``,
  ``depth``, ``speed``, ``laps``; each also ``heading``, ``turn_rate``, ``stop``;
* ``trajectory``: ``file``, a CSV file (relative to the scenario) with the columns ``t`` and the
  DOF's components of eta.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

import numpy as np

from .. import _config
from ..errors import ConfigError
from . import references as refs
from .reference_model import ReferenceModel

__all__ = ["POSE_TYPES", "is_pose_reference", "pose_reference_from_tables"]

#: The ``[reference] type`` values that make a pose reference.
POSE_TYPES = ("pose", "waypoints", "lawnmower", "square", "circle", "trajectory")

Number = float
Vec = list[Number]
_PATH_KEYS = ("heading", "turn_rate", "stop")
_KEYS = {
    "pose": ("setpoint",),
    "waypoints": ("points", "speed") + _PATH_KEYS,
    "lawnmower": ("origin", "legs", "length", "spacing", "depth", "speed") + _PATH_KEYS,
    "square": ("origin", "side", "depth", "speed", "laps") + _PATH_KEYS,
    "circle": ("center", "radius", "depth", "speed", "laps") + _PATH_KEYS,
    "trajectory": ("file",),
}
_REQUIRED = {"pose": ("setpoint",), "waypoints": ("points", "speed"),
             "lawnmower": ("legs", "length", "spacing", "speed"), "square": ("side", "speed"),
             "circle": ("radius", "speed"), "trajectory": ("file",)}


class _PoseReferenceFile(_config.Closed):
    type: Literal["pose", "waypoints", "lawnmower", "square", "circle", "trajectory"]
    setpoint: Vec | None = None
    points: list[Vec] | None = None
    speed: Number | None = None
    heading: Literal["path", "points"] | None = None
    turn_rate: Number | None = None
    stop: Number | None = None
    origin: Vec | None = None
    legs: int | None = None
    length: Number | None = None
    spacing: Number | None = None
    depth: Number | None = None
    side: Number | None = None
    laps: int | None = None
    center: Vec | None = None
    radius: Number | None = None
    file: str | None = None


class _ReferenceModelFile(_config.Closed):
    omega: Number | Vec | None = None
    zeta: Number | Vec = 1.0
    v_max: Number | Vec = float("inf")
    a_max: Number | Vec = float("inf")


class _GuidanceFile(_config.Closed):
    K_p: Number | Vec
    tolerance: Number = 0.1
    reference_model: _ReferenceModelFile = _ReferenceModelFile()


def is_pose_reference(table: Any) -> bool:
    """Whether a scenario's ``[reference]`` table is one of :data:`POSE_TYPES`.

    Parameters
    ----------
    table : Any
        The table as read from TOML (a dict), or anything else (False).
    """
    return isinstance(table, dict) and table.get("type") in POSE_TYPES


def _model(spec: _ReferenceModelFile, K_p: np.ndarray) -> ReferenceModel:
    n = K_p.size
    omega = 0.5 * K_p if spec.omega is None else spec.omega
    return ReferenceModel(np.broadcast_to(np.asarray(omega, dtype=float), (n,)) if np.ndim(omega) == 0 else omega,
                          spec.zeta, spec.v_max, spec.a_max)


def pose_reference_from_tables(reference: dict, guidance: dict | None, dof: int, plane: str | None,
                               here: Path | None, source: str | None) -> refs.PoseReference:
    """The :class:`~quasivel.guidance.references.PoseReference` of a scenario's ``[reference]`` and ``[guidance]``.

    Parameters
    ----------
    reference : dict
        The ``[reference]`` table (its ``type`` one of :data:`POSE_TYPES`).
    guidance : dict or None
        The ``[guidance]`` table (required: ``K_p``).
    dof : int
        The vehicle's degrees of freedom.
    plane : {None, "horizontal", "vertical"}
        For 3 DOF: the plane.
    here : Path or None
        The scenario's folder (a trajectory file is relative to it).
    source : str or None
        The scenario file, named in errors.

    Raises
    ------
    ConfigError
        Naming the file, the key and the problem.
    """
    spec = _config.parse(_PoseReferenceFile, reference, source=source, prefix="reference")
    if guidance is None:
        raise ConfigError(f"a {spec.type} reference needs a [guidance] table with K_p (1/s, one per DOF: the outer "
                          "loop's gains, docs/guidance.md)", source=source, key="guidance")
    g = _config.parse(_GuidanceFile, guidance, source=source, prefix="guidance")
    given = [k for k in _PoseReferenceFile.model_fields if k != "type" and getattr(spec, k) is not None]
    extra = [k for k in given if k not in _KEYS[spec.type]]
    try:
        if extra:
            raise ConfigError(f"a {spec.type} reference takes only {', '.join(_KEYS[spec.type])}",
                              key=f"reference.{extra[0]}")
        missing = [k for k in _REQUIRED[spec.type] if getattr(spec, k) is None]
        if missing:
            raise ConfigError(f"a {spec.type} reference needs '{missing[0]}'", key=f"reference.{missing[0]}")
        K_p = np.array(g.K_p, dtype=float).reshape(-1)
        if K_p.size == 1:
            K_p = np.full(dof, K_p[0])
        if K_p.size != dof or not np.all(np.isfinite(K_p)) or np.any(K_p <= 0) or np.any(K_p > 1e3):
            raise ConfigError(f"must be {dof} numbers in (0, 1000] (1/s), one per DOF, got {np.asarray(g.K_p).tolist()}",
                              key="guidance.K_p")
        if not (np.isfinite(g.tolerance) and g.tolerance > 0):
            raise ConfigError(f"must be a finite number > 0 (m), got {g.tolerance!r}", key="guidance.tolerance")
        model = _model(g.reference_model, K_p)
        common = dict(K_p=K_p, model=model, plane=plane, tolerance=float(g.tolerance))
        path_kw = {k: getattr(spec, k) for k in _PATH_KEYS if getattr(spec, k) is not None}
        if spec.type == "pose":
            return refs.setpoint(spec.setpoint, name="pose", **common)
        if spec.type == "waypoints":
            return refs.waypoints(spec.points, spec.speed, **common, **path_kw)
        if spec.type == "lawnmower":
            return refs.lawnmower(spec.origin or [0.0, 0.0], spec.legs, spec.length, spec.spacing, spec.depth or 0.0,
                                  spec.speed, **common, **path_kw)
        if spec.type == "square":
            return refs.square(spec.origin or [0.0, 0.0], spec.side, spec.depth or 0.0, spec.speed,
                               laps=spec.laps or 1, **common, **path_kw)
        if spec.type == "circle":
            return refs.circle(spec.center or [0.0, 0.0], spec.radius, spec.depth or 0.0, spec.speed,
                               laps=spec.laps or 1, **common, **path_kw)
        path = Path(spec.file)
        if not path.is_absolute() and here is not None:
            path = here / path
        times, poses = refs.read_trajectory_csv(path, dof, plane)
        return refs.trajectory(times, poses, **common)
    except ConfigError as exc:
        if exc.source is not None:
            raise
        raise exc.located(source) from None
