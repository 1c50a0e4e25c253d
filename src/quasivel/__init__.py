"""quasivel: velocity tracking control of fully actuated vehicles in quasi-velocities.

Implements Herman & Adamski (2017), "Non-adaptive velocity tracking controller
for a class of vehicles", Bull. Pol. Acad. Sci. Tech. Sci. 65(4): the vehicle
model (1)-(2), the decomposition M = Upsilon^-T N Upsilon^-1, the controller
(13)-(17) and its special cases, and a compiled closed-loop simulator.

The public names are imported on first use (PEP 562), so ``import quasivel``
and ``quasivel --help`` load neither NumPy nor Numba nor Matplotlib;
``import quasivel as qv; qv.simulate(...)`` works as before. Importing the
package also chooses the Numba cache directory (:mod:`quasivel._cache`), so
every way of starting it shares one compiled kernel.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
import types
from typing import TYPE_CHECKING

from . import _cache

_cache.configure_numba_cache()

#: Public name -> the module that defines it.
_EXPORTS = {
    "BatchResult": ".sim.batch",
    "simulate_batch": ".sim.batch",
    "CONTROLLERS": ".control",
    "GVCController": ".control",
    "RealTimeLaw": ".control",
    "SlotineLiController": ".control",
    "gvc_torque_nu_form": ".control",
    "decompose": ".model.decomposition",
    "allocate": ".model.allocation",
    "ArgumentError": ".errors",
    "ConfigError": ".errors",
    "DecompositionError": ".errors",
    "GainError": ".errors",
    "QuasivelError": ".errors",
    "SimulationError": ".errors",
    "VelocityReference": ".sim.references",
    "constant": ".sim.references",
    "paper39": ".sim.references",
    "piecewise_linear": ".sim.references",
    "sinusoids": ".sim.references",
    "robust_bound": ".studies.robust",
    "Scenario": ".sim.scenarios",
    "builtin_scenarios": ".sim.scenarios",
    "load_scenario": ".sim.scenarios",
    "Result": ".sim.simulate",
    "simulate": ".sim.api",
    "simulate_closed_loop": ".sim.simulate",
    "simulate_ivp": ".sim.simulate",
    "Vehicle": ".model.vehicle",
    "builtin_vehicles": ".model.vehicle_file",
    "load_vehicle": ".model.vehicle_file",
    "to_iosystem": ".interop.control",
}

__all__ = sorted(_EXPORTS)

if TYPE_CHECKING:  # static analysers and IDEs see the eager imports
    from .sim.batch import BatchResult, simulate_batch
    from .control import CONTROLLERS, GVCController, RealTimeLaw, SlotineLiController, gvc_torque_nu_form
    from .model.decomposition import decompose
    from .model.allocation import allocate
    from .errors import ArgumentError, ConfigError, DecompositionError, GainError, QuasivelError, SimulationError
    from .sim.references import VelocityReference, constant, paper39, piecewise_linear, sinusoids
    from .studies.robust import robust_bound
    from .sim.scenarios import Scenario, builtin_scenarios, load_scenario
    from .sim.api import simulate
    from .sim.simulate import Result, simulate_closed_loop, simulate_ivp
    from .model.vehicle import Vehicle
    from .model.vehicle_file import builtin_vehicles, load_vehicle
    from .interop.control import to_iosystem


def __getattr__(name: str):
    """Import a public name, a submodule or ``__version__`` on first access (PEP 562).

    Parameters
    ----------
    name : str
        The attribute asked for.
    """
    if name in _EXPORTS:
        value = getattr(importlib.import_module(_EXPORTS[name], __name__), name)
    elif name == "__version__":
        from ._version import version

        value = version()
    elif not name.startswith("__") and importlib.util.find_spec(f"{__name__}.{name}") is not None:
        return importlib.import_module(f"{__name__}.{name}")
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    globals()[name] = value  # later accesses skip __getattr__
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__) | {"__version__"})


class _Package(types.ModuleType):
    """The package's module type: a submodule named like a public name does not shadow it.

    Importing ``quasivel.sim.simulate`` (the module) makes the import system set the package's
    attribute ``simulate``; the public name (the function) must stay what ``qv.simulate`` is,
    as it was when the package imported its names eagerly.
    """

    def __setattr__(self, name, value):
        if name in _EXPORTS and isinstance(value, types.ModuleType):
            return  # resolved by __getattr__ to the public object
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package
