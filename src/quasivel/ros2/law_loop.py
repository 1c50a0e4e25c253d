"""The scenario's controller as it runs on a vehicle, one measurement at a time, without ROS.

:class:`LawLoop` is what the ROS 2 controller node (:mod:`quasivel.ros2.controller`) and
``quasivel replay`` (:mod:`quasivel.ros2.replay`) compute at each control tick k, and what the
compiled closed loop computes with the discrete integrator (``quasivel.engine._kernel.advance``):

1. the desired velocity ``nu_d(t_k)``, ``nu_d_dot(t_k)`` (the scenario's reference, or given); with a
   pose reference, the outer loop's at the measurement (:class:`quasivel.guidance.online.GuidanceLoop`:
   the reference model and ``nu_d = J(eta)^-1 (eta_d_dot - K_p e)``);
2. the law at the measurement, ``tau_k = law(y_eta, y_nu, z_k, nu_d, nu_d_dot)``: the compiled
   law of :class:`~quasivel.control.RealTimeLaw` (GVC (13), or a baseline), with its saturation and
   beta term;
3. with thrusters, the allocation ``f_cmd = allocate(T, tau_k)`` by the scenario's method;
4. the discrete integrator (14), ``z_{k+1} = z_k + h gate (nu_d(t_k) - y_nu)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..control import RealTimeLaw
from ..errors import ConfigError
from ..guidance.online import GuidanceLoop
from ..guidance.references import PoseReference

__all__ = ["LawLoop", "Command"]


@dataclass(frozen=True)
class Command:
    """The output of one tick: the law's applied and commanded tau (N, N m), the thrust commands
    (N, with thrusters, else None), the Lyapunov function L (J) and the integral z_k it used."""

    tau: np.ndarray
    tau_cmd: np.ndarray
    f_cmd: np.ndarray | None
    lyapunov: float
    z: np.ndarray


class LawLoop:
    """A scenario's law with its discrete integrator and allocation, ticked by the caller.

    Parameters
    ----------
    scenario : Scenario
        The law, its period h (:attr:`Scenario.control_period`), the reference and the
        thrusters come from it.
    controller : str, optional
        A controller name (``"gvc"``, ``"pid"``, ...; :meth:`Scenario.controller_for`); default
        the scenario's own.

    Raises
    ------
    ConfigError
        The scenario uses the current feed-forward, which needs the current's value (not
        something a vehicle measures).
    """

    def __init__(self, scenario, controller: str | None = None):
        if scenario.options.get("current_feedforward"):
            raise ConfigError("the current feed-forward needs the true current, which a controller on a "
                              "vehicle does not have: set it to false", source=scenario.source,
                              key="controller.current_feedforward")
        self.scenario = scenario
        self.guidance = None
        if isinstance(scenario.reference, PoseReference):
            ctrl = scenario.controller if controller is None else scenario.controller_for(controller)
            self.law = RealTimeLaw(ctrl, period=scenario.control_period)
            dt = float(scenario.options.get("dt") or scenario.control_period)
            self.guidance = GuidanceLoop(scenario.reference, dt, max(1, round(scenario.control_period / dt)),
                                         scenario.options.get("attitude", "euler"))
        else:
            self.law = RealTimeLaw.from_scenario(scenario, controller)
        self.n = self.law.n
        self.period = self.law.period
        self.reference = scenario.reference
        self.z = np.zeros(self.n)
        actuators = scenario.options.get("actuators")
        self.allocation = actuators is not None and actuators.allocation
        if self.allocation:
            plant = scenario.plant
            self.T = np.asarray(plant.thruster_matrix, dtype=float)
            self.f_min = np.array([t.f_min for t in plant.thrusters])
            self.f_max = np.array([t.f_max for t in plant.thrusters])
            self._weights, self._method = actuators.weights, actuators.method
        self._x = np.zeros(3 * self.n)

    @property
    def thruster_names(self) -> list[str]:
        """The thrusters' names in the order of :attr:`Command.f_cmd` (``[[thrusters]]`` of the vehicle)."""
        if not self.allocation:
            return []
        return [t.name or f"T{j + 1}" for j, t in enumerate(self.scenario.plant.thrusters)]

    def desired(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """The scenario's ``nu_d(t)``, ``nu_d_dot(t)`` (m/s, rad/s; m/s^2, rad/s^2).

        Parameters
        ----------
        t : float
            Time (s).
        """
        nu_d, nu_d_dot = self.reference.evaluate_numpy(float(t))
        return np.asarray(nu_d, dtype=float), np.asarray(nu_d_dot, dtype=float)

    def reset_integrator(self) -> None:
        """z = 0 and the law's memory (a PID's previous error) forgotten."""
        self.z[:] = 0.0
        self.law.reset()

    def step(self, t: float, eta, nu, nu_d=None, nu_d_dot=None, *, integrate: bool = True) -> Command:
        """One control tick at time t from the measured pose ``eta`` (NED, Euler angles) and velocity ``nu``.

        Parameters
        ----------
        t : float
            The measurement's time (s): the reference is evaluated there.
        eta, nu : array_like, shape (n,)
            Measured pose (m, rad) and body velocity (m/s, rad/s), Fossen's frames (NED, FRD).
        nu_d, nu_d_dot : array_like, shape (n,), optional
            The desired velocity and its derivative; default the scenario's reference at t
            (``nu_d_dot`` zero when only ``nu_d`` is given).
        integrate : bool
            Advance z after the law (the discrete integrator); False evaluates only.

        Raises
        ------
        ArgumentError
            A non-finite or wrongly sized input (nothing is computed, z is unchanged).
        """
        n = self.n
        eta, nu = np.asarray(eta, dtype=float).ravel(), np.asarray(nu, dtype=float).ravel()
        if eta.size != n or nu.size != n:
            from ..errors import ArgumentError

            raise ArgumentError(f"eta and nu must have {n} entries each, got {eta.size} and {nu.size}")
        if nu_d is None and self.guidance is not None:
            if not (np.all(np.isfinite(eta)) and np.all(np.isfinite(nu))):
                from ..errors import ArgumentError

                raise ArgumentError("eta and nu must be finite (the outer loop reads them)")
            nu_d, nu_d_dot = self.guidance.step(t, eta, nu, advance=integrate)
        elif nu_d is None:
            nu_d, ref_dot = self.desired(t)
            nu_d_dot = ref_dot if nu_d_dot is None else nu_d_dot
        nu_d = np.ascontiguousarray(nu_d, dtype=float)
        nu_d_dot = np.zeros(n) if nu_d_dot is None else np.ascontiguousarray(nu_d_dot, dtype=float)
        x = self._x
        x[:n], x[n : 2 * n], x[2 * n :] = eta, nu, self.z
        z_k = self.z.copy()
        tau = self.law(x, nu_d, nu_d_dot)
        f_cmd = None
        if self.allocation:
            from ..model.allocation import allocate

            f_cmd = allocate(self.T, tau, self.f_min, self.f_max, weights=self._weights, method=self._method)
        if integrate:
            self.z += self.period * self.law.gate * (nu_d - nu)
        return Command(tau=tau, tau_cmd=self.law.tau_cmd.copy(), f_cmd=f_cmd, lyapunov=self.law.lyapunov, z=z_k)
