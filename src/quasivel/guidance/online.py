"""The cascade one control tick at a time, for a controller on a vehicle (NumPy form).

:class:`GuidanceLoop` is what the closed loop of :func:`quasivel.simulate_closed_loop` computes
at each tick with a pose reference, written for a program that receives the measurements one by
one (the ROS 2 controller, :mod:`quasivel.ros2.law_loop`): the reference model's state ``x_k``
(explicit, ``GuidanceLoop.state``), its output ``[eta_d, eta_d_dot, eta_d_ddot]`` at the tick,
the outer loop's ``nu_d``, ``nu_d_dot`` at the measurement, and then ``x_{k+1}``: ``hold`` RK4 steps
of ``dt`` with the target held over each (:func:`quasivel.guidance.reference_model.rk4_step`), as
the table the kernel reads is built. The reference model starts at the first measured pose.

The target can be replaced while running, as a pilot or a mission planner does: a new setpoint
(:meth:`GuidanceLoop.set_setpoint`, ROS's ``goal_pose``) or a new path of waypoints from now on
(:meth:`GuidanceLoop.set_path`, ROS's ``path``); the reference model continues from its state, so
the desired pose stays smooth.
"""

from __future__ import annotations

import numpy as np

from .outer_loop import angle_indices, outer_loop
from .reference_model import output, rk4_step
from .references import PoseReference, setpoint, waypoints

__all__ = ["GuidanceLoop"]


class GuidanceLoop:
    """The reference model and the outer loop of a :class:`PoseReference`, ticked by the caller.

    Parameters
    ----------
    reference : PoseReference
        The target, the reference model and ``K_p``.
    dt : float
        The reference model's RK4 step (s): the scenario's ``dt``.
    hold : int
        Steps per control tick (the period is ``hold dt``).
    attitude : {"euler", "quaternion"}
        The outer loop's attitude error (:func:`quasivel.guidance.outer_loop.outer_loop`).
    """

    def __init__(self, reference: PoseReference, dt: float, hold: int, attitude: str = "euler"):
        self.reference = reference
        self.attitude = attitude
        self.dt, self.hold = float(dt), int(hold)
        self.t0 = 0.0  # the time the target's clock starts at
        self.state: np.ndarray | None = None
        self.desired_pose: np.ndarray | None = None  # eta_d of the last step
        self._unwrap: np.ndarray | None = None

    @property
    def n(self) -> int:
        """Degrees of freedom."""
        return self.reference.dof

    def _target(self, t: float) -> np.ndarray:
        r = self.reference.target(t - self.t0)[0]
        return r - self._unwrap

    def start(self, eta) -> None:
        """Put the reference model at rest at ``eta`` (m, rad): called by the first :meth:`step`.

        Parameters
        ----------
        eta : array_like, shape (n,)
            The vehicle's pose.
        """
        eta = np.asarray(eta, dtype=float)
        self.state = np.concatenate([eta, np.zeros(2 * self.n)])
        self._whole_turns(eta)

    def _whole_turns(self, eta) -> None:
        """Move the target's angles by whole turns to within pi of ``eta``'s (as :meth:`PoseReference.target_from`)."""
        r0 = self.reference.target(0.0)[0]
        self._unwrap = np.zeros(self.n)
        for i in angle_indices(self.n):
            self._unwrap[i] = 2.0 * np.pi * np.round((r0[i] - float(eta[i])) / (2.0 * np.pi))

    def set_setpoint(self, pose) -> None:
        """Hold ``pose`` from now on (m, rad; NED, as eta), keeping the gains and the reference model.

        Parameters
        ----------
        pose : array_like, shape (n,)
            The new setpoint.
        """
        ref = self.reference
        self.reference = setpoint(pose, ref.K_p, ref.model, ref.plane, tolerance=ref.tolerance)
        self.t0 = 0.0
        self._whole_turns(self.state[: self.n] if self.state is not None else np.asarray(pose, dtype=float))

    def set_path(self, points, speed: float, t: float, **kw) -> None:
        """Follow waypoints from time ``t`` on (:func:`quasivel.guidance.references.waypoints`).

        Parameters
        ----------
        points : array_like, shape (P, 4), (P, 3) or (P, 2)
            Waypoints (m, rad; NED) as :func:`~quasivel.guidance.references.waypoints` takes them.
        speed : float
            Speed along the segments (m/s).
        t : float
            The time the path starts (s).
        **kw
            ``heading``, ``turn_rate``, ``stop`` of :func:`~quasivel.guidance.references.waypoints`.
        """
        ref = self.reference
        self.reference = waypoints(points, speed, ref.K_p, ref.model, ref.plane, tolerance=ref.tolerance, **kw)
        self.t0 = float(t)
        self._whole_turns(self.state[: self.n] if self.state is not None else self.reference.poses[0])

    def step(self, t: float, eta, nu, advance: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """``(nu_d, nu_d_dot)`` of tick time ``t`` at the measurement ``(eta, nu)``; then the model moves on.

        Parameters
        ----------
        t : float
            The tick's time (s).
        eta, nu : array_like, shape (n,)
            Measured pose (m, rad; NED, Euler angles) and body velocity (m/s, rad/s).
        advance : bool
            Advance the reference model to the next tick (False: evaluate only, e.g. a repeated stamp).
        """
        eta, nu = np.asarray(eta, dtype=float), np.asarray(nu, dtype=float)
        if self.state is None:
            self.start(eta)
        n, ref = self.n, self.reference
        row = output(ref.model, self.state, self._target(t))
        nu_d, nu_d_dot = outer_loop(eta, nu, row[:n], row[n:2 * n], row[2 * n:], ref.K_p, ref.plane, self.attitude)
        self.desired_pose = row[:n].copy()
        if advance:
            x = self.state
            for j in range(self.hold):
                x = rk4_step(ref.model, x, self._target(t + j * self.dt), self.dt)
            self.state = x
        return nu_d, nu_d_dot
