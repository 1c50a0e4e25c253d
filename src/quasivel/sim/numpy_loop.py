"""The whole closed loop of issue 8 written plainly in NumPy: the oracle of the compiled kernel.

:func:`simulate_numpy` integrates the same closed loop as
:func:`quasivel.sim.simulate.simulate_closed_loop` with every feature of the real vehicle,
one Python iteration per RK4 step, each block written from its rule (docs: interfaces of
issue 8, "Kernel"):

* plant: Fossen (2011) eq. 10.1 through :meth:`Vehicle.acceleration` with the current
  ``nu_c``, ``nu_c_dot`` (``nu_r = nu - nu_c``); kinematics ``J(eta)`` (zyx Euler angles,
  Fossen 2011 eq. 2.40), the unit quaternion ``q_dot = 1/2 q ⊗ [0, omega]`` renormalised
  after each step (Sec. 2.2.2), the horizontal plane ``R(psi)`` or the vertical plane
  ``x_dot = u cos(theta) + w sin(theta), z_dot = -u sin(theta) + w cos(theta), theta_dot = q``;
* current: the NED table of :func:`quasivel.model.environment.current_table`, interpolated
  linearly, in body axes ``nu_c = [R^T v_c; 0]``, ``nu_c_dot = [-S(omega) R^T v_c + R^T v_c_dot; 0]``;
* law: the controller's own NumPy ``__call__`` (for GVC the quasi-velocity form (13)), held
  over each control period h (zero-order hold); with ``current_feedforward`` its model terms
  ``C(nu) v + D(nu) v`` are replaced by ``C_RB(nu) v + C_A(nu_r) v + D(nu_r) v`` (v the law's own
  vector, ``nu_r = nu - nu_c`` with the current at the measured attitude), as in the plant (10.1);
* integrator: ``z`` in the RK4 state (the paper's (14)) or discrete,
  ``z_{k+1} = z_k + h (nu_d(t_k) - y_nu,k)`` after tick k (its row logs z_k, the rows up to the next
  tick z_{k+1});
* sensors: ``y_k = [eta, nu](t_k - delay) + bias + noise row k`` of
  :func:`quasivel.model.sensors.noise_table` (with quaternions the angle part of the row is a
  small rotation, ``q_meas = q ⊗ q(row)``);
* actuators: ``f_cmd = allocate(T, tau_k, ...)`` at each law tick, and at the start of every
  RK4 step ``f <- thrust_step(f, f_cmd, dt, ...)``, ``tau = T f`` held over the step.

Speed is not the point (seconds of simulated time take seconds): each line reads like the
math, so that a test that holds the kernel to it to ~1e-12 checks the kernel's bookkeeping.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ConfigError, SimulationError
from ..guidance.outer_loop import outer_loop
from ..guidance.references import PoseReference
from ..model.kinematics import PITCH_SINGULARITY_MARGIN, Rz, Rzyx, Smtrx, Tzyx
from ..model.vehicle import coriolis_matrix
from .result import Result

__all__ = ["simulate_numpy"]

#: indices of a 3-DOF plane's (nu, eta) components in the 6-DOF vectors
_PLANE_INDEX = {"horizontal": (0, 1, 5), "vertical": (0, 2, 4)}


# ----------------------------------------------------------------------------- planes
def _plane(vehicle) -> str | None:
    """None for 6 DOF, else "horizontal" or "vertical"."""
    if vehicle.dof == 6:
        return None
    return getattr(vehicle, "plane", None) or "horizontal"


def _Ry(theta: float) -> np.ndarray:
    """Rotation body -> NED about the y axis, the vertical plane's R(theta)."""
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _coriolis(M: np.ndarray, nu: np.ndarray, plane: str | None) -> np.ndarray:
    """C(nu) of Fossen's Thm 3.2 for M; in a plane the 6-DOF C restricted, the other velocities zero."""
    if plane is None:
        return coriolis_matrix(M, nu)
    idx = _PLANE_INDEX[plane]
    M6, nu6 = np.zeros((6, 6)), np.zeros(6)
    M6[np.ix_(idx, idx)] = M
    nu6[list(idx)] = nu
    return coriolis_matrix(M6, nu6)[np.ix_(idx, idx)]


def _restoring_from_R(vehicle, R: np.ndarray, plane: str | None) -> np.ndarray:
    """g from the rotation matrix (Fossen 2011, eqs. 4.5-4.6); zero in the horizontal plane."""
    if plane == "horizontal":
        return np.zeros(3)
    W, B = vehicle.weight, vehicle.buoyancy
    f_g = R.T @ np.array([0.0, 0.0, W])
    f_b = -(R.T @ np.array([0.0, 0.0, B]))
    g = -np.concatenate([f_g + f_b, _cross(vehicle.r_g, f_g) + _cross(vehicle.r_b, f_b)])
    return g if plane is None else g[list(_PLANE_INDEX[plane])]


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b of two 3-vectors (numpy.cross, without its general-axis bookkeeping: 10x faster here)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


# ----------------------------------------------------------------------------- attitude
class _Attitude:
    """The plant's position-and-attitude state and its kinematics, for one of the four forms."""

    def __init__(self, n: int, plane: str | None, quaternion: bool):
        self.n, self.plane, self.quaternion = n, plane, quaternion
        self.size = 7 if quaternion else n

    def from_euler(self, eta: np.ndarray) -> np.ndarray:
        if not self.quaternion:
            return eta.copy()
        from ..model.attitude import quat_from_euler

        return np.concatenate([eta[:3], quat_from_euler(*eta[3:6])])

    def euler(self, e: np.ndarray) -> np.ndarray:
        """eta with Euler angles (what Result.eta and the law get)."""
        if not self.quaternion:
            return e.copy()
        from ..model.attitude import euler_from_quat

        return np.concatenate([e[:3], euler_from_quat(e[3:7])])

    def R(self, e: np.ndarray) -> np.ndarray:
        """Rotation body -> NED (3 x 3)."""
        if self.quaternion:
            from ..model.attitude import Rquat

            return Rquat(e[3:7])
        if self.plane == "horizontal":
            return Rz(e[2])
        if self.plane == "vertical":
            return _Ry(e[2])
        return Rzyx(*e[3:6])

    def singular(self, e: np.ndarray) -> bool:
        """The Euler-angle pitch singularity of J(eta) (the kernel's margin); never with quaternions."""
        return self.n == 6 and not self.quaternion and abs(math.cos(e[4])) < PITCH_SINGULARITY_MARGIN

    def rate(self, e: np.ndarray, nu: np.ndarray) -> np.ndarray:
        """eta_dot = J(eta) nu (Fossen 2011, eq. 2.40 / 2.41, Sec. 2.2.2, or the vertical plane)."""
        if self.quaternion:
            from ..model.attitude import Rquat, Tquat

            q = e[3:7]
            return np.concatenate([Rquat(q) @ nu[:3], Tquat(q) @ nu[3:]])
        if self.plane == "horizontal":
            return Rz(e[2]) @ nu
        if self.plane == "vertical":
            u, w, q = nu
            c, s = math.cos(e[2]), math.sin(e[2])
            return np.array([u * c + w * s, -u * s + w * c, q])
        return np.concatenate([Rzyx(*e[3:6]) @ nu[:3], Tzyx(e[3], e[4]) @ nu[3:]])

    def after_step(self, e: np.ndarray) -> np.ndarray:
        """Renormalise the quaternion after each RK4 step (Fossen 2011, Sec. 2.2.2)."""
        if self.quaternion:
            e = e.copy()
            e[3:7] = e[3:7] / np.sqrt(e[3:7] @ e[3:7])
        return e

    def measured(self, e: np.ndarray, row: np.ndarray) -> np.ndarray:
        """Euler eta of the measurement: the eta part of a noise row added, or as a small rotation."""
        if not self.quaternion:
            return e + row
        from ..model.attitude import euler_from_quat, quat_from_euler, quat_product

        q_meas = quat_product(e[3:7], quat_from_euler(*row[3:6]))
        return np.concatenate([e[:3] + row[:3], euler_from_quat(q_meas)])


# ----------------------------------------------------------------------------- current
class _CurrentTable:
    """The NED current v_c(t) as a piecewise-linear table and its piecewise slope (zero outside)."""

    def __init__(self, environment, t_final: float):
        if environment is None:
            self.times = None
            return
        from ..model.environment import current_table

        times, values = current_table(environment, t_final)
        self.times, self.values = np.asarray(times, dtype=float), np.asarray(values, dtype=float)

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        times, values = self.times, self.values
        if t <= times[0]:
            return values[0].copy(), np.zeros(3)
        if t >= times[-1]:
            return values[-1].copy(), np.zeros(3)
        j = int(np.searchsorted(times, t, side="right")) - 1
        slope = (values[j + 1] - values[j]) / (times[j + 1] - times[j])
        return values[j] + (t - times[j]) * slope, slope


def _current_in_body(att: _Attitude, e, nu, v_c, v_c_dot) -> tuple[np.ndarray, np.ndarray]:
    """nu_c = [R^T v_c; 0] and nu_c_dot = [-S(omega) R^T v_c + R^T v_c_dot; 0] (Fossen 2011, Sec. 10.3)."""
    R = att.R(e)
    n = att.n
    if n == 6:
        omega = nu[3:6]
    elif att.plane == "horizontal":
        omega = np.array([0.0, 0.0, nu[2]])
    else:
        omega = np.array([0.0, nu[2], 0.0])
    v_b = R.T @ v_c
    v_b_dot = -Smtrx(omega) @ v_b + R.T @ v_c_dot
    if n == 6:
        return np.concatenate([v_b, np.zeros(3)]), np.concatenate([v_b_dot, np.zeros(3)])
    i, j = (0, 1) if att.plane == "horizontal" else (0, 2)
    return np.array([v_b[i], v_b[j], 0.0]), np.array([v_b_dot[i], v_b_dot[j], 0.0])


# ----------------------------------------------------------------------------- plant
def _plant_acceleration(plant, plane, R, nu, tau, nu_c, nu_c_dot) -> np.ndarray:
    """nu_dot of Fossen (2011) eq. 10.1: (M_RB + M_A) nu_dot = tau - C_RB(nu) nu - C_A(nu_r) nu_r
    - D(nu_r) nu_r - g + M_A nu_c_dot, with g from R (so that it holds at any attitude)."""
    g = _restoring_from_R(plant, R, plane)
    M_A = 0.5 * (plant.added_mass + plant.added_mass.T)
    nu_r = nu - nu_c
    rhs = (tau - _coriolis(plant.M_RB, nu, plane) @ nu - _coriolis(M_A, nu_r, plane) @ nu_r
           - plant.damping(nu_r) @ nu_r - g + M_A @ nu_c_dot)
    return plant.M_inv @ rhs


# ----------------------------------------------------------------------------- the loop
def simulate_numpy(
    plant,
    controller,
    reference,
    *,
    t_final: float,
    dt: float,
    control_period: float | None = None,
    environment=None,
    actuators=None,
    sensors=None,
    integrator: str = "continuous",
    current_feedforward: bool = False,
    attitude: str = "euler",
    eta0=None,
    nu0=None,
) -> Result:
    """The closed loop with current, thrusters, sensors, discrete controller and attitude, in plain NumPy.

    Fixed-step classical RK4 at ``dt``; the law every ``control_period`` (zero-order hold).

    Parameters
    ----------
    plant : Vehicle
        The simulated vehicle (6 DOF, or 3 DOF in the horizontal or vertical plane).
    controller : LawController
        Any stateless law with a NumPy ``__call__(eta, nu, z, nu_d, nu_d_dot)`` (not a PID).
    reference : VelocityReference
        Desired velocity nu_d(t), evaluated by its NumPy form.
    t_final : float
        Horizon (s), a whole number of steps.
    dt : float
        RK4 step (s).
    control_period : float, optional
        The law's period h (s), a multiple of dt; default dt.
    environment : Current, optional
        The current (NED); None: still water.
    actuators : Actuators, optional
        Thruster allocation and dynamics (the plant's thrusters); None or ``allocation = False``:
        tau is applied directly.
    sensors : Sensors, optional
        Noise, biases and delay of the measurement; implies the discrete integrator.
    integrator : {"continuous", "discrete"}
        Where z lives: in the RK4 state (14) or in the controller.
    current_feedforward : bool
        The law's C_A and D terms at ``nu_r = nu - nu_c`` with the known current.
    attitude : {"euler", "quaternion"}
        How the plant integrates its attitude (6 DOF).
    eta0, nu0 : array_like, optional
        Initial position-attitude (Euler angles) and velocity; zero by default.

    Returns
    -------
    Result
        One row per step, ``eta`` in Euler angles; ``thrust``, ``thrust_cmd``, ``quaternion`` set
        when the features are on.

    Raises
    ------
    ConfigError
        For a PID, a period or delay that is not a multiple of dt, an unknown option.
    SimulationError
        At the Euler-angle pitch singularity (at a stage or a step's end, as the kernel does);
        ``partial`` holds the samples before.
    """
    if getattr(controller, "name", "") == "pid":
        raise ConfigError("simulate_numpy does not model a PID's memory; use simulate_closed_loop")
    if integrator not in ("continuous", "discrete"):
        raise ConfigError(f"must be 'continuous' or 'discrete', got {integrator!r}", key="integrator")
    if attitude not in ("euler", "quaternion"):
        raise ConfigError(f"must be 'euler' or 'quaternion', got {attitude!r}", key="attitude")
    n = plant.dof
    plane = _plane(plant)
    if attitude == "quaternion" and n != 6:
        raise ConfigError("quaternion attitude is for 6-DOF vehicles", key="attitude")
    n_steps = round(t_final / dt)
    hold = 1 if control_period is None else round(control_period / dt)
    if abs(n_steps * dt - t_final) > 1e-9 * t_final or abs(hold * dt - (control_period or dt)) > 1e-9 * dt:
        raise ConfigError("t_final and control_period must be whole multiples of dt", key="dt")
    h = hold * dt
    guided = isinstance(reference, PoseReference)
    discrete = integrator == "discrete" or sensors is not None or guided
    att = _Attitude(n, plane, attitude == "quaternion")
    current = _CurrentTable(environment, t_final)
    model_plane = _plane(controller.model)

    # --- actuators: T (n x k), the thrusters' limits and dynamics; f starts at 0
    allocation = actuators is not None and getattr(actuators, "allocation", True)
    if allocation:
        from ..model.allocation import allocate
        from ..model.thrusters import thrust_step

        T = np.asarray(plant.thruster_matrix, dtype=float)
        th = plant.thrusters
        f_min = np.array([t.f_min for t in th])
        f_max = np.array([t.f_max for t in th])
        T_c = np.array([t.time_constant for t in th])
        rate = np.array([t.rate_limit for t in th])
        f = np.zeros(len(th))
        f_cmd = np.zeros(len(th))

    # --- sensors: the noise table, one row per law tick, and the delay in steps
    n_ticks = n_steps // hold + 1
    noise = np.zeros((n_ticks, 2 * n))
    d = 0
    if sensors is not None:
        from ..model.sensors import noise_table

        noise = np.asarray(noise_table(sensors, n_ticks, n), dtype=float)
        d = round(sensors.delay / dt)
        if abs(d * dt - sensors.delay) > 1e-9 * max(dt, sensors.delay):
            raise ConfigError(f"must be a whole multiple of dt = {dt:g} s, got {sensors.delay!r}",
                              key="sensors.delay")

    # --- state: e (position and attitude: eta, or [p, q]), nu, z
    eta_init = np.zeros(n) if eta0 is None else np.array(eta0, dtype=float)
    e = att.from_euler(eta_init)
    nu = np.zeros(n) if nu0 is None else np.array(nu0, dtype=float)
    z = np.zeros(n)
    history = [(e.copy(), nu.copy())]  # [eta, nu] at every step start, for the delayed measurement
    if guided:  # the reference model by its NumPy form, one row per tick; the outer loop's output held
        start = att.measured(e, noise[0, :n])  # the first measurement, as the kernel
        table = reference.tabulate(start, dt, n_steps, 1, compiled=False)  # every step: the log's eta_d too
        pose = table[::hold]
        held = [np.zeros(n), np.zeros(n)]

    def nu_c_at(t, e_, nu_):
        if current.times is None:
            return np.zeros(n), np.zeros(n)
        v_c, v_c_dot = current(t)
        return _current_in_body(att, e_, nu_, v_c, v_c_dot)

    def law(t, i, k):
        """The law at tick k (step i): measurement, the controller, the discrete z, the allocation."""
        if discrete:
            e_m, nu_m = history[max(i - d, 0)]
            y_eta = att.measured(e_m, noise[k, :n])
            y_nu = nu_m + noise[k, n:]
            z_k = z_discrete[0]
        else:
            y_eta, y_nu, z_k = att.euler(e), nu, z
        if guided:
            row = pose[k]
            held[:] = outer_loop(y_eta, y_nu, row[:n], row[n:2 * n], row[2 * n:], reference.K_p, reference.plane,
                                 attitude)
        nu_d, nu_d_dot = held if guided else reference.evaluate_numpy(t)
        sig = controller(y_eta, y_nu, z_k, nu_d, nu_d_dot)
        tau_cmd = sig.tau_cmd
        if current_feedforward and current.times is not None:  # the model terms at nu_r, v unchanged
            e_y = att.from_euler(y_eta)
            nu_c, _ = nu_c_at(t, e_y, y_nu)
            v = _law_vector(controller, y_nu, z_k, nu_d)
            m = controller.model
            M_A = m.M - m.M_RB
            nu_r = y_nu - nu_c
            # C_RB(nu) v + C_A(nu_r) v + D(nu_r) v in place of C(nu) v + D(nu) v, as the plant (10.1) has them
            tau_cmd = tau_cmd + (_coriolis(M_A, nu_r, model_plane) - _coriolis(M_A, y_nu, model_plane)
                                 + m.damping(nu_r) - m.damping(y_nu)) @ v
            tau = controller.saturate(tau_cmd)
        else:
            tau = sig.tau
        if discrete:
            z_discrete[0] = z_k + h * (nu_d - y_nu)
        return tau_cmd, tau, sig.lyapunov

    def rhs(t, e_, nu_, z_, tau):
        """[eta_dot, nu_dot, z_dot] with tau held."""
        if att.singular(e_):
            raise _Singular
        nu_c, nu_c_dot = nu_c_at(t, e_, nu_)
        nu_dot = _plant_acceleration(plant, plane, att.R(e_), nu_, tau, nu_c, nu_c_dot)
        z_dot = reference.evaluate_numpy(t)[0] - nu_ if not discrete else np.zeros(n)
        return att.rate(e_, nu_), nu_dot, z_dot

    z_discrete = [np.zeros(n)]
    rows = {"t": [], "eta": [], "nu": [], "z": [], "nu_d": [], "tau_cmd": [], "tau": [], "L": [],
            "f": [], "f_cmd": [], "q": []}
    stop = None
    tau_cmd = tau = np.zeros(n)
    L = 0.0
    for i in range(n_steps + 1):
        t = i * dt
        # the logged z: the state's z; the discrete controller's z_k at its tick, and z_{k+1} (its memory
        # once tick k is done) at the steps between ticks
        z_log = z_discrete[0].copy() if discrete else z
        if i % hold == 0:
            tau_cmd, tau_law, L = law(t, i, i // hold)
            if allocation:
                f_cmd = allocate(T, tau_law, f_min, f_max, weights=getattr(actuators, "weights", None),
                                 method=getattr(actuators, "method", "qp"))
            else:
                tau = tau_law
        if allocation:  # at the start of every step: the thrusters move towards f_cmd, tau = T f
            f = thrust_step(f, f_cmd, dt, T_c, rate, f_min, f_max)
            tau = T @ f
        rows["t"].append(t)
        rows["eta"].append(att.euler(e))
        rows["nu"].append(nu.copy())
        rows["z"].append(np.array(z_log))
        rows["nu_d"].append(held[0].copy() if guided else reference.evaluate_numpy(t)[0])
        rows["tau_cmd"].append(tau_cmd.copy())
        rows["tau"].append(np.array(tau))
        rows["L"].append(L)
        if allocation:
            rows["f"].append(f.copy())
            rows["f_cmd"].append(np.array(f_cmd))
        if att.quaternion:
            rows["q"].append(e[3:7].copy())
        if i == n_steps:
            break
        # classical RK4, tau held over the step; stages at t, t + dt/2, t + dt/2, t + dt
        try:
            k1 = rhs(t, e, nu, z, tau)
            k2 = rhs(t + 0.5 * dt, *(x + 0.5 * dt * kx for x, kx in zip((e, nu, z), k1)), tau)
            k3 = rhs(t + 0.5 * dt, *(x + 0.5 * dt * kx for x, kx in zip((e, nu, z), k2)), tau)
            k4 = rhs(t + dt, *(x + dt * kx for x, kx in zip((e, nu, z), k3)), tau)
        except _Singular:
            stop = t
            break
        e, nu, z = (x + dt / 6.0 * (a + 2.0 * b + 2.0 * c + dd)
                    for x, a, b, c, dd in zip((e, nu, z), k1, k2, k3, k4))
        e = att.after_step(e)
        history.append((e.copy(), nu.copy()))
        if att.singular(e):
            stop = (i + 1) * dt
            break
        if not (np.all(np.isfinite(e)) and np.all(np.isfinite(nu))):
            raise SimulationError(f"the state became non-finite at t = {(i + 1) * dt:g} s", time=(i + 1) * dt,
                                  quantity="state")

    arr = {k: np.array(v) for k, v in rows.items()}
    result = Result(
        t=arr["t"], eta=arr["eta"], nu=arr["nu"], nu_d=arr["nu_d"], tau=arr["tau"], tau_cmd=arr["tau_cmd"],
        z=arr["z"], lyapunov=arr["L"],
        metadata={"vehicle": plant.name, "controller": controller.name, "dt": dt, "t_final": t_final,
                  "control_period": h, "integrator": "numpy/rk4", "attitude": attitude,
                  "discrete": discrete},
        thrust=arr["f"] if allocation else None, thrust_cmd=arr["f_cmd"] if allocation else None,
        quaternion=arr["q"] if att.quaternion else None,
        eta_d=table[: len(arr["t"]), :n] if guided else None,
    )
    if stop is None:
        return result
    theta = result.eta[-1, 4]
    raise SimulationError(f"pitch theta = {math.degrees(theta):.6g} deg reached the Euler-angle singularity "
                          f"at t = {stop:g} s: use attitude = \"quaternion\"", time=stop, quantity="theta",
                          partial=result)


def _law_vector(controller, nu, z, nu_d) -> np.ndarray:
    """The vector v the law's model terms C v + D v multiply: nu_r = nu_d + Lambda z for (28), else nu."""
    from ..control import GVCController, SlotineLiController

    if isinstance(controller, (GVCController, SlotineLiController)):
        return nu_d + controller.Lambda * z
    return nu


class _Singular(Exception):
    """Raised inside the right-hand side at the pitch singularity; never escapes :func:`simulate_numpy`."""
