"""Thrusters: where each one pushes, how hard it can, and how fast it follows its command.

Fossen (2011), Sec. 11.2.1: a thruster at ``r = [x, y, z]`` (m, body axes, z down) pushing with
force ``f`` (N) along the unit vector ``d`` contributes ``tau = [d; r x d] f`` (eq. 11.24, the
columns of the thrust configuration matrix ``T``, ``tau = T f``). In the horizontal plane
(``nu = [u, v, r]``) a column is ``[d_x, d_y, x d_y - y d_x]``; in the vertical plane
(``nu = [u, w, q]``) it is ``[d_x, d_z, z d_x - x d_z]``: the rows (X, Y, N) and (X, Z, M) of the
6-DOF column.

The thrust follows its command through a first-order lag, a rate limit and the thrust bounds,
applied once per integration step (:func:`thrust_step`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import ConfigError

__all__ = ["Thruster", "Actuators", "thruster_matrix", "thrusters_from_tables", "thrust_step", "ALLOCATION_METHODS",
           "PLANE_ROWS", "axis_capacity", "CONDITION_LIMIT"]

#: Above this condition number of T (its largest over its smallest singular value) a thruster layout is
#: nearly singular: some direction of tau costs that many times more thrust than another, and the
#: allocation amplifies rounding and model error by as much. The BlueROV2 Heavy's is 8.4.
CONDITION_LIMIT = 1e3

#: Rows of the 6-DOF column ``[d; r x d]`` (X Y Z K M N) kept for each plane.
PLANE_ROWS = {None: (0, 1, 2, 3, 4, 5), "horizontal": (0, 1, 5), "vertical": (0, 2, 4)}

#: Allocation methods of :class:`Actuators`: the exact box-constrained least squares, or the clipped pseudo-inverse.
ALLOCATION_METHODS = ("qp", "pinv")

_UNIT_TOL = 1e-6


@dataclass(frozen=True, eq=False)
class Thruster:
    """One thruster (Fossen 2011, Sec. 11.2.1), SI units.

    Parameters
    ----------
    position : ndarray, shape (3,)
        Point of application ``r = [x, y, z]`` in body axes (m, z down); a 3-DOF vehicle gives 3 numbers too.
    direction : ndarray, shape (3,)
        Unit vector ``d`` of positive thrust in body axes; refused unless ``|d| = 1`` within 1e-6.
    f_min, f_max : float
        Thrust bounds (N), ``f_min < f_max``; reverse thrust is negative.
    time_constant : float, optional
        ``T_c`` (s) of the first-order lag from commanded to actual thrust; 0 for none.
    rate_limit : float, optional
        Largest ``|df/dt|`` (N/s); ``inf`` for none.
    name : str, optional
        Identification, e.g. ``"T1"``.
    """

    position: np.ndarray
    direction: np.ndarray
    f_min: float
    f_max: float
    time_constant: float = 0.0
    rate_limit: float = math.inf
    name: str = "T"

    def __post_init__(self):
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731  (frozen dataclass)
        for key in ("position", "direction"):
            try:
                a = np.array(getattr(self, key), dtype=float)
            except (TypeError, ValueError):
                raise ConfigError("must be a list of 3 numbers", key=key) from None
            if a.shape != (3,) or not np.all(np.isfinite(a)):
                raise ConfigError(f"must be 3 finite numbers, got {getattr(self, key)!r}", key=key)
            a.setflags(write=False)
            set_(key, a)
        with np.errstate(over="ignore"):  # a huge component: |d| = inf, refused below
            norm = float(np.linalg.norm(self.direction))
        if abs(norm - 1.0) > _UNIT_TOL:
            raise ConfigError(f"must be a unit vector (|d| = 1 within {_UNIT_TOL:g}), got |d| = {norm:.9g}",
                              key="direction")
        for key in ("f_min", "f_max", "time_constant", "rate_limit"):
            v = getattr(self, key)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)):
                raise ConfigError(f"must be a number, got {v!r}", key=key)
            set_(key, float(v))
        if not (np.isfinite(self.f_min) and np.isfinite(self.f_max) and self.f_min < self.f_max):
            raise ConfigError(f"thrust bounds must be finite with f_min < f_max, got f_min = {self.f_min:g} N, "
                              f"f_max = {self.f_max:g} N", key="f_max")
        if not (np.isfinite(self.time_constant) and self.time_constant >= 0):
            raise ConfigError(f"must be >= 0 s (0: no lag), got {self.time_constant:g}", key="time_constant")
        if not self.rate_limit > 0:
            raise ConfigError(f"must be > 0 N/s (omit it for no limit), got {self.rate_limit:g}", key="rate_limit")

    def column(self, plane: str | None = None) -> np.ndarray:
        """This thruster's column of T: ``[d; r x d]`` (Fossen 2011, eq. 11.24), restricted to a plane.

        Parameters
        ----------
        plane : {None, "horizontal", "vertical"}
            None for 6 DOF (rows X Y Z K M N); "horizontal" (X, Y, N) or "vertical" (X, Z, M).
        """
        col6 = np.concatenate([self.direction, np.cross(self.position, self.direction)])
        return col6[list(PLANE_ROWS[plane])] + 0.0  # + 0.0: no -0.0 entries in T


@dataclass(frozen=True, eq=False)
class Actuators:
    """How generalized forces become thrusts: scenario table ``[actuators]``.

    Parameters
    ----------
    allocation : bool
        True: the law's ``tau`` is allocated to the thrusters, ``tau = T f`` reaches the plant.
    method : {"qp", "pinv"}
        ``"qp"``: exact box-constrained weighted least squares; ``"pinv"``: the clipped pseudo-inverse.
    weights : ndarray, shape (k,), optional
        Positive weights of ``sum(weights * f**2)``; None for all ones.
    """

    allocation: bool = True
    method: str = "qp"
    weights: np.ndarray | None = field(default=None)

    def __post_init__(self):
        if not isinstance(self.allocation, bool):
            raise ConfigError(f"must be true or false, got {self.allocation!r}", key="allocation")
        if self.method not in ALLOCATION_METHODS:
            raise ConfigError(f"must be one of {', '.join(map(repr, ALLOCATION_METHODS))}, got {self.method!r}",
                              key="method")
        if self.weights is not None:
            try:
                w = np.array(self.weights, dtype=float)
            except (TypeError, ValueError):
                raise ConfigError("must be a list of numbers", key="weights") from None
            if w.ndim != 1 or not np.all(np.isfinite(w)) or np.any(w <= 0):
                raise ConfigError(f"must be a list of finite numbers > 0, got {self.weights!r}", key="weights")
            w.setflags(write=False)
            object.__setattr__(self, "weights", w)


def thruster_matrix(thrusters, dof: int, plane: str | None = None) -> np.ndarray:
    """The thrust configuration matrix T, ``tau = T f`` (Fossen 2011, eq. 11.24), shape (n, k).

    Parameters
    ----------
    thrusters : sequence of Thruster
        The k thrusters, in order (column j is thruster j + 1).
    dof : {6, 3}
        Degrees of freedom n of the vehicle.
    plane : {None, "horizontal", "vertical"}
        The plane of a 3-DOF vehicle (None or "horizontal" for 3 DOF means horizontal); ignored for 6 DOF.
    """
    if dof == 6:
        plane = None
    elif plane is None:
        plane = "horizontal"
    n = len(PLANE_ROWS[plane])
    if not thrusters:
        return np.zeros((n, 0))
    return np.column_stack([t.column(plane) for t in thrusters])


def thrusters_from_tables(tables, source=None) -> tuple:
    """Thrusters from ``[[thrusters]]`` tables (vehicle file, or a scenario's ``[plant]`` override).

    Parameters
    ----------
    tables : sequence of mapping
        Keys ``position``, ``direction``, ``f_min``, ``f_max`` and optionally ``name`` (default ``"T<i>"``),
        ``time_constant`` (default 0) and ``rate_limit`` (absent or None: no limit).
    source : str, optional
        The file, named in errors (keys ``thrusters[i].<key>``).
    """
    out = []
    for i, table in enumerate(tables):
        kw = {k: v for k, v in dict(table).items() if v is not None}
        kw.setdefault("name", f"T{i + 1}")
        try:
            out.append(Thruster(**kw))
        except ConfigError as exc:
            raise exc.located(source, prefix=f"thrusters[{i}]") from None
        except TypeError as exc:
            raise ConfigError(f"not a thruster table: {exc}", source=source, key=f"thrusters[{i}]") from None
    return tuple(out)


def axis_capacity(T, f_min, f_max) -> np.ndarray:
    """The largest pure force or moment along each axis the thrusters give within their bounds.

    For axis i and each sign, the linear programme ``max ±tau_i`` s.t. ``T f = tau_i e_i`` (the other
    components zero), ``f_min <= f <= f_max`` (``scipy.optimize.linprog``, HiGHS); the smaller of the two
    signs. This is how ``bluerov2_heavy``'s ``tau_max`` was derived (docs/vehicles.md §4.7).

    Parameters
    ----------
    T : array_like, shape (n, k)
        Thrust configuration matrix.
    f_min, f_max : array_like, shape (k,)
        Thrust bounds (N).

    Returns
    -------
    ndarray, shape (n,)
        N (linear axes), N m (angular axes); 0 for an axis the thrusters cannot push alone.
    """
    from scipy.optimize import linprog

    T = np.asarray(T, dtype=float)
    n, k = T.shape
    bounds = list(zip(np.broadcast_to(f_min, (k,)), np.broadcast_to(f_max, (k,))))
    out = np.zeros(n)
    for i in range(n):
        others = np.delete(T, i, axis=0)
        best = []
        for sign in (1.0, -1.0):
            r = linprog(-sign * T[i], A_eq=others, b_eq=np.zeros(n - 1), bounds=bounds, method="highs")
            best.append(max(0.0, sign * float(T[i] @ r.x)) if r.status == 0 else 0.0)
        out[i] = min(best)
    return out


def thrust_step(f, f_cmd, dt, time_constant, rate_limit, f_min, f_max) -> np.ndarray:
    """Thrust at the end of one step of length dt: lag, then rate limit, then bounds.

    ``f_lag = f_cmd + (f - f_cmd) exp(-dt / T_c)`` (the exact step of ``T_c f_dot = f_cmd - f``
    with ``f_cmd`` held; ``f_lag = f_cmd`` for ``T_c = 0``), then ``|f_next - f| <= rate_limit dt``,
    then ``f_min <= f_next <= f_max``. The kernel applies it at the start of every RK4 step and holds
    ``tau = T f`` over the step.

    Parameters
    ----------
    f : array_like, shape (k,)
        Actual thrust at the start of the step (N).
    f_cmd : array_like, shape (k,)
        Commanded (allocated) thrust (N), held over the step.
    dt : float
        Step length (s), > 0.
    time_constant : array_like, shape (k,) or float
        Lag time constants T_c (s); 0 for none.
    rate_limit : array_like, shape (k,) or float
        Rate limits (N/s); inf for none.
    f_min, f_max : array_like, shape (k,) or float
        Thrust bounds (N).
    """
    f = np.asarray(f, dtype=float)
    f_cmd = np.asarray(f_cmd, dtype=float)
    T_c = np.broadcast_to(np.asarray(time_constant, dtype=float), f.shape)
    with np.errstate(divide="ignore"):
        decay = np.where(T_c > 0, np.exp(-dt / np.where(T_c > 0, T_c, 1.0)), 0.0)
    f_lag = np.where(T_c > 0, f_cmd + (f - f_cmd) * decay, f_cmd)
    step = np.asarray(rate_limit, dtype=float) * dt
    change = f_lag - f
    with np.errstate(invalid="ignore"):  # sign(0) * inf in the branch np.where does not take
        f_rate = np.where(np.abs(change) <= step, f_lag, f + np.sign(change) * step)
    return np.clip(f_rate, f_min, f_max)
