"""The plant of a scenario advanced one control period at a time, with a command held over it.

:func:`quasivel.simulate_closed_loop` runs the whole closed loop in one compiled call. A
simulator that another program closes the loop around (the ROS 2 simulator node,
:mod:`quasivel.ros2`) needs the plant alone: the measurement of tick k, then the command of
tick k held over ``[t_k, t_k + h)``, then tick k + 1. :class:`PlantStepper` is that plant, with
every feature of the real vehicle and the same sequence of operations as the kernel
(``quasivel.engine._kernel.advance``) and its NumPy oracle (:mod:`quasivel.sim.numpy_loop`),
whose blocks it uses:

* per RK4 step ``dt``: the delay line records ``[eta, nu]``; with thrusters, the thrust moves
  towards its command (:func:`quasivel.model.thrusters.thrust_step`) and ``tau = T f`` is held over
  the step; one classical RK4 step of Fossen (2011) eq. 10.1 in the current;
* per control tick k (every ``hold = h / dt`` steps): the measurement
  ``y_k = [eta, nu](t_k - delay) + bias + noise row k`` (:func:`quasivel.model.sensors.noise_table`).

A controller closing the loop with the discrete integrator (the law at ``y_k``,
``z_{k+1} = z_k + h (nu_d(t_k) - y_nu,k)``, the allocation at each tick) then reproduces
``simulate_closed_loop(..., integrator="discrete")`` to rounding (``tests/test_stepper.py``).
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from ..errors import ConfigError, SimulationError
from .numpy_loop import _Attitude, _current_in_body, _CurrentTable, _plane, _plant_acceleration, _Singular

__all__ = ["PlantStepper"]


class PlantStepper:
    """A scenario's plant, stepped one control period at a time (NumPy form, SI units).

    Parameters
    ----------
    plant : Vehicle
        The simulated vehicle (6 DOF, or 3 DOF in a plane).
    dt : float
        RK4 step (s).
    control_period : float, optional
        The command's hold period h (s), a whole multiple of ``dt``; default ``dt``.
    environment : Current, optional
        The current (NED); its table is built over ``t_final`` and holds its last value after.
    actuators : Actuators, optional
        With ``allocation``: :meth:`advance` takes the thrusters' commands ``f_cmd`` (N) and the
        thrusters' lag, rate limit and bounds act on them; else it takes tau.
    sensors : Sensors, optional
        Noise, bias and delay of :meth:`measurement`; None: the true state.
    attitude : {"euler", "quaternion"}
        How the attitude is integrated (quaternion: 6 DOF, no pitch singularity).
    eta0, nu0 : array_like, optional
        Initial pose (m, rad; Euler angles) and body velocity (m/s, rad/s); zero by default.
    t_final : float
        The span of the current's table (s); the stepper itself runs as long as it is called.
    """

    def __init__(self, plant, *, dt: float, control_period: float | None = None, environment=None,
                 actuators=None, sensors=None, attitude: str = "euler", eta0=None, nu0=None,
                 t_final: float = 60.0):
        if attitude not in ("euler", "quaternion"):
            raise ConfigError(f"must be 'euler' or 'quaternion', got {attitude!r}", key="attitude")
        n = plant.dof
        self.plant, self.n, self.dt = plant, n, float(dt)
        h = self.dt if control_period is None else float(control_period)
        self.hold = round(h / self.dt)
        if self.hold < 1 or abs(self.hold * self.dt - h) > 1e-9 * h:
            raise ConfigError(f"must be a whole multiple of dt = {dt:g} s, got {control_period!r}",
                              key="control_period")
        self.period = self.hold * self.dt
        self._plane = _plane(plant)
        self._att = _Attitude(n, self._plane, attitude == "quaternion")
        if attitude == "quaternion" and n != 6:
            raise ConfigError("quaternion attitude is for 6-DOF vehicles", key="attitude")
        self._current = _CurrentTable(environment, t_final)
        self.allocation = actuators is not None and getattr(actuators, "allocation", True)
        self._actuators = actuators
        if self.allocation:
            th = plant.thrusters
            self.T = np.asarray(plant.thruster_matrix, dtype=float)
            self.f_min = np.array([t.f_min for t in th])
            self.f_max = np.array([t.f_max for t in th])
            self._T_c = np.array([t.time_constant for t in th])
            self._rate = np.array([t.rate_limit for t in th])
            self.f = np.zeros(len(th))
        self.sensors = sensors
        self._delay = 0
        if sensors is not None:
            from ..model.sensors import delay_steps

            self._delay = delay_steps(sensors, self.dt)
        self._noise = np.zeros((0, 2 * n))
        eta = np.zeros(n) if eta0 is None else np.array(eta0, dtype=float)
        self._e = self._att.from_euler(eta)
        self._nu = np.zeros(n) if nu0 is None else np.array(nu0, dtype=float)
        self.step = 0
        self._history = deque([(self._e.copy(), self._nu.copy())], maxlen=self._delay + 1)
        self._initial = (self._e.copy(), self._nu.copy())

    @classmethod
    def from_scenario(cls, scenario) -> "PlantStepper":
        """The plant of a scenario with its options (dt, control period, current, thrusters, sensors, attitude)."""
        o = scenario.options
        return cls(scenario.plant, dt=o.get("dt", 1e-3), control_period=scenario.control_period,
                   environment=o.get("environment"), actuators=o.get("actuators"), sensors=o.get("sensors"),
                   attitude=o.get("attitude", "euler"), eta0=o.get("eta0"), nu0=o.get("nu0"),
                   t_final=o.get("t_final", 60.0))

    # ------------------------------------------------------------------ state
    @property
    def t(self) -> float:
        """Simulated time (s): ``step * dt``."""
        return self.step * self.dt

    @property
    def tick(self) -> int:
        """The control tick k of the current time (``t = k h`` between calls of :meth:`advance`)."""
        return self.step // self.hold

    def truth(self) -> tuple[np.ndarray, np.ndarray]:
        """The true ``(eta, nu)`` now: pose with Euler angles (m, rad) and body velocity (m/s, rad/s)."""
        return self._att.euler(self._e), self._nu.copy()

    @property
    def quaternion(self) -> np.ndarray | None:
        """The attitude quaternion ``[q_0, q_1, q_2, q_3]`` (body to NED) with quaternion attitude, else None."""
        return self._e[3:7].copy() if self._att.quaternion else None

    def measurement(self) -> tuple[np.ndarray, np.ndarray]:
        """The measurement ``(y_eta, y_nu)`` of the current tick: delayed, biased and noisy with sensors."""
        if self.sensors is None:
            return self.truth()
        k = self.tick
        if k >= self._noise.shape[0]:  # a longer table starts with the rows of a shorter one
            from ..model.sensors import noise_table

            self._noise = np.asarray(noise_table(self.sensors, max(2 * k, 1024), self.n), dtype=float)
        e_m, nu_m = self._history[0] if self.step >= self._delay else self._initial
        row = self._noise[k]
        return self._att.measured(e_m, row[: self.n]), nu_m + row[self.n :]

    # ------------------------------------------------------------------ dynamics
    def _nu_c(self, t, e, nu):
        if self._current.times is None:
            return np.zeros(self.n), np.zeros(self.n)
        v_c, v_c_dot = self._current(t)
        return _current_in_body(self._att, e, nu, v_c, v_c_dot)

    def _rhs(self, t, e, nu, tau):
        if self._att.singular(e):
            raise _Singular
        nu_c, nu_c_dot = self._nu_c(t, e, nu)
        R = self._att.R(e)
        return self._att.rate(e, nu), _plant_acceleration(self.plant, self._plane, R, nu, tau, nu_c, nu_c_dot)

    def advance(self, *, tau=None, f_cmd=None) -> None:
        """Hold a command over one control period ``[t_k, t_k + h)``: ``hold`` RK4 steps.

        Parameters
        ----------
        tau : array_like, shape (n,), optional
            Generalized force (N, N m), body axes; without thrusters (or with them, allocated
            here by the scenario's method when ``f_cmd`` is not given).
        f_cmd : array_like, shape (k,), optional
            Thrust commands (N) in the order of the vehicle's thrusters; with thrusters only.

        Raises
        ------
        SimulationError
            At the Euler-angle pitch singularity or when the state becomes non-finite.
        """
        n, dt = self.n, self.dt
        if self.allocation:
            if f_cmd is None:
                if tau is None:
                    raise ValueError("advance needs tau or f_cmd")
                from ..model.allocation import allocate

                f_cmd = allocate(self.T, np.asarray(tau, dtype=float), self.f_min, self.f_max,
                                 weights=self._actuators.weights, method=self._actuators.method)
            f_cmd = np.asarray(f_cmd, dtype=float)
            if f_cmd.shape != self.f.shape:
                raise ValueError(f"f_cmd must have {self.f.size} entries, one per thruster, got {f_cmd.size}")
        else:
            if f_cmd is not None:
                raise ValueError("this plant has no thruster allocation: give tau")
            tau = np.asarray(tau, dtype=float)
            if tau.shape != (n,):
                raise ValueError(f"tau must have {n} entries, got {tau.size}")
        from ..model.thrusters import thrust_step

        for _ in range(self.hold):
            t = self.t
            if self.allocation:
                self.f = thrust_step(self.f, f_cmd, dt, self._T_c, self._rate, self.f_min, self.f_max)
                tau = self.T @ self.f
            e, nu = self._e, self._nu
            try:
                k1 = self._rhs(t, e, nu, tau)
                k2 = self._rhs(t + 0.5 * dt, e + 0.5 * dt * k1[0], nu + 0.5 * dt * k1[1], tau)
                k3 = self._rhs(t + 0.5 * dt, e + 0.5 * dt * k2[0], nu + 0.5 * dt * k2[1], tau)
                k4 = self._rhs(t + dt, e + dt * k3[0], nu + dt * k3[1], tau)
            except _Singular:
                raise SimulationError(f"pitch reached the Euler-angle singularity at t = {t:g} s: use "
                                      "attitude = \"quaternion\"", time=t, quantity="theta") from None
            e = e + dt / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
            nu = nu + dt / 6.0 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
            self._e, self._nu = self._att.after_step(e), nu
            self.step += 1
            self._history.append((self._e.copy(), self._nu.copy()))
            if not (np.all(np.isfinite(self._e)) and np.all(np.isfinite(self._nu))):
                raise SimulationError(f"the state became non-finite at t = {self.t:g} s", time=self.t,
                                      quantity="state")
            if self._att.singular(self._e):
                theta = math.degrees(self._att.euler(self._e)[4])
                raise SimulationError(f"pitch theta = {theta:.6g} deg reached the Euler-angle singularity at "
                                      f"t = {self.t:g} s: use attitude = \"quaternion\"", time=self.t,
                                      quantity="theta")
