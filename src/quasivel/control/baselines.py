"""The controllers the GVC law (13) is compared with, on the same interface and compiled path.

* :class:`PIDController`: PID on the velocity error per axis, with anti-windup
  (conditional integration), model-free: the practitioner's default.
* :class:`ComputedTorqueController`: feedback linearization,
  ``tau = M (nu_d_dot + K_P nu~ + K_I z) + C(nu) nu + D(nu) nu + g(eta)``.
* :class:`SlidingModeController`: integral sliding mode, ``s = nu~ + Lambda z``,
  ``tau = M (nu_d_dot + Lambda nu~) + C(nu) nu + D(nu) nu + g(eta) + K sat(s / phi)``.

Each ``matched_to(gvc)`` gives gains with the same closed-loop bandwidth as a
GVC controller, axis by axis (see :func:`gvc_axis_polynomial`), so that a
comparison compares structure, not tuning.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..engine import layout
from ..errors import GainError
from .base import ControlSignal, EqualByValue, pack_law, positive_gain
from .gvc import GVCController

__all__ = [
    "PIDController",
    "ComputedTorqueController",
    "SlidingModeController",
    "axis_damping",
    "gvc_axis_polynomial",
]


def axis_damping(model, nu_bar=None) -> np.ndarray:
    """Diagonal damping linearized at a typical speed: ``d_i = D_lin,ii + D_quad,ii |nu_bar_i|``.

    Parameters
    ----------
    model : Vehicle
        Its linear and quadratic damping.
    nu_bar : array_like, shape (n,), optional
        Typical speed per axis (m/s, rad/s); default 0 (linear damping only).
    """
    d = np.diag(model.linear_damping).copy()
    if nu_bar is not None:
        d += np.diag(model.quadratic_damping) * np.abs(np.asarray(nu_bar, dtype=float))
    return d


def gvc_axis_polynomial(gvc: GVCController, nu_bar=None) -> tuple[np.ndarray, np.ndarray]:
    """Per-axis characteristic polynomial ``z'' + a1 z' + a0 z = 0`` of the GVC closed loop.

    Neglecting the couplings between axes, axis i of (19) in nu coordinates reads
    ``m_i s_dot + (d_i + K_D,ii) s + k_I,i z = 0`` with ``s = z' + Lambda_i z``,
    ``m_i = M_ii``, ``d_i`` the damping linearized at the typical speed ``nu_bar``
    (:func:`axis_damping`) and ``K_D`` of (27); hence ``a1 = Lambda + (d + K_D,ii)/m``
    and ``a0 = ((d + K_D,ii) Lambda + k_I)/m``.

    Parameters
    ----------
    gvc : GVCController
        The controller (its model and gains).
    nu_bar : array_like, shape (n,), optional
        Typical speed for the damping (:func:`axis_damping`).

    Returns
    -------
    a1, a0 : ndarray, shape (n,)
    """
    m = np.diag(gvc.model.M)
    d = axis_damping(gvc.model, nu_bar)
    kd = np.diag(gvc.K_D)
    a1 = gvc.Lambda + (d + kd) / m
    a0 = ((d + kd) * gvc.Lambda + gvc.k_I) / m
    return a1, a0


class _Baseline(EqualByValue):
    """Shared behaviour of the baseline controllers (frozen dataclasses, equal by value)."""

    name = "baseline"
    kind = -1
    GAINS: tuple[str, ...] = ()

    def _check(self):
        n = self.model.dof
        for g in self.GAINS:
            object.__setattr__(self, g, positive_gain(getattr(self, g), n, g))
        if self.tau_max is not None:
            object.__setattr__(self, "tau_max", positive_gain(self.tau_max, n, "tau_max", "actuator limits"))

    @property
    def gains(self) -> dict:
        return {g: np.asarray(getattr(self, g)).tolist() for g in self.GAINS}

    def saturate(self, tau_cmd):
        """Clip each axis to ``+-tau_max`` (a copy, unchanged without limits).

        Parameters
        ----------
        tau_cmd : ndarray, shape (n,)
            Commanded generalized forces (N, N m).
        """
        return tau_cmd.copy() if self.tau_max is None else np.clip(tau_cmd, -self.tau_max, self.tau_max)

    def _pack(self, model_terms: bool, K_D, k_I, Lambda, g1, g2, g3) -> np.ndarray:
        return pack_law(self.model, K_D, k_I, Lambda, self.tau_max, self.kind, g1, g2, g3, model_terms)

    def _model_terms(self, eta, nu):
        m = self.model
        return (m.coriolis(nu) + m.damping(nu)) @ nu + m.restoring(eta)


@dataclass(frozen=True, eq=False)
class PIDController(_Baseline):
    """PID on the velocity error, per axis: ``tau = K_P nu~ + K_I z + K_D d(nu~)/dt``.

    The derivative is the backward difference of the error over the control
    period (zero at the first call). Anti-windup by conditional integration:
    while an axis saturates in the direction of its error, its integral z holds.
    Model-free: ``model`` only sets the size (and the defaults of :meth:`matched_to`).
    """

    model: object
    K_P: np.ndarray
    K_I: np.ndarray
    K_D: np.ndarray | None = None
    tau_max: np.ndarray | None = None
    anti_windup: bool = True

    name = "pid"
    kind = layout.PID
    GAINS = ("K_P", "K_I")

    def __post_init__(self):
        self._check()
        n = self.model.dof
        kd = (np.zeros(n) if self.K_D is None
              else positive_gain(self.K_D, n, "K_D", "a derivative gain", allow_zero=True))
        object.__setattr__(self, "K_D", kd)
        if not isinstance(self.anti_windup, (bool, np.bool_)):
            raise GainError(f"gain anti_windup must be True or False, got {self.anti_windup!r} "
                            f"({type(self.anti_windup).__name__})")
        object.__setattr__(self, "anti_windup", bool(self.anti_windup))

    @property
    def gains(self) -> dict:
        return {**super().gains, "K_D": self.K_D.tolist()}

    @classmethod
    def matched_to(cls, gvc: GVCController, nu_bar=None) -> "PIDController":
        """PI gains with the GVC's per-axis characteristic polynomial on the axis ``m u_dot + d u = tau``.

        ``(m + K_D) z'' + (d + K_P) z' + K_I z = 0`` with ``K_D = 0``: ``K_P = a1 m - d``, ``K_I = a0 m``
        (``K_P`` kept >= 1 % of ``a1 m``).
        """
        a1, a0 = gvc_axis_polynomial(gvc, nu_bar)
        m, d = np.diag(gvc.model.M), axis_damping(gvc.model, nu_bar)
        K_P = np.maximum(a1 * m - d, 0.01 * a1 * m)
        return cls(gvc.model, K_P=K_P, K_I=a0 * m, K_D=None, tau_max=gvc.tau_max)

    def kernel_arrays(self) -> np.ndarray:
        n = self.model.dof
        aw = np.ones(n) if self.anti_windup else np.zeros(n)
        return self._pack(False, np.diag(self.K_P), self.K_I, np.zeros(n), self.K_D, aw, self.K_I)

    def __call__(self, eta, nu, z, nu_d, nu_d_dot, e_prev=None, h=None) -> ControlSignal:
        """Evaluate the law; ``e_prev`` (previous error) and ``h`` (period) give the derivative term.

        Parameters
        ----------
        eta : array_like, shape (n,)
            Position and Euler angles (m, rad).
        nu : array_like, shape (n,)
            Body velocity (m/s, rad/s).
        z : array_like, shape (n,)
            Integral (14) of the velocity error (m, rad).
        nu_d, nu_d_dot : array_like, shape (n,)
            Desired velocity and its derivative.
        e_prev : array_like, shape (n,), optional
            The velocity error at the previous call; None at the first (no derivative term).
        h : float, optional
            Control period (s), with ``e_prev``.

        Returns
        -------
        ControlSignal
            With ``terms`` ``gate`` (the anti-windup gate) and ``error``.
        """
        e = np.asarray(nu_d, dtype=float) - np.asarray(nu, dtype=float)
        tau_cmd = self.K_P * e + self.K_I * np.asarray(z, dtype=float)
        if e_prev is not None:
            tau_cmd = tau_cmd + self.K_D * (e - np.asarray(e_prev)) / h
        tau = self.saturate(tau_cmd)
        gate = np.where(self.anti_windup & (tau != tau_cmd) & (e * tau_cmd > 0), 0.0, 1.0)
        L = 0.5 * float(np.asarray(z) @ (self.K_I * np.asarray(z)))
        return ControlSignal(tau_cmd, tau, L, {"gate": gate, "error": e})


@dataclass(frozen=True, eq=False)
class ComputedTorqueController(_Baseline):
    """Computed torque: ``tau = M (nu_d_dot + K_P nu~ + K_I z) + C(nu) nu + D(nu) nu + g(eta)``.

    With the exact model the error obeys ``nu~_dot + K_P nu~ + K_I z = 0`` on every axis.
    """

    model: object
    K_P: np.ndarray
    K_I: np.ndarray
    tau_max: np.ndarray | None = None

    name = "computed_torque"
    kind = layout.COMPUTED_TORQUE
    GAINS = ("K_P", "K_I")

    def __post_init__(self):
        self._check()

    @classmethod
    def matched_to(cls, gvc: GVCController, nu_bar=None) -> "ComputedTorqueController":
        """``K_P = a1``, ``K_I = a0``: the GVC's per-axis polynomial, exactly (no coupling, no damping left)."""
        a1, a0 = gvc_axis_polynomial(gvc, nu_bar)
        return cls(gvc.model, K_P=a1, K_I=a0, tau_max=gvc.tau_max)

    def kernel_arrays(self) -> np.ndarray:
        n = self.model.dof
        return self._pack(True, np.zeros((n, n)), np.zeros(n), np.zeros(n), self.K_P, self.K_I, np.zeros(n))

    def __call__(self, eta, nu, z, nu_d, nu_d_dot) -> ControlSignal:
        """Evaluate the law.

        Parameters
        ----------
        eta : array_like, shape (n,)
            Position and Euler angles (m, rad).
        nu : array_like, shape (n,)
            Body velocity (m/s, rad/s).
        z : array_like, shape (n,)
            Integral (14) of the velocity error (m, rad).
        nu_d, nu_d_dot : array_like, shape (n,)
            Desired velocity and its derivative.

        Returns
        -------
        ControlSignal
            With ``terms`` ``error``.
        """
        nu, z = np.asarray(nu, dtype=float), np.asarray(z, dtype=float)
        e = np.asarray(nu_d, dtype=float) - nu
        tau_cmd = self.model.M @ (np.asarray(nu_d_dot) + self.K_P * e + self.K_I * z) + self._model_terms(eta, nu)
        L = 0.5 * float(e @ self.model.M @ e)
        return ControlSignal(tau_cmd, self.saturate(tau_cmd), L, {"error": e})


@dataclass(frozen=True, eq=False)
class SlidingModeController(_Baseline):
    """Integral sliding mode with a boundary layer.

    ``s = nu~ + Lambda z``; ``tau = M (nu_d_dot + Lambda nu~) + C(nu) nu + D(nu) nu + g(eta) + K sat(s / phi)``
    with ``sat`` the unit saturation per axis. Inside the layer ``|s| < phi`` and with the
    exact model, ``M s_dot = -K s / phi``.
    """

    model: object
    Lambda: np.ndarray
    K: np.ndarray
    phi: np.ndarray
    tau_max: np.ndarray | None = None

    name = "smc"
    kind = layout.SMC
    GAINS = ("Lambda", "K", "phi")

    def __post_init__(self):
        self._check()

    @classmethod
    def matched_to(cls, gvc: GVCController, nu_bar=None, phi=None) -> "SlidingModeController":
        """Poles of the GVC's per-axis polynomial: ``Lambda`` the slow one, ``K / (m phi)`` the fast one.

        Complex pole pairs are replaced by a double pole at their modulus ``sqrt(a0)``. The layer
        ``phi`` defaults to the amplitudes of the paper's reference (39): 1 m/s on linear and
        0.1 rad/s on angular axes, so that the loop is linear (and matched) for errors of that size
        and saturates, with the same slope, beyond.
        """
        a1, a0 = gvc_axis_polynomial(gvc, nu_bar)
        disc = a1 * a1 - 4 * a0
        root = np.sqrt(np.maximum(disc, 0.0))
        slow = np.where(disc >= 0, (a1 - root) / 2, np.sqrt(a0))
        fast = np.where(disc >= 0, (a1 + root) / 2, np.sqrt(a0))
        n = gvc.model.dof
        if phi is None:
            phi = np.array([1.0, 1.0, 1.0, 0.1, 0.1, 0.1]) if n == 6 else np.array([1.0, 1.0, 0.1])
        m = np.diag(gvc.model.M)
        return cls(gvc.model, Lambda=slow, K=fast * m * phi, phi=phi, tau_max=gvc.tau_max)

    def kernel_arrays(self) -> np.ndarray:
        n = self.model.dof
        return self._pack(True, np.zeros((n, n)), np.zeros(n), self.Lambda, self.K, self.phi, np.zeros(n))

    def __call__(self, eta, nu, z, nu_d, nu_d_dot) -> ControlSignal:
        """Evaluate the law.

        Parameters
        ----------
        eta : array_like, shape (n,)
            Position and Euler angles (m, rad).
        nu : array_like, shape (n,)
            Body velocity (m/s, rad/s).
        z : array_like, shape (n,)
            Integral (14) of the velocity error (m, rad).
        nu_d, nu_d_dot : array_like, shape (n,)
            Desired velocity and its derivative.

        Returns
        -------
        ControlSignal
            With ``terms`` ``s``.
        """
        nu, z = np.asarray(nu, dtype=float), np.asarray(z, dtype=float)
        e = np.asarray(nu_d, dtype=float) - nu
        s = e + self.Lambda * z
        tau_cmd = (self.model.M @ (np.asarray(nu_d_dot) + self.Lambda * e) + self._model_terms(eta, nu)
                   + self.K * np.clip(s / self.phi, -1.0, 1.0))
        L = 0.5 * float(s @ self.model.M @ s)
        return ControlSignal(tau_cmd, self.saturate(tau_cmd), L, {"s": s})
