"""The kernel's named structures (:mod:`quasivel.engine._kernel`) built from the frozen parameter objects.

One function per block: the plant (:func:`plant_structure`), the law's
extras, the current, the thrusters, the sensors, the loop's flags and the stopping rule with a
quaternion. A feature that is off gets its empty structure, which the kernel skips.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ConfigError
from ..model import allocation_c
from . import _kernel
from ._kernel_plant import Q6, Plant, variant  # noqa: F401

ATTITUDES = ("euler", "quaternion")
INTEGRATORS = ("continuous", "discrete")
METHODS = {"qp": 0, "pinv": 1}


def writable(a) -> np.ndarray:
    """A writable, C-contiguous float64 copy of ``a``: what every structure an entry takes is made of.

    numba types a read-only array apart from a writable one, and the parameter objects are frozen
    (their arrays read-only) while an absent feature's empty structure is new zeros: without the
    copy one entry would be compiled once per mix (a PID's zeros beside a GVC's model in
    ``quasivel compare``, a current with thrusters against thrusters alone), each time in full.
    """
    return np.array(a, dtype=float, order="C")


def plant_structure(plant) -> Plant:
    """The kernel's :data:`~quasivel.engine._kernel_plant.Plant` of a :class:`~quasivel.model.vehicle.Vehicle`.

    Parameters
    ----------
    plant : Vehicle
        The simulated vehicle.
    """
    M_A = writable(plant.added_mass)
    return Plant(
        writable(plant.M).ravel(), writable(plant.M_inv).ravel(), (writable(plant.M) - M_A).ravel(), M_A.ravel(),
        writable(plant.linear_damping).ravel(), writable(plant.quadratic_damping).ravel(),
        writable(getattr(plant, "damping_terms", np.zeros((0, 5)))).reshape(-1, 5),
        writable(np.concatenate([[plant.weight, plant.buoyancy], plant.r_g, plant.r_b])),
    )


def law_extras(controller, c=None) -> "_kernel.LawX":
    """The controller model's added mass and extra damping terms (zeros for a model-free PID).

    Parameters
    ----------
    controller : LawController
        The controller.
    c : numpy.ndarray, optional
        Its packed law (``controller.kernel_arrays()``), where the caller has it already.
    """
    model = controller.model
    n = model.dof
    c = controller.kernel_arrays() if c is None else c
    if int(c[getattr(_kernel.law_layout, "py_func", _kernel.law_layout)(n)[5]]) == _kernel.PID:
        return _kernel.LawX(np.zeros(n * n), np.zeros((0, 5)))
    terms = writable(getattr(model, "damping_terms", np.zeros((0, 5)))).reshape(-1, 5)
    return _kernel.LawX(writable(model.added_mass).ravel(), terms)


def env_structure(environment, t_final: float) -> "_kernel.Env":
    """The current as the kernel's table (still water: no rows).

    Parameters
    ----------
    environment : Current or None
        The current (:class:`quasivel.model.environment.Current`).
    t_final : float
        The horizon (s) the table must cover.
    """
    if environment is None:
        return _kernel.Env(np.zeros(0), np.zeros((0, 3)))
    from ..model.environment import current_table

    times, values = current_table(environment, t_final)
    return _kernel.Env(writable(times), writable(values))


def act_structure(plant, actuators, dt: float) -> "_kernel.Act":
    """The thrusters of ``plant`` for the kernel when ``actuators`` switches allocation on (else none).

    Parameters
    ----------
    plant : Vehicle
        The simulated vehicle, with its ``thrusters``.
    actuators : Actuators or None
        The allocation settings (:class:`quasivel.model.thrusters.Actuators`).
    dt : float
        The RK4 step (s): the thruster lag and rate limit are applied once per step.
    """
    n = plant.dof
    if actuators is None or not getattr(actuators, "allocation", True):
        z = np.zeros(0)
        return _kernel.Act(np.zeros((n, 0)), z, z, z, z, z, 0)
    thrusters = tuple(getattr(plant, "thrusters", ()))
    if not thrusters:
        raise ConfigError(f"vehicle '{plant.name}' has no [[thrusters]] to allocate to", key="actuators.allocation")
    k = len(thrusters)
    if k > allocation_c.K_MAX:
        raise ConfigError(f"vehicle '{plant.name}' has {k} thrusters; the allocation takes at most {allocation_c.K_MAX}",
                          key="actuators.allocation")
    T = writable(plant.thruster_matrix)
    f_min = np.array([th.f_min for th in thrusters], dtype=float)
    f_max = np.array([th.f_max for th in thrusters], dtype=float)
    w = getattr(actuators, "weights", None)
    w = np.ones(k) if w is None else writable(w)
    alpha = np.array([math.exp(-dt / th.time_constant) if th.time_constant > 0 else 0.0 for th in thrusters])
    rate = np.array([th.rate_limit * dt if math.isfinite(th.rate_limit) else math.inf for th in thrusters])
    method = getattr(actuators, "method", "qp")
    if method not in METHODS:
        raise ConfigError(f"must be one of {', '.join(METHODS)}, got {method!r}", key="actuators.method")
    return _kernel.Act(T, f_min, f_max, w, alpha, rate, METHODS[method])


def sens_structure(sensors, n_ticks: int, n: int, dt: float) -> "_kernel.Sens":
    """The sensors' offsets per control tick and their delay in steps (none: no rows).

    Parameters
    ----------
    sensors : Sensors or None
        The sensors (:class:`quasivel.model.sensors.Sensors`).
    n_ticks : int
        Control ticks of the run (rows of the noise table).
    n : int
        Degrees of freedom.
    dt : float
        The RK4 step (s); the delay must be a whole number of steps.
    """
    if sensors is None:
        return _kernel.Sens(np.zeros((0, 2 * n)), 0)
    from ..model.sensors import delay_steps, noise_table

    return _kernel.Sens(writable(noise_table(sensors, n_ticks, n)), int(delay_steps(sensors, dt)))


def features_on(env, act, sens, flags) -> bool:
    """Whether the kernel's real-vehicle features are needed (else its entries with them compiled out run).

    True where the kernel would switch one on: a current table, thrusters, sensor noise rows,
    the discrete integrator or the current feed-forward. Works on single-run and batch
    structures alike (the feature's axis is the last).

    Parameters
    ----------
    env, act, sens : Env, Act, Sens
        The kernel's structures (:func:`env_structure`, :func:`act_structure`, :func:`sens_structure`).
    flags : numpy.ndarray
        :func:`loop_flags`.
    """
    return bool(env.times.shape[-1] > 0 or act.T.shape[-1] > 0 or sens.noise.shape[-2] > 0 or np.any(flags != 0))


def loop_flags(integrator: str, current_feedforward: bool, sensors, environment) -> np.ndarray:
    """``[discrete integrator, current feed-forward]`` for the kernel (any sensors imply the discrete integrator).

    Parameters
    ----------
    integrator : {"continuous", "discrete"}
        Who owns z: the RK4 state (14) or the controller (the discrete rule of docs/environment.md).
    current_feedforward : bool
        The controller uses the known current in its C_A and D terms.
    sensors : Sensors or None
        The sensors.
    environment : Current or None
        The current (feed-forward needs one).
    """
    if integrator not in INTEGRATORS:
        raise ConfigError(f"must be one of {', '.join(INTEGRATORS)}, got {integrator!r}", key="integrator")
    if not isinstance(current_feedforward, bool):
        raise ConfigError(f"must be true or false, got {current_feedforward!r}", key="current_feedforward")
    if current_feedforward and environment is None:
        raise ConfigError("needs a current ([environment] current)", key="current_feedforward")
    discrete = integrator == "discrete" or sensors is not None
    return np.array([int(discrete), int(current_feedforward)], dtype=np.int64)


def quat_from_euler(phi: float, theta: float, psi: float) -> np.ndarray:
    """The unit quaternion ``[q_w, q_x, q_y, q_z]`` of the zyx Euler angles (Fossen 2011, Sec. 2.2.2).

    Parameters
    ----------
    phi, theta, psi : float
        Roll, pitch, yaw (rad).
    """
    cp, sp = math.cos(phi / 2), math.sin(phi / 2)
    ct, st = math.cos(theta / 2), math.sin(theta / 2)
    cy, sy = math.cos(psi / 2), math.sin(psi / 2)
    return np.array([cp * ct * cy + sp * st * sy, sp * ct * cy - cp * st * sy,
                     cp * st * cy + sp * ct * sy, cp * ct * sy - sp * st * cy])


def euler_from_quat(q: np.ndarray) -> np.ndarray:
    """Zyx Euler angles (K x 3) of unit quaternions ``q`` (K x 4), as the kernel computes them from R(q).

    Parameters
    ----------
    q : ndarray, shape (K, 4)
        Unit quaternions, scalar first.
    """
    w, e1, e2, e3 = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    r20 = 2.0 * (e1 * e3 - e2 * w)
    r21 = 2.0 * (e2 * e3 + e1 * w)
    r22 = 1.0 - 2.0 * (e1 * e1 + e2 * e2)
    r10 = 2.0 * (e1 * e2 + e3 * w)
    r00 = 1.0 - 2.0 * (e2 * e2 + e3 * e3)
    return np.column_stack([np.arctan2(r21, r22), -np.arcsin(np.clip(r20, -1.0, 1.0)), np.arctan2(r10, r00)])


def first_measurement(eta0: np.ndarray, offsets: np.ndarray | None, quaternion: bool) -> np.ndarray:
    """The controller's measurement of the pose at t = 0 (Euler angles), as ``measure`` of the kernel takes it.

    ``eta0 + offsets`` with Euler angles; with a quaternion the angle offsets are a rotation,
    ``q(eta0) (x) q(offsets)`` (:func:`quasivel.model.sensors.measure`).

    Parameters
    ----------
    eta0 : ndarray, shape (n,)
        The initial pose (m, rad).
    offsets : ndarray, shape (n,), or None
        Bias plus noise of tick 0 (None: no sensors).
    quaternion : bool
        Quaternion attitude.
    """
    eta0 = np.asarray(eta0, dtype=float)
    if offsets is None:
        return eta0.copy()
    if not quaternion:
        return eta0 + offsets
    a, b = quat_from_euler(*eta0[3:6]), quat_from_euler(*offsets[3:6])
    q = np.array([a[0] * b[0] - a[1:] @ b[1:], *(a[0] * b[1:] + b[0] * a[1:] + np.cross(a[1:], b[1:]))])
    return np.concatenate([eta0[:3] + offsets[:3], euler_from_quat(q[None, :])[0]])


def quaternion_state(x: np.ndarray) -> np.ndarray:
    """``[eta (6, Euler), nu, z]`` -> ``[p, q, nu, z]`` (19 entries).

    Parameters
    ----------
    x : ndarray, shape (18,)
        The state with Euler angles.
    """
    return np.concatenate([x[:3], quat_from_euler(*x[3:6]), x[6:]])


def quaternion_bounds(lim: np.ndarray) -> np.ndarray:
    """The stopping rule of a 6-DOF Euler state (25 entries) for the quaternion state (26): |q_i| <= 2.

    Parameters
    ----------
    lim : ndarray, shape (25,)
        ``[|x| bound (18), |tau_cmd| bound (6), cos_min]``.
    """
    return np.concatenate([lim[:3], [2.0] * 4, lim[6:]])


def quaternion_quantity(q: int) -> tuple[int | None, str | None]:
    """Index of the quaternion state -> (index in the Euler layout, or None, and the name of a quaternion entry).

    Parameters
    ----------
    q : int
        Index into the quaternion state (or ``ne + 2n + i`` for tau_cmd).
    """
    if q < 3:
        return q, None
    if q < 7:
        return None, f"q[{q - 3}] ({'wxyz'[q - 3]})"
    return q - 1, None
