"""Velocity tracking controllers: the GVC law (13) and the laws it is compared with."""

from __future__ import annotations

import dataclasses

from ..errors import ConfigError, GainError
from .base import ControlSignal, LawController, positive_gain
from .baselines import ComputedTorqueController, PIDController, SlidingModeController, gvc_axis_polynomial
from .gvc import GVCController, gvc_torque_nu_form
from .realtime import RealTimeLaw
from .pose_law import PoseLaw
from .slotine_li import SlotineLiController

__all__ = [
    "CONTROLLERS",
    "ComputedTorqueController",
    "ControlSignal",
    "GVCController",
    "LawController",
    "PIDController",
    "PoseLaw",
    "RealTimeLaw",
    "SlidingModeController",
    "SlotineLiController",
    "gain_names",
    "gvc_axis_polynomial",
    "gvc_torque_nu_form",
    "make_controller",
    "matched_controller",
    "positive_gain",
]

#: Controllers by the name used in scenario files and on the command line.
CONTROLLERS = {
    "gvc": GVCController,
    "slotine_li": SlotineLiController,
    "pid": PIDController,
    "computed_torque": ComputedTorqueController,
    "smc": SlidingModeController,
}


def gain_names(cls) -> tuple[str, ...]:
    """The tunable parameters of a controller class (its fields other than model and tau_max)."""
    return tuple(f.name for f in dataclasses.fields(cls) if f.init and f.name not in ("model", "tau_max"))


def _cls(name: str):
    if name not in CONTROLLERS:
        raise ConfigError(f"unknown controller '{name}' (known: {', '.join(CONTROLLERS)})")
    return CONTROLLERS[name]


def make_controller(name: str, model, gains: dict, tau_max=None):
    """Build controller ``name`` on ``model`` from a dict of gains; errors name the gain.

    Parameters
    ----------
    name : str
        A key of :data:`CONTROLLERS`.
    model : Vehicle
        The controller's model.
    gains : dict
        Gain name to value (see :func:`gain_names`).
    tau_max : array_like, shape (n,), optional
        Actuator limits (N, N m).

    Raises
    ------
    ConfigError
        With the gain as its key: an unknown, missing or invalid gain.
    """
    cls = _cls(name)
    allowed = gain_names(cls)
    unknown = sorted(set(gains) - set(allowed))
    if unknown:
        raise ConfigError(f"unknown key: not a gain of controller '{name}' (its gains: {', '.join(allowed)})",
                          key=unknown[0])
    required = [f.name for f in dataclasses.fields(cls)
                if f.name in allowed and f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING]
    missing = [g for g in required if g not in gains]
    if missing:
        raise ConfigError(f"controller '{name}' needs gain(s) {', '.join(missing)}", key=missing[0])
    try:
        return cls(model, **gains, tau_max=tau_max)
    except GainError as exc:
        gain = next((g for g in (*allowed, "tau_max") if f"gain {g}" in str(exc)), None)
        raise ConfigError(str(exc), key=gain) from None


def matched_controller(name: str, gvc: GVCController, nu_bar=None):
    """Controller ``name`` with default gains matched in per-axis bandwidth to ``gvc`` (same model, limits).

    The damping is linearized at the typical speed ``nu_bar`` (e.g. the mean |nu_d|).
    Slotine-Li (38) takes the GVC gains themselves, as in the paper's Sec. 3.3, with the
    robust term's ``beta`` and ``boundary_layer`` (applied to ``s`` instead of ``s_xi``).

    Parameters
    ----------
    name : str
        A key of :data:`CONTROLLERS`.
    gvc : GVCController
        The controller to match.
    nu_bar : array_like, shape (n,), optional
        Typical speed per axis (m/s, rad/s).
    """
    cls = _cls(name)
    if cls is GVCController:
        return gvc
    if cls is SlotineLiController:
        return SlotineLiController(gvc.model, gvc.k_D, gvc.k_I, gvc.Lambda, tau_max=gvc.tau_max, beta=gvc.beta,
                                   boundary_layer=gvc.boundary_layer)
    if not hasattr(cls, "matched_to"):
        raise ConfigError(f"controller '{name}' has no default gains: give them in [controllers.{name}]")
    return cls.matched_to(gvc, nu_bar=nu_bar)
