"""Sensors of the discrete controller: white noise, constant biases and a delay (issue 8, point 3).

At the controller's tick ``t_k = k h`` the measurement is

    ``y_k = [eta, nu](t_k - delay) + [bias_eta + noise_eta * N_eta,k,  bias_nu + noise_nu * N_nu,k]``

with ``N_k`` the row k of ``np.random.Generator(np.random.PCG64(seed)).standard_normal((n_ticks, 2 n))``
(:func:`noise_table`), the state before t = 0 being the initial state, and the delay a whole
number of integration steps (:func:`delay_steps`). With quaternion attitude the angle part of
the eta row is a small rotation, ``q_meas = q ⊗ q(phi_k, theta_k, psi_k)`` (:func:`measure`).
The noise is white at the controller's rate: its standard deviation per sample is the given
one, whatever h (a discrete-time sensor, as a DVL or an IMU sampled at its output rate).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from ..errors import ConfigError
from .attitude import quat_from_euler, quat_product

__all__ = ["Sensors", "delay_steps", "noise_table", "measure", "MAX_DELAY"]

#: Longest measurement delay (s) accepted; beyond it no run of this package converges.
MAX_DELAY = 1e4

_VECTORS = ("noise_eta", "noise_nu", "bias_eta", "bias_nu")
_UNITS = {"noise_eta": "m, rad", "noise_nu": "m/s, rad/s", "bias_eta": "m, rad", "bias_nu": "m/s, rad/s"}


def _seed(x, key: str) -> int:
    if isinstance(x, bool) or not isinstance(x, (int, np.integer)):
        raise ConfigError(f"must be an integer >= 0, got {x!r}", key=key)
    if not 0 <= int(x) < 2**63:
        raise ConfigError(f"must be an integer in [0, 2^63), got {int(x)}", key=key)
    return int(x)


def _numbers(x, key: str) -> np.ndarray:
    """A scalar or a list of numbers as a float array (bools and strings refused)."""
    items = x if isinstance(x, (list, tuple, np.ndarray)) else [x]
    for item in np.asarray(items, dtype=object).reshape(-1):
        if isinstance(item, (bool, np.bool_)) or not isinstance(item, (int, float, np.integer, np.floating)):
            raise ConfigError(f"must be a number or a list of numbers ({_UNITS.get(key, 's')}), got {item!r}",
                              key=key)
    a = np.array(x, dtype=float)
    if a.ndim > 1:
        raise ConfigError(f"must be a number or a list of numbers, got shape {a.shape}", key=key)
    if not np.all(np.isfinite(a)):
        raise ConfigError(f"must be finite, got {a.tolist()}", key=key)
    return a


#: The largest bias or noise standard deviation of each vector: (linear, angular) limit and units. A
#: position error of 10 km, an attitude error of pi, 100 m/s or 10 rad/s is beyond any navigation
#: sensor of these vehicles; a larger number is a typing error, not a sensor.
_RANGES = {"noise_eta": (1e4, math.pi, ("m", "rad")), "bias_eta": (1e4, math.pi, ("m", "rad")),
           "noise_nu": (100.0, 10.0, ("m/s", "rad/s")), "bias_nu": (100.0, 10.0, ("m/s", "rad/s"))}


@dataclass(frozen=True, eq=False)
class Sensors:
    """Measurement model of the discrete controller: noise, biases, delay, seed (all zero by default).

    Parameters
    ----------
    noise_eta : array_like, shape (n,), or float
        Standard deviation of the white noise on eta (m, rad), >= 0; a scalar is broadcast.
    noise_nu : array_like, shape (n,), or float
        Standard deviation of the white noise on nu (m/s, rad/s), >= 0.
    bias_eta : array_like, shape (n,), or float
        Constant bias on eta (m, rad).
    bias_nu : array_like, shape (n,), or float
        Constant bias on nu (m/s, rad/s).
    delay : float, optional
        Measurement delay (s), >= 0; a whole multiple of the integration step (:func:`delay_steps`).
    seed : int, optional
        Seed of ``np.random.Generator(np.random.PCG64(seed))``.

    Notes
    -----
    n (6 or 3) is the length of the vector fields; at least one of them must be a vector when
    the Sensors are made directly (:meth:`from_config` knows n from the vehicle).
    """

    noise_eta: Any = 0.0
    noise_nu: Any = 0.0
    bias_eta: Any = 0.0
    bias_nu: Any = 0.0
    delay: float = 0.0
    seed: int = 0

    def __post_init__(self):
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731 (frozen dataclass)
        arrays = {k: _numbers(getattr(self, k), k) for k in _VECTORS}
        lengths = {a.size for a in arrays.values() if a.ndim == 1}
        if len(lengths) != 1:
            what = ("all are scalars: give one of them per axis, or use Sensors.from_config"
                    if not lengths else f"the vectors have different lengths {sorted(lengths)}")
            raise ConfigError(f"noise_eta, noise_nu, bias_eta, bias_nu: {what}", key="noise_eta")
        (n,) = lengths
        if n not in (3, 6):
            raise ConfigError(f"must have 6 or 3 entries (one per degree of freedom), got {n}",
                              key=next(k for k, a in arrays.items() if a.ndim == 1))
        for k, a in arrays.items():
            a = np.broadcast_to(a, (n,)).copy()
            if k.startswith("noise") and np.any(a < 0.0):
                raise ConfigError(f"a standard deviation must be >= 0, got {a.tolist()}", key=k)
            a.flags.writeable = False
            set_(k, a)
        angles = slice(3, 6) if n == 6 else slice(2, 3)
        for k, (lim_lin, lim_ang, units) in _RANGES.items():
            a = getattr(self, k)
            for part, lim, unit in ((np.delete(a, np.arange(n)[angles]), lim_lin, units[0]), (a[angles], lim_ang, units[1])):
                if part.size and np.max(np.abs(part)) > lim:
                    raise ConfigError(f"{np.max(np.abs(part)):g} {unit} is beyond any sensor's error (at most {lim:g} "
                                      f"{unit})", key=k)
        delay = self.delay
        if isinstance(delay, bool) or not isinstance(delay, (int, float, np.integer, np.floating)) \
                or not math.isfinite(float(delay)):
            raise ConfigError(f"must be a finite number of seconds, got {delay!r}", key="delay")
        if not 0.0 <= float(delay) <= MAX_DELAY:
            raise ConfigError(f"must be in [0, {MAX_DELAY:g}] s, got {float(delay):g}", key="delay")
        set_("delay", float(delay))
        set_("seed", _seed(self.seed, "seed"))

    @property
    def n(self) -> int:
        """Degrees of freedom (the length of each noise and bias vector)."""
        return self.noise_eta.size

    def as_dict(self) -> dict[str, Any]:
        """The parameters as a plain dict (``Result.metadata["sensors"]``), JSON-ready."""
        return {**{k: getattr(self, k).tolist() for k in _VECTORS}, "delay": self.delay, "seed": self.seed}

    @classmethod
    def from_config(cls, mapping: Mapping[str, Any], dof: int, source: str | None = None) -> "Sensors":
        """The sensors of a scenario's ``[sensors]`` table; each problem a one-line ConfigError.

        Keys (all optional): ``noise_eta``, ``noise_nu``, ``bias_eta``, ``bias_nu`` (n numbers, one
        per component of eta or nu, or one number for all), ``delay`` (s, >= 0, default 0) and
        ``seed`` (integer, default 0).

        Parameters
        ----------
        mapping : mapping
            The ``[sensors]`` table as read from TOML.
        dof : int
            Degrees of freedom of the vehicle (6 or 3): the length of each vector.
        source : str, optional
            The file, named in the error messages.

        Raises
        ------
        ConfigError
            Naming the file and the key, e.g. ``"case.toml: key 'sensors.noise_nu': must have 6
            entries, one per component of nu of the 6-DOF vehicle, or one number for all, got 3"``.
        """
        try:
            if not isinstance(mapping, Mapping):
                raise ConfigError(f"must be a table, got {mapping!r}", key=None)
            if dof not in (3, 6):
                raise ValueError(f"dof must be 6 or 3, got {dof!r}")
            known = (*_VECTORS, "delay", "seed")
            for k in mapping:
                if k not in known:
                    raise ConfigError(f"unknown key (known: {', '.join(known)})", key=k)
            params: dict[str, Any] = {}
            for k in _VECTORS:
                a = _numbers(mapping.get(k, 0.0), k)
                if a.ndim == 1 and a.size != dof:
                    raise ConfigError(f"must have {dof} entries, one per component of {k.split('_')[1]} of the "
                                      f"{dof}-DOF vehicle, or one number for all, got {a.size}", key=k)
                params[k] = np.broadcast_to(a, (dof,))
            if "delay" in mapping:
                params["delay"] = mapping["delay"]
            if "seed" in mapping:
                params["seed"] = mapping["seed"]
            return cls(**params)
        except ConfigError as exc:
            key = f"sensors.{exc.key}" if exc.key else "sensors"
            raise ConfigError(exc.problem, source=source, key=key) from None


def delay_steps(sensors: Sensors, dt: float, source: str | None = None) -> int:
    """The delay as a whole number of integration steps, ``delay / dt``.

    Parameters
    ----------
    sensors : Sensors
        The sensors.
    dt : float
        Integration step (s), > 0.
    source : str, optional
        The file, named in the error message.

    Raises
    ------
    ConfigError
        ``"key 'sensors.delay': must be a whole multiple of dt = 0.01 s, got 0.015"``.
    """
    dt = float(dt)
    if not (math.isfinite(dt) and dt > 0.0):
        raise ValueError(f"dt must be a finite step > 0 s, got {dt!r}")
    k = round(sensors.delay / dt)
    if abs(k * dt - sensors.delay) > 1e-9 * max(dt, sensors.delay):
        raise ConfigError(f"must be a whole multiple of dt = {dt:g} s, got {sensors.delay:g}",
                          source=source, key="sensors.delay")
    return int(k)


def noise_table(sensors: Sensors, n_ticks: int, n: int) -> np.ndarray:
    """Bias plus noise of every controller tick, one row per tick.

    Row k is ``[bias_eta + noise_eta * N[k, :n], bias_nu + noise_nu * N[k, n:]]`` with
    ``N = np.random.Generator(np.random.PCG64(seed)).standard_normal((n_ticks, 2 n))``: the same
    seed gives the same table in every process, and a longer table starts with the rows of a
    shorter one (the draws fill the array row by row).

    Parameters
    ----------
    sensors : Sensors
        The sensors (their n must equal ``n``).
    n_ticks : int
        Number of controller ticks, >= 0.
    n : int
        Degrees of freedom (6 or 3).

    Returns
    -------
    table : ndarray, shape (n_ticks, 2 n)
        To add to ``[eta, nu]`` at each tick (:func:`measure`).
    """
    if n != sensors.n:
        raise ValueError(f"the sensors have {sensors.n} axes, n = {n}")
    if isinstance(n_ticks, bool) or int(n_ticks) != n_ticks or n_ticks < 0:
        raise ValueError(f"n_ticks must be an integer >= 0, got {n_ticks!r}")
    N = np.random.Generator(np.random.PCG64(sensors.seed)).standard_normal((int(n_ticks), 2 * n))
    scale = np.concatenate([sensors.noise_eta, sensors.noise_nu])
    bias = np.concatenate([sensors.bias_eta, sensors.bias_nu])
    return bias + scale * N


def measure(eta, nu, row) -> tuple[np.ndarray, np.ndarray]:
    """The measurement ``(y_eta, y_nu)`` of a (delayed) state with one row of :func:`noise_table`.

    ``y_nu = nu + row[n:]``; ``y_eta = eta + row[:n]`` with Euler angles. With quaternion attitude
    (6 DOF, ``eta = [x, y, z, q_0, q_1, q_2, q_3]``) the position gets ``row[:3]`` and the
    attitude the small rotation of the angle entries, ``q_meas = q ⊗ quat_from_euler(*row[3:6])``.

    Parameters
    ----------
    eta : array_like, shape (n,) or (7,)
        Position and attitude (m, rad; or a unit quaternion after the position).
    nu : array_like, shape (n,)
        Body velocity (m/s, rad/s).
    row : array_like, shape (2 n,)
        Bias plus noise of this tick.

    Returns
    -------
    y_eta : ndarray, shape like eta
        Measured position and attitude.
    y_nu : ndarray, shape (n,)
        Measured velocity.
    """
    eta, nu, row = (np.asarray(a, dtype=float) for a in (eta, nu, row))
    n = nu.size
    if row.shape != (2 * n,):
        raise ValueError(f"row must have 2 n = {2 * n} entries, got shape {row.shape}")
    y_nu = nu + row[n:]
    if eta.shape == (n,):
        return eta + row[:n], y_nu
    if n == 6 and eta.shape == (7,):
        y_eta = np.empty(7)
        y_eta[:3] = eta[:3] + row[:3]
        y_eta[3:] = quat_product(eta[3:], quat_from_euler(*row[3:6]))
        return y_eta, y_nu
    raise ValueError(f"eta must have {n} entries (or 7 with a quaternion in 6 DOF), got shape {eta.shape}")
