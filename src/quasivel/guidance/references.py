"""Pose references: what the vehicle is to do, as a target pose ``r(t)`` and a reference model.

A :class:`PoseReference` is a piecewise-linear target ``r(t)`` (NED, Euler angles; held outside
its time range), the third-order reference model that turns it into a smooth, feasible
``eta_d(t)`` with ``eta_d_dot`` and ``eta_d_ddot`` (:mod:`quasivel.guidance.reference_model`), and
the outer loop's gains ``K_p`` (:mod:`quasivel.guidance.outer_loop`). The builders below write
the targets users ask for:

* :func:`setpoint`: hold a pose (station keeping);
* :func:`waypoints`: straight segments at a speed, the heading along the path or the points' own,
  turning in place at each corner at ``turn_rate`` and stopping there for ``stop`` seconds;
* :func:`lawnmower`, :func:`square`, :func:`circle`: the survey patterns, as waypoints at a depth;
* :func:`trajectory`: a time-stamped table (from a CSV file, :func:`read_trajectory_csv`).

The reference model starts at rest at the vehicle's initial pose, so that ``eta_d(0) = eta(0)``
and the first seconds are not a step; an angle of the target is taken the short way round from
the vehicle's (multiples of 2 pi are removed).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from ..model.kinematics import J
from .outer_loop import angle_indices
from .reference_model import ReferenceModel

__all__ = ["PoseReference", "refuse_pose", "setpoint", "waypoints", "lawnmower", "square", "circle", "trajectory",
           "read_trajectory_csv", "ETA_NAMES", "MAX_POSITION", "MAX_SPEED"]

#: The components of eta by number of DOF and plane.
ETA_NAMES = {6: ("x", "y", "z", "phi", "theta", "psi"), "horizontal": ("x", "y", "psi"),
             "vertical": ("x", "z", "theta")}
#: Largest |position| (m) of a target, and largest speed (m/s) of a path.
MAX_POSITION = 1e7
MAX_SPEED = 100.0


def _names(n: int, plane: str | None) -> tuple[str, ...]:
    return ETA_NAMES[6] if n == 6 else ETA_NAMES[plane or "horizontal"]


def _finite(x, key: str, what: str) -> np.ndarray:
    try:
        a = np.array(x, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise ConfigError(f"must be {what}", key=key) from None
    if not np.all(np.isfinite(a)):
        raise ConfigError(f"must be finite numbers ({what})", key=key)
    if a.size and np.max(np.abs(a)) > MAX_POSITION:
        raise ConfigError(f"|entries| must be <= {MAX_POSITION:g} (m, rad), got {np.max(np.abs(a)):g}", key=key)
    return a


def _positive(x, key: str, unit: str, limit: float = math.inf) -> float:
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x) or not 0 < x <= limit:
        bound = "" if limit == math.inf else f" and <= {limit:g}"
        raise ConfigError(f"must be a finite number > 0{bound} ({unit}), got {x!r}", key=key)
    return float(x)


@dataclass(frozen=True, eq=False)
class PoseReference:
    """A pose reference: target ``r(t)``, reference model and outer-loop gains (module docstring).

    Parameters
    ----------
    times : ndarray, shape (T,)
        Increasing breakpoints of the target (s); one row: a constant target.
    poses : ndarray, shape (T, n)
        Target pose at the breakpoints (m, rad; NED, Euler angles).
    K_p : ndarray, shape (n,)
        Outer-loop gains (1/s).
    model : ReferenceModel
        The reference model.
    plane : {None, "horizontal", "vertical"}
        For 3 DOF: the plane.
    path : ndarray, shape (P, n), optional
        The polyline of a path reference (waypoints and the patterns), for the cross- and
        along-track errors; None for a setpoint or a trajectory.
    name, kind : str
        Label, and the ``[reference] type`` it was built from.
    tolerance : float
        Position tolerance (m) of the "time to reach and stay within" metric.
    """

    times: np.ndarray
    poses: np.ndarray
    K_p: np.ndarray
    model: ReferenceModel
    plane: str | None = None
    path: np.ndarray | None = None
    name: str = "pose"
    kind: str = "pose"
    tolerance: float = 0.1
    _cache: dict = field(default_factory=dict, repr=False)

    def __post_init__(self):
        t = np.array(self.times, dtype=float).reshape(-1)
        P = np.array(self.poses, dtype=float).reshape(t.size, -1)
        n = P.shape[1]
        if n not in (3, 6):
            raise ConfigError(f"a pose has 3 or 6 components, got {n}", key="reference")
        if np.any(np.diff(t) <= 0):
            raise ConfigError("times must be strictly increasing", key="reference.times")
        K_p = np.array(self.K_p, dtype=float).reshape(-1)
        if K_p.size == 1:
            K_p = np.full(n, K_p[0])
        if K_p.size != n or not np.all(np.isfinite(K_p)) or np.any(K_p <= 0):
            raise ConfigError(f"must be {n} finite numbers > 0 (1/s), one per DOF, got {K_p.tolist()}",
                              key="guidance.K_p")
        if self.model.dof != n:
            raise ConfigError(f"must have {n} entries, one per DOF, got {self.model.dof}",
                              key="guidance.reference_model")
        for k, v in (("times", t), ("poses", P), ("K_p", K_p)):
            v.setflags(write=False)
            object.__setattr__(self, k, v)

    @property
    def dof(self) -> int:
        """Degrees of freedom (3 or 6)."""
        return self.poses.shape[1]

    @property
    def names(self) -> tuple[str, ...]:
        """The components of eta: ``x, y, z, phi, theta, psi``, ``x, y, psi`` or ``x, z, theta``."""
        return _names(self.dof, self.plane)

    def target(self, t) -> np.ndarray:
        """The target ``r(t)``, shape ``(len(t), n)`` (piecewise linear, held outside its range).

        Parameters
        ----------
        t : array_like
            Times (s).
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        if self.times.size == 1:
            return np.tile(self.poses[0], (t.size, 1))
        return np.column_stack([np.interp(t, self.times, self.poses[:, i]) for i in range(self.dof)])

    def target_from(self, eta0, t) -> np.ndarray:
        """The target at ``t``, each angle moved by whole turns to within pi of ``eta0``'s at t = 0.

        Parameters
        ----------
        eta0 : array_like, shape (n,)
            The vehicle's initial pose (m, rad).
        t : array_like
            Times (s).
        """
        r = self.target(t)
        for i in angle_indices(self.dof):
            r[:, i] -= 2.0 * np.pi * np.round((r[0, i] - float(eta0[i])) / (2.0 * np.pi))
        return r

    def tabulate(self, eta0, dt: float, n_steps: int, stride: int = 1, compiled: bool = True) -> np.ndarray:
        """``[eta_d, eta_d_dot, eta_d_ddot]`` (3n columns) at steps ``0, stride, ...`` (and ``n_steps``).

        The reference model integrated by RK4 at ``dt`` from rest at ``eta0``, the target held over
        each step.

        Parameters
        ----------
        eta0 : array_like, shape (n,)
            The vehicle's initial pose (m, rad).
        dt : float
            Step (s).
        n_steps : int
            Steps of the run.
        stride : int
            Steps between two returned rows.
        compiled : bool
            The compiled form (:func:`quasivel.guidance.kernel.reference_model_table`, the default)
            or the NumPy one (:func:`quasivel.guidance.reference_model.tabulate`).
        """
        eta0 = np.asarray(eta0, dtype=float)
        r = self.target_from(eta0, np.arange(n_steps + 1) * dt)
        m = self.model
        if compiled:
            from .kernel import reference_model_table

            return reference_model_table(np.ascontiguousarray(r), np.array(eta0), np.array(m.omega),
                                         np.array(m.zeta), np.array(m.v_max), np.array(m.a_max), float(dt),
                                         int(stride))
        from .reference_model import tabulate

        return tabulate(m, r, eta0, dt, stride)

    def feedforward(self, eta0, t_final: float, samples: int = 2001) -> np.ndarray:
        """The feed-forward body velocity ``J(eta_d)^-1 eta_d_dot`` at ``samples`` times over the run.

        What ``nu_d`` is when the vehicle is on its reference: the velocity range Theorem 1's
        dissipativity check and the matched controllers' ``nu_bar`` use.

        Parameters
        ----------
        eta0 : array_like, shape (n,)
            The vehicle's initial pose (m, rad).
        t_final : float
            Horizon (s).
        samples : int
            Number of times.
        """
        key = (tuple(np.asarray(eta0, dtype=float)), float(t_final), samples)
        if key not in self._cache:
            steps = samples - 1
            table = self.tabulate(eta0, t_final / steps, steps)
            n = self.dof
            out = np.empty((table.shape[0], n))
            for k, row in enumerate(table):
                eta_d = row[:n].copy()
                if n == 6:
                    eta_d[4] = np.clip(eta_d[4], -1.5, 1.5)  # J^-1 exists away from the pitch singularity
                out[k] = np.linalg.solve(J(eta_d, self.plane), row[n:2 * n])
            self._cache.clear()
            self._cache[key] = out
        return self._cache[key]

    def __call__(self, t) -> np.ndarray:
        """The feed-forward body velocity on the reference from its first target pose, at ``t`` (m/s, rad/s).

        What nu_d is when the vehicle is on its reference (:meth:`feedforward` from ``target(0)``):
        the velocity scale a matched controller and Theorem 1's check use.

        Parameters
        ----------
        t : float or array_like
            Time(s) (s).
        """
        t_arr = np.atleast_1d(np.asarray(t, dtype=float))
        horizon = max(float(np.max(t_arr)), float(self.times[-1]), 1.0)
        ff = self.feedforward(self.target(0.0)[0], horizon)
        grid = np.linspace(0.0, horizon, ff.shape[0])
        out = np.column_stack([np.interp(t_arr, grid, ff[:, i]) for i in range(self.dof)])
        return out[0] if np.ndim(t) == 0 else out

    def describe(self) -> str:
        """One line saying what this reference is, e.g. for ``quasivel run``."""
        what = {"pose": f"hold the pose {_fmt(self.poses[0])}",
                "trajectory": f"a trajectory of {self.times.size} rows over t = {self.times[0]:g}..{self.times[-1]:g} s"}
        text = what.get(self.kind, f"{self.kind}: {0 if self.path is None else len(self.path)} waypoints, "
                                   f"over t = 0..{self.times[-1]:g} s")
        return (f"{self.name}: {text} (pose reference; outer loop K_p = {_fmt(self.K_p)} 1/s, reference model "
                f"omega = {_fmt(self.model.omega)} rad/s)")


def refuse_pose(reference, path: str, source: str | None = None) -> None:
    """A one-line ConfigError if ``reference`` is a pose reference, which ``path`` does not carry yet.

    Parameters
    ----------
    reference : VelocityReference or PoseReference
        The scenario's reference.
    path : str
        The path that refuses it, e.g. ``"quasivel codegen"``.
    source : str, optional
        The scenario file.
    """
    if isinstance(reference, PoseReference):
        raise ConfigError(f"{path} cannot run a pose reference yet (type = \"{reference.kind}\", the outer loop "
                          "of quasivel.guidance): run it with quasivel run or quasivel compare", source=source,
                          key="reference.type")


def _fmt(a) -> str:
    return np.array2string(np.asarray(a), precision=4, separator=", ", suppress_small=True, max_line_width=10**6)


# ----------------------------------------------------------------------------- builders
def setpoint(pose, K_p, model: ReferenceModel, plane: str | None = None, name: str = "pose",
             tolerance: float = 0.1) -> PoseReference:
    """Hold a pose (station keeping).

    Parameters
    ----------
    pose : array_like, shape (n,)
        ``[x, y, z, phi, theta, psi]`` (m, rad; NED, as eta), or the plane's 3 components.
    K_p : array_like, shape (n,)
        Outer-loop gains (1/s).
    model : ReferenceModel
        The reference model.
    plane : {None, "horizontal", "vertical"}
        For 3 DOF: the plane.
    name : str
        Label.
    tolerance : float
        Position tolerance (m) of the settling metric.
    """
    p = _finite(pose, "reference.setpoint", "a list of numbers (m, rad)").reshape(-1)
    n = model.dof
    if p.size != n:
        raise ConfigError(f"must have {n} entries ({', '.join(_names(n, plane))}; m, rad), got {p.size}",
                          key="reference.setpoint")
    return PoseReference(np.zeros(1), p.reshape(1, n), K_p, model, plane, None, name, "pose", tolerance)


def _points(points, n: int, plane: str | None, heading: str) -> np.ndarray:
    """Waypoint rows as full poses (n columns): 6 DOF ``[x, y, z, psi]`` (or ``[x, y, z]`` with the
    heading along the path), horizontal ``[x, y, psi]`` (or ``[x, y]``), vertical ``[x, z]``."""
    key = "reference.points"
    P = _finite(points, key, "a list of rows of numbers (m, rad)")
    if P.ndim != 2 or P.shape[0] < 2:
        raise ConfigError(f"must be a list of at least 2 rows, got {P.shape[0] if P.ndim == 2 else 'no rows'}",
                          key=key)
    full = {6: (4, "[x, y, z, psi]"), "horizontal": (3, "[x, y, psi]"), "vertical": (2, "[x, z]")}
    width, text = full[6 if n == 6 else plane or "horizontal"]
    ok = {width, width - 1} if heading == "path" and width != 2 else {width}
    if P.shape[1] not in ok:
        raise ConfigError(f"each row must be {text} (m, rad) for this vehicle, got rows of {P.shape[1]}", key=key)
    out = np.zeros((P.shape[0], n))
    if n == 6:
        out[:, :3] = P[:, :3]
        if P.shape[1] == 4:
            out[:, 5] = P[:, 3]
    elif plane == "vertical":
        out[:, :2] = P
    else:
        out[:, :2] = P[:, :2]
        if P.shape[1] == 3:
            out[:, 2] = P[:, 2]
    return out


def waypoints(points, speed: float, K_p, model: ReferenceModel, plane: str | None = None, *,
              heading: str = "path", turn_rate: float = 0.3, stop: float = 0.0, name: str = "waypoints",
              kind: str = "waypoints", tolerance: float = 0.1) -> PoseReference:
    """Straight segments between waypoints at ``speed``, turning in place at the corners.

    The target runs along each segment at ``speed``; at each waypoint it holds the position for
    ``stop`` seconds, and for as long as the heading needs to turn to the next segment's at
    ``turn_rate``. With ``heading = "path"`` the heading is the direction of each segment in the
    horizontal plane (a vertical segment keeps the previous one); with ``"points"`` it goes
    linearly from one waypoint's psi to the next. In the vertical plane there is no heading.

    Parameters
    ----------
    points : array_like, shape (P, 4), (P, 3) or (P, 2)
        Waypoints (m, rad; NED): 6 DOF ``[x, y, z, psi]``, horizontal ``[x, y, psi]``, vertical
        ``[x, z]``; with ``heading = "path"`` the psi column may be left out.
    speed : float
        Speed along the segments (m/s).
    K_p : array_like, shape (n,)
        Outer-loop gains (1/s).
    model : ReferenceModel
        The reference model.
    plane : {None, "horizontal", "vertical"}
        For 3 DOF: the plane.
    heading : {"path", "points"}
        Where the heading comes from.
    turn_rate : float
        Yaw rate of the target's turn at a corner (rad/s).
    stop : float
        Time held at each waypoint (s).
    name, kind : str
        Label and type.
    tolerance : float
        Position tolerance (m) of the settling metric.
    """
    if heading not in ("path", "points"):
        raise ConfigError(f"must be 'path' or 'points', got {heading!r}", key="reference.heading")
    speed = _positive(speed, "reference.speed", "m/s", MAX_SPEED)
    turn_rate = _positive(turn_rate, "reference.turn_rate", "rad/s", 100.0)
    if isinstance(stop, bool) or not isinstance(stop, (int, float)) or not (math.isfinite(stop) and stop >= 0):
        raise ConfigError(f"must be a finite number >= 0 (s), got {stop!r}", key="reference.stop")
    n = model.dof
    W = _points(points, n, plane, heading)
    pos = [0, 1, 2] if n == 6 else [0, 1]
    yaw = 5 if n == 6 else (2 if plane != "vertical" else None)
    if heading == "path" and yaw is not None:
        h = np.zeros(len(W))
        last = W[0, yaw]
        for i in range(len(W) - 1):
            d = W[i + 1, :2] - W[i, :2]
            if np.hypot(*d) > 1e-9:
                last = math.atan2(d[1], d[0])
            h[i] = last
        h[-1] = h[-2]
        h = np.unwrap(h)
        W[:, yaw] = h
    times, rows = [0.0], [W[0].copy()]
    t = 0.0
    for i in range(len(W) - 1):
        seg = W[i + 1, pos] - W[i, pos]
        length = float(np.linalg.norm(seg))
        if heading == "path" and yaw is not None:
            end = W[i + 1].copy()
            end[yaw] = W[i, yaw]  # along the segment at its own heading
        else:
            end = W[i + 1].copy()
        duration = length / speed
        if duration <= 0 and (heading == "path" or yaw is None):
            raise ConfigError(f"waypoints {i} and {i + 1} are the same point", key="reference.points")
        if duration > 0:
            t += duration
            times.append(t)
            rows.append(end)
        if i + 1 < len(W) - 1 or stop > 0:
            turn = abs(W[i + 1, yaw] - end[yaw]) / turn_rate if yaw is not None else 0.0
            hold = max(stop, turn)
            if hold > 0:
                t += hold
                times.append(t)
                rows.append(W[i + 1].copy())
    return PoseReference(np.array(times), np.array(rows), K_p, model, plane, W, name, kind, tolerance)


def lawnmower(origin, legs: int, length: float, spacing: float, depth: float, speed: float, K_p,
              model: ReferenceModel, plane: str | None = None, **kw) -> PoseReference:
    """A survey's lawnmower: ``legs`` parallel legs of ``length`` along north, ``spacing`` apart to the east.

    Parameters
    ----------
    origin : array_like, shape (2,)
        North and east of the first leg's start (m).
    legs : int
        Number of legs (>= 1).
    length, spacing : float
        Leg length and spacing between legs (m).
    depth : float
        z of the pattern (m, NED: positive down); ignored in the horizontal plane.
    speed : float
        Speed along the legs (m/s).
    K_p, model, plane, **kw
        As :func:`waypoints`.
    """
    x0, y0 = _origin(origin, "reference.origin")
    if isinstance(legs, bool) or not isinstance(legs, int) or not 1 <= legs <= 1000:
        raise ConfigError(f"must be an integer 1..1000, got {legs!r}", key="reference.legs")
    length = _positive(length, "reference.length", "m", MAX_POSITION)
    spacing = _positive(spacing, "reference.spacing", "m", MAX_POSITION)
    pts = []
    for j in range(legs):
        a, b = (x0, x0 + length) if j % 2 == 0 else (x0 + length, x0)
        pts += [(a, y0 + j * spacing), (b, y0 + j * spacing)]
    return waypoints(_at_depth(pts, depth, model.dof, plane), speed, K_p, model, plane, kind="lawnmower", **kw)


def square(origin, side: float, depth: float, speed: float, K_p, model: ReferenceModel, plane: str | None = None,
           laps: int = 1, **kw) -> PoseReference:
    """A square of ``side`` at a depth: north, east, south, west, back to ``origin``, ``laps`` times.

    Parameters
    ----------
    origin : array_like, shape (2,)
        North and east of the first corner (m).
    side : float
        Side (m).
    depth : float
        z (m, NED); ignored in the horizontal plane.
    speed : float
        Speed along the sides (m/s).
    K_p, model, plane, **kw
        As :func:`waypoints`.
    laps : int
        Times round.
    """
    x0, y0 = _origin(origin, "reference.origin")
    side = _positive(side, "reference.side", "m", MAX_POSITION)
    laps = _laps(laps)
    corners = [(x0, y0), (x0 + side, y0), (x0 + side, y0 + side), (x0, y0 + side)]
    pts = corners * laps + [corners[0]]
    return waypoints(_at_depth(pts, depth, model.dof, plane), speed, K_p, model, plane, kind="square", **kw)


def circle(center, radius: float, depth: float, speed: float, K_p, model: ReferenceModel,
           plane: str | None = None, laps: int = 1, segments: int = 36, **kw) -> PoseReference:
    """A circle of ``radius`` about ``center`` at a depth, clockwise seen from above, as ``segments`` chords per lap.

    It starts at ``center - [radius, 0]``, south of the centre.

    Parameters
    ----------
    center : array_like, shape (2,)
        North and east of the centre (m).
    radius : float
        Radius (m).
    depth : float
        z (m, NED); ignored in the horizontal plane.
    speed : float
        Speed along the chords (m/s).
    K_p, model, plane, **kw
        As :func:`waypoints`.
    laps : int
        Times round.
    segments : int
        Chords per lap.
    """
    xc, yc = _origin(center, "reference.center")
    radius = _positive(radius, "reference.radius", "m", MAX_POSITION)
    laps = _laps(laps)
    a = np.pi + 2.0 * np.pi * np.arange(segments * laps + 1) / segments
    pts = list(zip(xc + radius * np.cos(a), yc + radius * np.sin(a)))
    kw.setdefault("turn_rate", 10.0)  # the chords' corners are small: no stop to turn
    return waypoints(_at_depth(pts, depth, model.dof, plane), speed, K_p, model, plane, kind="circle", **kw)


def _origin(x, key):
    a = _finite(x, key, "2 numbers [north, east] (m)").reshape(-1)
    if a.size != 2:
        raise ConfigError(f"must be 2 numbers [north, east] (m), got {a.size}", key=key)
    return float(a[0]), float(a[1])


def _laps(laps):
    if isinstance(laps, bool) or not isinstance(laps, int) or not 1 <= laps <= 1000:
        raise ConfigError(f"must be an integer 1..1000, got {laps!r}", key="reference.laps")
    return laps


def _at_depth(pts, depth, n, plane):
    if n == 6:
        if isinstance(depth, bool) or not isinstance(depth, (int, float)) or not abs(depth) <= MAX_POSITION:
            raise ConfigError(f"must be a finite number (m, NED: positive down), got {depth!r}", key="reference.depth")
        return [[x, y, float(depth)] for x, y in pts]
    if plane == "vertical":
        raise ConfigError("survey patterns are in the horizontal plane; this scenario is in the vertical plane: "
                          "use type = \"waypoints\"", key="reference.type")
    return [[x, y] for x, y in pts]


def trajectory(times, poses, K_p, model: ReferenceModel, plane: str | None = None, name: str = "trajectory",
               tolerance: float = 0.1) -> PoseReference:
    """A time-stamped pose table, linear between rows, smoothed by the reference model.

    Parameters
    ----------
    times : array_like, shape (T,)
        Strictly increasing times (s).
    poses : array_like, shape (T, n)
        Poses (m, rad).
    K_p, model, plane, name, tolerance
        As :func:`setpoint`.
    """
    t = _finite(times, "reference.file", "times (s)").reshape(-1)
    P = _finite(poses, "reference.file", "poses (m, rad)")
    if P.ndim != 2 or P.shape != (t.size, model.dof):
        raise ConfigError(f"needs {model.dof} pose columns and one row per time", key="reference.file")
    if t.size < 1 or np.any(np.diff(t) <= 0):
        raise ConfigError("its times (column t) must be strictly increasing", key="reference.file")
    return PoseReference(t, P, K_p, model, plane, None, name, "trajectory", tolerance)


def read_trajectory_csv(path, n: int, plane: str | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Read a trajectory file: a header ``t, x, y, z, phi, theta, psi`` (the DOF's components) and rows.

    Parameters
    ----------
    path : str or Path
        The CSV file.
    n : int
        Degrees of freedom.
    plane : {None, "horizontal", "vertical"}
        For 3 DOF: the plane (its columns are ``x, y, psi`` or ``x, z, theta``).

    Returns
    -------
    times : ndarray, shape (T,)
    poses : ndarray, shape (T, n)

    Raises
    ------
    ConfigError
        Naming the file: missing, without the columns, or with a value that is not a number.
    """
    import csv

    path = Path(path)
    names = ("t",) + _names(n, plane)
    try:
        with open(path, newline="", encoding="utf-8") as f:
            rows = list(csv.reader(f))
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"cannot read the trajectory: {exc.strerror if isinstance(exc, OSError) else exc}",
                          source=str(path)) from None
    if not rows:
        raise ConfigError("is empty: it needs a header " + ", ".join(names), source=str(path))
    header = [h.strip() for h in rows[0]]
    missing = [c for c in names if c not in header]
    if missing:
        raise ConfigError(f"has no column(s) {', '.join(missing)}: the header must name {', '.join(names)}",
                          source=str(path))
    idx = [header.index(c) for c in names]
    data = np.empty((len(rows) - 1, len(names)))
    for r, row in enumerate(rows[1:]):
        try:
            data[r] = [float(row[i]) for i in idx]
        except (ValueError, IndexError):
            raise ConfigError(f"row {r + 2} is not {len(names)} numbers: {','.join(row)[:80]}", source=str(path)) from None
    if data.shape[0] == 0:
        raise ConfigError("has a header but no rows", source=str(path))
    if not np.all(np.isfinite(data)):
        raise ConfigError("has non-finite values (nan or inf)", source=str(path))
    return data[:, 0], data[:, 1:]
