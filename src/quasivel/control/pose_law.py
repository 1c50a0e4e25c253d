"""The real-time law behind the guidance cascade: a pose law taking ``eta, nu, z`` and the guidance state.

:class:`PoseLaw` is :class:`~quasivel.control.RealTimeLaw` (the compiled law (13) or a baseline)
fed by :class:`~quasivel.guidance.online.GuidanceLoop` (Fossen's reference model and the kinematic
outer loop ``nu_d = J(eta)^-1 (eta_d_dot - K_p e)`` with its exact derivative, (G1)-(G2)). At each
control tick ``t_k`` it computes, from the measured state ``x_k = [eta, nu, z]``,

1. ``nu_d, nu_d_dot`` of the outer loop at ``(eta, nu)`` and the reference model's state ``r_k``;
2. ``tau_k`` of the law at ``x_k``, ``nu_d``, ``nu_d_dot``;
3. ``r_{k+1}``: the reference model's ``hold`` RK4 steps of ``dt``,

which is what the compiled closed loop computes at its ticks (``quasivel run`` with a pose
reference). The guidance state (:attr:`PoseLaw.state`) is explicit; the integral ``z`` stays the
caller's, as in :class:`~quasivel.control.RealTimeLaw`: after the call, ``z_{k+1} = z_k + h gate
(nu_d - nu)`` with the ``nu_d`` attribute and ``law.gate``.
"""

from __future__ import annotations

import numpy as np

from ..errors import ArgumentError, ConfigError
from ..guidance.online import GuidanceLoop
from ..guidance.references import PoseReference
from .realtime import RealTimeLaw

__all__ = ["PoseLaw"]


class PoseLaw:
    """A :class:`RealTimeLaw` behind the guidance cascade of a pose reference.

    Parameters
    ----------
    law : RealTimeLaw
        The velocity law, at its control period.
    guidance : GuidanceLoop
        The reference model and the outer loop, ticked at the same period.
    """

    def __init__(self, law: RealTimeLaw, guidance: GuidanceLoop):
        if guidance.n != law.n:
            raise ConfigError(f"the guidance has {guidance.n} degrees of freedom, the law {law.n}")
        if abs(guidance.hold * guidance.dt - law.period) > 1e-9 * law.period:
            raise ConfigError(f"the guidance ticks every {guidance.hold * guidance.dt:g} s, the law every "
                              f"{law.period:g} s")
        self.law, self.guidance = law, guidance
        self.nu_d: np.ndarray | None = None
        self.nu_d_dot: np.ndarray | None = None

    @classmethod
    def from_scenario(cls, scenario, controller: str | None = None) -> "PoseLaw":
        """The cascade of a scenario with a pose reference, at its control period.

        Parameters
        ----------
        scenario : Scenario
            Its reference a :class:`~quasivel.guidance.references.PoseReference`; its
            ``control_period`` the period (else ``dt``), its ``dt`` the reference model's step.
        controller : str, optional
            Another controller of the scenario by name (``"pid"``, ...).

        Returns
        -------
        PoseLaw
        """
        from .. import features

        if not isinstance(scenario.reference, PoseReference):
            raise ConfigError("PoseLaw needs a pose reference ([reference] type = \"pose\", \"waypoints\", ...); "
                              "a velocity reference goes to RealTimeLaw.from_scenario", source=scenario.source,
                              key="reference.type")
        ctrl = scenario.controller if controller is None else scenario.controller_for(controller)
        features.check("realtime", scenario, ctrl)
        law = RealTimeLaw(ctrl, period=scenario.control_period)
        dt = float(scenario.options.get("dt") or scenario.control_period)
        hold = max(1, round(scenario.control_period / dt))
        return cls(law, GuidanceLoop(scenario.reference, dt, hold, scenario.options.get("attitude", "euler")))

    @property
    def n(self) -> int:
        """Degrees of freedom."""
        return self.law.n

    @property
    def state(self) -> np.ndarray | None:
        """The reference model's state ``[eta_d, eta_d_dot, eta_d_ddot]`` (None before the first call)."""
        return self.guidance.state

    def __call__(self, t: float, x, out: np.ndarray | None = None, *, advance: bool = True) -> np.ndarray:
        """Applied tau at tick time ``t`` and measured state ``x = [eta, nu, z]``; the guidance moves on.

        Parameters
        ----------
        t : float
            The tick's time (s); the first call puts the reference model at rest at ``eta``.
        x : array_like, shape (3n,)
            Measured pose (m, rad; Euler angles), body velocity (m/s, rad/s) and the integral (14).
        out : ndarray, shape (n,), optional
            Where to write tau.
        advance : bool
            Advance the reference model to the next tick (False: evaluate only, e.g. a repeated stamp).

        Returns
        -------
        ndarray, shape (n,)
            tau (N, N m); the outer loop's ``nu_d``, ``nu_d_dot`` are kept as attributes of those names.
        """
        x = np.ascontiguousarray(x, dtype=float)
        n = self.n
        if x.shape != (3 * n,) or not np.all(np.isfinite(x)):
            raise ArgumentError(f"x must be {3 * n} finite numbers [eta, nu, z], got shape {x.shape}")
        self.nu_d, self.nu_d_dot = self.guidance.step(float(t), x[:n], x[n:2 * n], advance=advance)
        return self.law(x, self.nu_d, self.nu_d_dot, out)
