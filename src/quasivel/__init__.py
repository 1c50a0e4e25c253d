"""quasivel: velocity tracking control of fully actuated vehicles in quasi-velocities.

Implements Herman & Adamski (2017), "Non-adaptive velocity tracking controller
for a class of vehicles", Bull. Pol. Acad. Sci. Tech. Sci. 65(4): the vehicle
model (1)-(2), the decomposition M = Upsilon^-T N Upsilon^-1, the controller
(13)-(17) and its special cases, and a compiled closed-loop simulator.
"""

from .batch import BatchResult, simulate_batch
from .controllers import CONTROLLERS, GVCController, RealTimeLaw, SlotineLiController, gvc_torque_nu_form
from .decomposition import decompose
from .errors import ArgumentError, ConfigError, DecompositionError, GainError, QuasivelError, SimulationError
from .references import VelocityReference, constant, paper39, piecewise_linear, sinusoids
from .robust import robust_bound
from .scenarios import Scenario, builtin_scenarios, load_scenario
from .simulate import Result, simulate, simulate_closed_loop, simulate_ivp
from .vehicle import Vehicle, builtin_vehicles, load_vehicle

__version__ = "0.1.0"

__all__ = [
    "ArgumentError",
    "BatchResult",
    "CONTROLLERS",
    "ConfigError",
    "DecompositionError",
    "GVCController",
    "GainError",
    "QuasivelError",
    "RealTimeLaw",
    "Result",
    "Scenario",
    "SimulationError",
    "SlotineLiController",
    "Vehicle",
    "VelocityReference",
    "builtin_scenarios",
    "builtin_vehicles",
    "constant",
    "decompose",
    "gvc_torque_nu_form",
    "load_scenario",
    "load_vehicle",
    "paper39",
    "piecewise_linear",
    "robust_bound",
    "simulate",
    "simulate_batch",
    "simulate_closed_loop",
    "simulate_ivp",
    "sinusoids",
]
