"""Scenario files: a plant, a controller with its model and gains, a desired velocity, a horizon.

A scenario is a TOML file (built-in by name, e.g. ``case1``, or a path)::

    name = "case2"
    vehicle = "airship_as500"        # built-in name, or a path relative to this file
    t_final = 60.0                   # s
    dt = 0.001                       # s, RK4 step

    [plant]                          # optional: the simulated plant differs from `vehicle`
    scale = { mass = 0.5, weight = 0.5, buoyancy = 0.5, inertia = 0.5 }

    [controller]
    type = "gvc"                     # gvc | slotine_li
    k_D = [95, 95, 95, 60, 60, 60]
    k_I = [85, 85, 85, 60, 60, 60]
    Lambda = [0.35, 0.35, 0.35, 1.0, 1.0, 1.0]
    saturate = true                  # clip tau to the vehicle's tau_max

    [reference]                      # optional; without it the paper's (39) (Scenario.default_reference)
    type = "paper39"                 # paper39 | constant | sinusoids | piecewise_linear

The controller's model is ``vehicle`` as written (before ``[plant]`` changes),
unless ``[controller] model`` names another vehicle: that is how robustness,
eq. (34), is studied. ``plane = "vertical"`` (or ``"horizontal"``) restricts a 6-DOF
vehicle (and a 6-DOF controller model) to that plane, :meth:`Vehicle.planar`. The
tables of a real vehicle, ``[environment]``, ``[actuators]``, ``[sensors]``,
``[simulation]`` and ``[controller] integrator`` / ``current_feedforward``, are read by
:mod:`quasivel.sim.scenario_tables`. Unknown keys are rejected.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pydantic

from .. import _config
from . import scenario_tables as tables
from ..control import LawController, make_controller
from ..errors import ConfigError, SimulationError
from .simulate import _initial_state, _steps, simulate_closed_loop
from .references import MAX_VELOCITY, VelocityReference, constant, paper39, piecewise_linear, sinusoids
from ..guidance.config import POSE_TYPES, is_pose_reference, pose_reference_from_tables
from ..model.vehicle import Vehicle
from ..model.vehicle_file import load_vehicle
from ..model.vehicle_file import DampingTermTable, ThrusterTable

__all__ = ["Scenario", "load_scenario", "scenario_from_dict", "builtin_scenarios"]

Number = float
Vec = list[Number]


class _PlantFile(_config.Closed):
    scale: dict[str, Number] = {}
    # any vehicle parameter may be overridden (validated by Vehicle)
    mass: Number | None = None
    inertia: Number | Vec | list[Vec] | None = None
    r_g: Vec | None = None
    r_b: Vec | None = None
    weight: Number | None = None
    buoyancy: Number | None = None
    added_mass: Vec | list[Vec] | None = None
    linear_damping: Vec | list[Vec] | None = None
    quadratic_damping: Vec | list[Vec] | None = None
    tau_max: Vec | None = None
    description: str | None = None
    plane: str | None = None
    damping_terms: list[DampingTermTable] | None = None  # replace the vehicle's (tables as in a vehicle file)
    thrusters: list[ThrusterTable] | None = None


Gain = Number | Vec | bool


class _ControllerFile(_config.Closed):
    type: Literal["gvc", "slotine_li", "pid", "computed_torque", "smc"] = "gvc"
    model: str | None = None
    saturate: bool = False
    tau_max: Vec | None = None
    integrator: Literal["continuous", "discrete"] | None = None  # None: "continuous", or "discrete" with [sensors]
    current_feedforward: bool | None = None
    # the gains of the chosen type (checked by make_controller): gvc, slotine_li: k_D, k_I, Lambda and
    # optionally beta, boundary_layer (the robust term of (37));
    # pid: K_P, K_I, K_D, anti_windup; computed_torque: K_P, K_I; smc: Lambda, K, phi
    model_config = pydantic.ConfigDict(extra="allow", frozen=True, strict=True)


class _ReferenceFile(_config.Closed):
    type: Literal["paper39", "constant", "sinusoids", "piecewise_linear"] = "paper39"
    values: Vec | list[Vec] | None = None
    offset: Vec | None = None
    terms: list[Vec] | None = None
    times: Vec | None = None


class _ScenarioFile(_config.Closed):
    name: str | None = None
    description: str = ""
    vehicle: str
    plane: Literal["horizontal", "vertical"] | None = None  # the planar restriction of a 6-DOF vehicle
    t_final: Number = 60.0
    dt: Number = 1e-3
    control_period: Number | None = None
    log_every: int = 1
    eta0: Vec | None = None
    nu0: Vec | None = None
    plant: _PlantFile = _PlantFile()
    controller: _ControllerFile
    controllers: dict[str, dict[str, Gain]] = {}
    reference: _ReferenceFile = _ReferenceFile()
    environment: tables._EnvironmentFile | None = None
    actuators: tables._ActuatorsFile | None = None
    sensors: tables._SensorsFile | None = None
    simulation: tables._SimulationFile | None = None
    uncertainty: dict[str, Any] | None = None  # the default SPEC of `quasivel sweep` (docs/sweeps.md)


@dataclass(frozen=True, eq=False)
class Scenario:
    """A runnable closed-loop experiment.

    Attributes
    ----------
    name : str
    plant : Vehicle
        The simulated vehicle.
    controller : LawController
        The controller, holding its own model (nominal vehicle).
    reference : VelocityReference
    options : dict
        ``t_final``, ``dt``, ``control_period``, ``log_every``, ``eta0``, ``nu0``; and, only
        when the file has the table, ``environment`` (Current), ``actuators`` (Actuators),
        ``sensors`` (Sensors), ``integrator``, ``current_feedforward``, ``attitude``: all
        keywords of :func:`~quasivel.sim.simulate.simulate_closed_loop`.
    source : str or None
        The file it came from.
    default_reference : bool
        True when the file has no ``[reference]`` table and (39) is used by default
        (:meth:`describe_reference` says so; ``quasivel run`` prints it).
    """

    name: str
    plant: Vehicle
    controller: LawController
    reference: VelocityReference
    options: dict = field(default_factory=dict)
    description: str = ""
    source: str | None = None
    baselines: dict = field(default_factory=dict)
    uncertainty: object = None  # an UncertaintySpec from the file's [uncertainty] table, or None
    default_reference: bool = False  # True: the file has no [reference] table, so (39) is used

    #: keywords accepted by :meth:`simulate` as overrides
    OVERRIDES = ("t_final", "dt", "control_period", "log_every", "eta0", "nu0", "z0")

    def controller_for(self, name: str):
        """The controller ``name`` for this scenario: the scenario's own, one given in its
        ``[controllers.<name>]`` table, or defaults matched in bandwidth to its GVC controller.

        Parameters
        ----------
        name : str
            A key of :data:`quasivel.CONTROLLERS`.

        Raises
        ------
        ConfigError
            No table for ``name`` and a scenario controller that is neither GVC nor Slotine-Li.
        """
        if name == self.controller.name:
            return self.controller
        if name in self.baselines:
            return self.baselines[name]
        from ..control import GVCController, SlotineLiController, matched_controller

        base = self.controller
        if not isinstance(base, (GVCController, SlotineLiController)):
            raise ConfigError(f"no gains for controller '{name}': give them in [controllers.{name}]",
                              source=self.source)
        gvc = base if isinstance(base, GVCController) else GVCController(
            base.model, base.k_D, base.k_I, base.Lambda, tau_max=base.tau_max)
        t = np.linspace(0.0, float(self.options.get("t_final") or 60.0), 601)
        nu_bar = np.mean(np.abs(tables.reference_values(self.reference, t)), axis=0)
        return matched_controller(name, gvc, nu_bar=nu_bar)

    @property
    def control_period(self) -> float:
        """The control period h (s): the scenario's ``control_period``, else its ``dt``.

        A scenario built without options runs at :func:`quasivel.simulate_closed_loop`'s
        default step, so that is its period too.
        """
        period = self.options.get("control_period")
        if period is None:
            period = self.options.get("dt")
        if period is None:
            import inspect


            period = inspect.signature(simulate_closed_loop).parameters["dt"].default
        return float(period)

    def describe_reference(self) -> str:
        """One line naming the desired velocity of this scenario, and whether it is the default."""
        note = " (the default: the scenario has no [reference] table)" if self.default_reference else ""
        return f"reference: {self.reference.describe()}{note}"

    def simulate(self, **overrides):
        """Run the scenario with :func:`quasivel.simulate_closed_loop`.

        Parameters
        ----------
        **overrides
            Any of :attr:`OVERRIDES`: ``t_final``, ``dt``, ``control_period``, ``log_every``,
            ``eta0``, ``nu0``, ``z0``; None keeps the scenario's value (docs/scenarios.md).
        """

        unknown = sorted(set(overrides) - set(self.OVERRIDES))
        if unknown:
            raise TypeError(f"unknown override(s) {', '.join(unknown)}; allowed: {', '.join(self.OVERRIDES)}")
        opts = {**self.options, **{k: v for k, v in overrides.items() if v is not None}}
        try:
            return simulate_closed_loop(
                self.plant, self.controller, self.reference,
                metadata={"scenario": self.name, "scenario_file": self.source}, **opts,
            )
        except ConfigError as exc:
            if exc.key in overrides:  # the value came from the caller, not from the file
                raise ConfigError(exc.problem, source=f"override of {self.name}", key=exc.key) from None
            raise exc.located(self.source) from None
        except SimulationError as exc:
            if not self.source:
                raise
            raise SimulationError(f"{self.source}: {exc}", time=exc.time, quantity=exc.quantity,
                                  partial=exc.partial) from None


def _reference(spec: _ReferenceFile, dof: int) -> VelocityReference:
    if spec.type == "paper39":
        extra = [k for k in ("values", "offset", "terms", "times") if getattr(spec, k) is not None]
        if extra:
            raise ConfigError("paper39 takes no parameters", key=f"reference.{extra[0]}")
        return paper39(dof)
    allowed = {"constant": ("values",), "sinusoids": ("offset", "terms"), "piecewise_linear": ("times", "values")}
    extra = [k for k in ("values", "offset", "terms", "times") if getattr(spec, k) is not None
             and k not in allowed[spec.type]]
    if extra:
        raise ConfigError(f"a {spec.type} reference takes only {' and '.join(allowed[spec.type])}",
                          key=f"reference.{extra[0]}")
    # the vehicle's number of DOF first, so that the error names the key that has the wrong length
    rows = spec.values if spec.type == "piecewise_linear" else [spec.values]
    for key, vecs in (("offset", [spec.offset]), ("values", rows)):
        for v in vecs or []:
            if isinstance(v, list) and len(v) != dof:
                raise ConfigError(f"must have {dof} entries, one per component of nu of the {dof}-DOF vehicle, "
                                  f"got {len(v)}", key=f"reference.{key}")
    if spec.type == "constant":
        if spec.values is None:
            raise ConfigError("constant reference needs 'values'", key="reference.values")
        ref = constant(spec.values)
    elif spec.type == "sinusoids":
        ref = sinusoids(spec.offset if spec.offset is not None else np.zeros(dof), spec.terms or [])
    else:
        if spec.times is None or spec.values is None:
            raise ConfigError("piecewise_linear needs 'times' and 'values'",
                              key="reference.times" if spec.times is None else "reference.values")
        ref = piecewise_linear(spec.times, spec.values)
    if ref.dof != dof:
        raise ConfigError(f"reference has {ref.dof} components, the vehicle {dof}", key="reference")
    return ref


def _referenced_vehicle(name_or_path, here, source, key) -> Vehicle:
    """A vehicle named in a scenario; a missing file is reported at the scenario's key."""
    try:
        return load_vehicle(name_or_path, relative_to=here)
    except ConfigError as exc:
        if exc.source is None:
            raise exc.located(source, key) from None
        if exc.key is None and not Path(exc.source).is_file():
            raise ConfigError(f"{exc.problem}: {exc.source}", source=source, key=key) from None
        raise


def scenario_from_dict(data: dict[str, Any], *, source: str | None = None, name: str | None = None) -> Scenario:
    """Build a Scenario from the contents of a scenario file; relative vehicle paths resolve next to it.

    Parameters
    ----------
    data : dict
        The parsed TOML (every key: docs/scenarios.md).
    source : str, optional
        The file it came from: named in errors, and the folder relative vehicle paths start from.
    name : str, optional
        The scenario's name when ``data`` has no ``name`` key (default ``"scenario"``).

    Raises
    ------
    ConfigError
        Naming ``source``, the key and the problem.
    """
    default_reference = "reference" not in data
    pose_table, guidance_table = data.get("reference"), data.get("guidance")
    if is_pose_reference(pose_table):
        data = {k: v for k, v in data.items() if k not in ("reference", "guidance")}
    elif guidance_table is not None:
        raise ConfigError(f"[guidance] is the outer loop of a pose reference: [reference] type must be one of "
                          f"{', '.join(POSE_TYPES)}", source=source, key="guidance")
    spec = _config.parse(_ScenarioFile, data, source=source)
    here = Path(source).parent if source else None
    nominal = _in_plane(_referenced_vehicle(spec.vehicle, here, source, "vehicle"), spec.plane, source, "vehicle")
    plant = nominal
    overrides = spec.plant.model_dump(exclude={"scale"}, exclude_none=True)
    for prefix, change in (("plant", lambda v: v.replace(**overrides) if overrides else v),
                           ("plant.scale", lambda v: v.scaled(**spec.plant.scale) if spec.plant.scale else v)):
        try:
            plant = change(plant)
        except ConfigError as exc:
            raise ConfigError(exc.problem, source=source, key=f"{prefix}.{exc.key}" if exc.key else prefix) from None
    if plant is not nominal:
        plant = plant.replace(name=f"{nominal.name} (modified by {Path(source).name if source else 'scenario'})")
    c = spec.controller
    model = nominal if c.model is None else _in_plane(
        _referenced_vehicle(c.model, here, source, "controller.model"), spec.plane, source, "controller.model")
    if model.dof != plant.dof:
        raise ConfigError(f"controller model '{model.name}' has {model.dof} DOF, the plant {plant.dof}",
                          source=source, key="controller.model")
    tau_max = None
    if c.tau_max is not None:
        tau_max = c.tau_max
    elif c.saturate:
        if plant.tau_max is None:
            raise ConfigError("saturate = true but the vehicle has no tau_max", source=source, key="controller.saturate")
        tau_max = plant.tau_max
    gains = dict(c.model_extra or {})
    try:
        controller = make_controller(c.type, model, gains, tau_max=tau_max)
    except ConfigError as exc:
        raise ConfigError(exc.problem, source=source, key=f"controller.{exc.key}" if exc.key else "controller") from None
    baselines = {}
    for name, g in spec.controllers.items():
        try:
            baselines[name] = make_controller(name, model, dict(g), tau_max=tau_max)
        except ConfigError as exc:
            key = f"controllers.{name}.{exc.key}" if exc.key else f"controllers.{name}"
            raise ConfigError(exc.problem, source=source, key=key) from None
    options = {k: getattr(spec, k) for k in ("t_final", "dt", "control_period", "log_every", "eta0", "nu0")}
    options.update(tables.table_options(spec, data, plant, spec.dt, source))
    if is_pose_reference(pose_table):
        reference = pose_reference_from_tables(pose_table, guidance_table, plant.dof, getattr(plant, "plane", None),
                                               here, source)
        if spec.controller.integrator == "continuous":
            raise ConfigError("a pose reference runs the outer loop at the control ticks, with the discrete "
                              "integrator: set integrator = \"discrete\" (or leave it out)", source=source,
                              key="controller.integrator")
        options["integrator"] = "discrete"
    else:
        try:
            reference = _reference(spec.reference, plant.dof)
        except ConfigError as exc:
            raise ConfigError(exc.problem, source=source, key=exc.key) from None
    uncertainty = None
    if spec.uncertainty is not None:
        from ..model.uncertainty import spec_from_mapping

        uncertainty = spec_from_mapping(spec.uncertainty, source=source, prefix="uncertainty")
    scenario = Scenario(
        name=spec.name or name or "scenario", plant=plant, controller=controller, reference=reference,
        options=options, description=spec.description, source=source, baselines=baselines,
        uncertainty=uncertainty, default_reference=default_reference,
    )
    # validate the options now, not at run time

    try:
        _check_options(spec)
        _steps(spec.t_final, spec.dt, spec.control_period, spec.log_every)
        _initial_state(plant.dof, spec.eta0, spec.nu0, None, check_pitch=options.get("attitude") != "quaternion")
        sensors = options.get("sensors")
        if sensors is not None and sensors.delay >= spec.t_final:
            raise ConfigError(f"{sensors.delay:g} s is not shorter than the run (t_final = {spec.t_final:g} s): the "
                              "controller would never see a measurement", key="sensors.delay")
    except ConfigError as exc:
        raise exc.located(source) from None
    tables.check_dissipativity(controller, reference, spec.t_final, source)
    return scenario


def _in_plane(vehicle: Vehicle, plane: str | None, source, key: str) -> Vehicle:
    """``vehicle`` restricted to the scenario's ``plane`` (a 6-DOF vehicle), or as it is (no plane, or already in it)."""
    if plane is None:
        return vehicle
    if vehicle.dof == 6:
        return vehicle.planar(plane)
    own = getattr(vehicle, "plane", None) or "horizontal"
    if own != plane:
        raise ConfigError(f"the scenario is in the {plane} plane, but {key} '{vehicle.name}' is a 3-DOF vehicle in "
                          f"the {own} plane", source=source, key="plane")
    return vehicle


#: Largest |entry| of an initial position (m, rad) / velocity (m/s, rad/s) and of a controller's tau_max (N, N m).
MAX_POSITION = 1e9
MAX_TAU = 1e13


def _check_options(spec: _ScenarioFile) -> None:
    """Times finite and > 0 with a countable number of steps; initial state and limits within sensible ranges."""
    for key, limit in (("eta0", MAX_POSITION), ("nu0", MAX_VELOCITY), ("controller.tau_max", MAX_TAU)):
        v = spec.controller.tau_max if key == "controller.tau_max" else getattr(spec, key)
        if v is not None and any(abs(x) > limit for x in v):
            raise ConfigError(f"|entries| must be <= {limit:g}, got {max(abs(x) for x in v):g}", key=key)
    for key in ("dt", "t_final", "control_period"):
        v = getattr(spec, key)
        if v is not None and not (math.isfinite(v) and v > 0):
            raise ConfigError(f"must be a finite number > 0 s, got {v!r}", key=key)
    for key in ("t_final", "control_period"):
        v = getattr(spec, key)
        if v is not None and not math.isfinite(v / spec.dt):
            raise ConfigError(f"{v:g} s is more steps of dt = {spec.dt:g} s than can be counted", key=key)


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load a built-in scenario (``case1``, ``case2``, ``case3``, ...) or a scenario TOML file.

    Parameters
    ----------
    name_or_path : str or Path
        A built-in name (``quasivel scenarios`` lists them) or a path to a TOML file.

    Raises
    ------
    ConfigError
        Naming the file, the key and the problem.
    """
    path = _config.resolve("scenarios", name_or_path)
    return scenario_from_dict(_config.read_toml(path), source=str(path), name=path.stem)


def builtin_scenarios() -> list[str]:
    """Names of the scenarios shipped with quasivel."""
    return _config.builtin_names("scenarios")

