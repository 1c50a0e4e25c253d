"""Fossen's third-order reference model with velocity and acceleration limits (NumPy form).

Fossen (2021, sec. 12.1.1), per DOF i, with ``x = [eta_d, v_d, a_d]`` and the target ``r(t)``::

    eta_d_dot = v_d
    v_d_dot   = a_d
    a_d_dot   = omega^3 (r - eta_d) - (2 zeta + 1) omega^2 v_d - (2 zeta + 1) omega a_d

(the low-pass filter ``eta_d / r = omega^3 / ((s + omega)(s^2 + 2 zeta omega s + omega^2))``, in the
state-space form of MSS's ``refModel`` and PythonVehicleSimulator's ``refModel3``). The limits make
it feasible for the vehicle: ``|v_d| <= v_max`` and ``|a_d| <= a_max``. MSS clips ``v_d`` after the
step, which makes ``eta_d_ddot`` differ from the derivative of ``eta_d_dot``; here a state at its
limit does not move further out (``v_d_dot = 0`` while ``v_d = +-v_max`` and ``a_d`` pushes outwards,
likewise ``a_d`` with its jerk), and the model reports ``eta_d_ddot = v_d_dot`` as it was applied,
so that ``(eta_d, eta_d_dot, eta_d_ddot)`` stay one consistent trajectory: the outer loop's
``nu_d_dot`` (:mod:`quasivel.guidance.outer_loop`) is then the derivative of its ``nu_d``.

Integrated by classical RK4 on the run's step (:func:`tabulate`). The compiled form is
:func:`quasivel.guidance.kernel.reference_model_table`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError

__all__ = ["ReferenceModel", "derivatives", "tabulate", "rk4_step", "output"]


def _vector(x, n: int, key: str, positive: bool, allow_inf: bool = False) -> np.ndarray:
    a = np.array(x, dtype=float).reshape(-1)
    if a.size == 1:
        a = np.full(n, float(a[0]))
    if a.size != n:
        raise ConfigError(f"must be one number or {n}, one per DOF, got {a.size}", key=key)
    if np.any(np.isnan(a)) or (not allow_inf and not np.all(np.isfinite(a))):
        raise ConfigError("must be finite numbers", key=key)
    if positive and np.any(a <= 0):
        raise ConfigError(f"must be > 0, got {a.min():g}", key=key)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class ReferenceModel:
    """The third-order reference model of one vehicle, per DOF (module docstring).

    Parameters
    ----------
    omega : array_like, shape (n,)
        Natural frequency (rad/s) per DOF: well below the outer loop's ``K_p`` (docs/guidance.md).
    zeta : array_like, shape (n,)
        Relative damping per DOF (1: critically damped, no overshoot of a step).
    v_max : array_like, shape (n,)
        Velocity limit (m/s, rad/s) per DOF; ``inf``: none.
    a_max : array_like, shape (n,)
        Acceleration limit (m/s^2, rad/s^2) per DOF; ``inf``: none.

    Raises
    ------
    ConfigError
        Naming ``guidance.reference_model.<key>``.
    """

    omega: np.ndarray
    zeta: np.ndarray
    v_max: np.ndarray
    a_max: np.ndarray

    def __post_init__(self):
        n = np.size(self.omega)
        n = n if n in (3, 6) else max(np.size(self.zeta), np.size(self.v_max), np.size(self.a_max))
        pre = "guidance.reference_model."
        object.__setattr__(self, "omega", _vector(self.omega, n, pre + "omega", True))
        object.__setattr__(self, "zeta", _vector(self.zeta, n, pre + "zeta", True))
        object.__setattr__(self, "v_max", _vector(self.v_max, n, pre + "v_max", True, allow_inf=True))
        object.__setattr__(self, "a_max", _vector(self.a_max, n, pre + "a_max", True, allow_inf=True))

    @classmethod
    def default(cls, n: int) -> "ReferenceModel":
        """omega = 0.2 rad/s, zeta = 1, no limits, on each of n DOF: a step settles in about 30 s.

        Parameters
        ----------
        n : int
            Degrees of freedom.
        """
        return cls(np.full(n, 0.2), np.ones(n), np.full(n, np.inf), np.full(n, np.inf))

    @property
    def dof(self) -> int:
        """Degrees of freedom."""
        return self.omega.size


def derivatives(model: ReferenceModel, x, r):
    """``(x_dot, eta_d_ddot)`` of the limited model at state ``x = [eta_d, v_d, a_d]`` (3n) and target ``r``.

    Parameters
    ----------
    model : ReferenceModel
        The model.
    x : array_like, shape (3n,)
        State.
    r : array_like, shape (n,)
        Target pose (m, rad).
    """
    n = model.dof
    x = np.asarray(x, dtype=float)
    eta_d, v_d, a_d = x[:n], x[n:2 * n], x[2 * n:]
    w, k = model.omega, 2.0 * model.zeta + 1.0
    jerk = w ** 3 * (np.asarray(r, dtype=float) - eta_d) - k * w ** 2 * v_d - k * w * a_d
    jerk = np.where((a_d >= model.a_max) & (jerk > 0) | (a_d <= -model.a_max) & (jerk < 0), 0.0, jerk)
    acc = np.clip(a_d, -model.a_max, model.a_max)
    acc = np.where((v_d >= model.v_max) & (acc > 0) | (v_d <= -model.v_max) & (acc < 0), 0.0, acc)
    vel = np.clip(v_d, -model.v_max, model.v_max)
    return np.concatenate([vel, acc, jerk]), acc


def tabulate(model: ReferenceModel, r_table, eta0, dt: float, stride: int = 1):
    """Integrate the model by RK4 over the rows of ``r_table`` (the target at ``t_i = i dt``).

    The target is held over each step (its value at the step's start). The model starts at rest
    at ``eta0``.

    Parameters
    ----------
    model : ReferenceModel
        The model.
    r_table : array_like, shape (N + 1, n)
        Target pose at ``t_0 .. t_N`` (m, rad).
    eta0 : array_like, shape (n,)
        Initial desired pose (m, rad): usually the vehicle's.
    dt : float
        Step (s).
    stride : int
        Rows returned: steps ``0, stride, 2 stride, ...`` (and ``N`` if it is not among them).

    Returns
    -------
    ndarray, shape (rows, 3n)
        ``[eta_d, eta_d_dot, eta_d_ddot]`` at those steps.
    """
    r_table = np.asarray(r_table, dtype=float)
    n = model.dof
    N = r_table.shape[0] - 1
    keep = list(range(0, N + 1, stride))
    if keep[-1] != N:
        keep.append(N)
    out = np.empty((len(keep), 3 * n))
    x = np.concatenate([np.asarray(eta0, dtype=float), np.zeros(2 * n)])
    j = 0
    for i in range(N + 1):
        if keep[j] == i:
            out[j] = output(model, x, r_table[i])
            j += 1
        if i == N:
            break
        x = rk4_step(model, x, r_table[i], dt)
    return out


def rk4_step(model: ReferenceModel, x, r, dt: float) -> np.ndarray:
    """The state ``[eta_d, v_d, a_d]`` one classical RK4 step ``dt`` later, the target ``r`` held.

    Parameters
    ----------
    model : ReferenceModel
        The model.
    x : array_like, shape (3n,)
        State.
    r : array_like, shape (n,)
        Target pose (m, rad).
    dt : float
        Step (s).
    """
    x = np.asarray(x, dtype=float)
    k1 = derivatives(model, x, r)[0]
    k2 = derivatives(model, x + 0.5 * dt * k1, r)[0]
    k3 = derivatives(model, x + 0.5 * dt * k2, r)[0]
    k4 = derivatives(model, x + dt * k3, r)[0]
    return x + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def output(model: ReferenceModel, x, r) -> np.ndarray:
    """``[eta_d, eta_d_dot, eta_d_ddot]`` (3n) of the state ``x`` with the target ``r``: what the outer loop reads.

    Parameters
    ----------
    model : ReferenceModel
        The model.
    x : array_like, shape (3n,)
        State.
    r : array_like, shape (n,)
        Target pose (m, rad).
    """
    n = model.dof
    f, acc = derivatives(model, x, r)
    return np.concatenate([np.asarray(x, dtype=float)[:n], f[:n], acc])
