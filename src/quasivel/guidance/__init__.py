"""Guidance: from a pose or a path to the desired velocity that law (13) tracks.

Layers, top to bottom: :mod:`~quasivel.guidance.config` (the scenario's ``[reference]`` pose types and
``[guidance]``), :mod:`~quasivel.guidance.references` (:class:`PoseReference` and its builders),
:mod:`~quasivel.guidance.metrics` (position, cross- and along-track errors),
:mod:`~quasivel.guidance.reference_model` (Fossen's third-order model with limits),
:mod:`~quasivel.guidance.outer_loop` (the kinematic loop ``nu_d = J^-1 (eta_d_dot - K_p e)`` and its
exact derivative), and :mod:`~quasivel.guidance.kernel` (their compiled forms, which the closed
loop of :mod:`quasivel.sim` runs). docs/guidance.md says how to choose the gains.
"""

from __future__ import annotations

from .outer_loop import outer_loop, pose_error
from .reference_model import ReferenceModel
from .references import PoseReference, circle, lawnmower, setpoint, square, trajectory, waypoints

__all__ = ["PoseReference", "ReferenceModel", "outer_loop", "pose_error", "setpoint", "waypoints", "lawnmower",
           "square", "circle", "trajectory"]
