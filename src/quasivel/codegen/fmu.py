"""FMI 2.0 co-simulation units of a scenario: the plant, the controller, or the closed loop.

:func:`build_fmu` generates C (the plant of :mod:`quasivel.codegen.c_plant`, the law of
:mod:`quasivel.codegen.c_law`, the reference of :mod:`quasivel.codegen.c_reference` and the
FMI 2.0 wrapper of :mod:`quasivel.codegen.c_fmi2`), compiles it here for linux64 with a C
compiler (``$CC``, else gcc), and zips it with its ``modelDescription.xml`` into an ``.fmu``:
no Python inside, so any FMI importer can load it. The C sources travel in ``sources/`` too.

The variables, one table (:func:`fmu_variables`) from which both the XML and the C value
references are written (SI units, Euler angles; 3 DOF: surge, sway, yaw, or in the vertical plane
surge, heave, pitch):

* ``plant``: inputs ``tau_1..tau_n``; outputs ``eta_1..eta_n``, ``nu_1..nu_n``; parameters
  ``eta0_*``, ``nu0_*`` (the initial state, the scenario's by default);
* ``controller``: inputs ``eta_*``, ``nu_*``, ``nu_d_*``, ``nu_d_dot_*``; output ``tau_*``
  (direct feedthrough of the inputs, with the integral z held over the step); parameters: the
  law's gains (below);
* ``closed-loop``: outputs ``eta_*``, ``nu_*``, ``nu_d_*``, ``tau_*``; parameters ``eta0_*``, ``nu0_*``
  and the law's gains.

A pose reference (:class:`~quasivel.guidance.references.PoseReference`, the guidance cascade) is
computed by the guidance of ``quasivel codegen`` (:mod:`quasivel.codegen.c_guidance`,
``qv_guidance.c``: the reference model and the kinematic outer loop (G1)-(G2),
``nu_d = J(eta)^-1 (eta_d_dot - K_p (eta - eta_d))`` with its exact derivative) at each control
tick, before the law: the controller's inputs are then ``eta_*``, ``nu_*`` alone and it outputs,
after tau, the desired pose ``eta_d_*`` and the ``nu_d_*``, ``nu_d_dot_*`` it gave the law; the
closed loop outputs ``eta_d_*`` before ``nu_d_*``. The plant is the plant alone, the same FMU
whatever the reference.

A real vehicle's features (:mod:`quasivel.features` lists what each part carries): with
``[actuators] allocation`` the plant's inputs are the k thrust commands ``f_1..f_k`` (N) in place of
tau, through the thrusters' lag, rate limit and bounds (:mod:`quasivel.codegen.c_thrusters`), and
it outputs the delivered ``thrust_*``; the controller outputs the allocated ``f_*`` after tau; the
closed loop both. A current (:mod:`quasivel.codegen.c_current`, its table drawn as the run draws
it) puts the plant in the relative velocity. ``[sensors]`` (:mod:`quasivel.codegen.c_sensors`, the
run's noise table for the ticks of ``[0, t_final]``, bias, delay) give the plant the outputs
``eta_m_*``, ``nu_m_*`` (the measurement at each control tick) and the closed loop's law its input.
With ``[simulation] attitude = "quaternion"`` the plant's state holds a unit quaternion; its
``eta_*`` are the Euler angles of R(q), as ``quasivel run`` logs them, and ``eta0_*`` (Euler
angles) may start at a pitch of 90 deg.

The gains are parameters ``<gain>_<axis>`` (``k_D_1``, ``k_I_1``, ``Lambda_1``, ... for gvc and
slotine_li; the other laws' names in :mod:`quasivel.codegen.c_gains`), ``variability="fixed"``,
their start values the scenario's: set before ``fmi2ExitInitializationMode``, they are applied
to the law as quasivel applies them (K_D re-derived from k_D). Every parameter is checked with
the scenario loader's rule (:func:`parameter_rules`, :mod:`quasivel.codegen.checks`): a value it
refuses is refused by ``fmi2SetReal`` (fmi2Error and one logged line), Theorem 1's dissipation
on ``k_D`` at ``fmi2ExitInitializationMode``. The vehicle's constants, the model's and the
reference are compiled in (regenerate to change them).
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import tempfile
import uuid
import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import quoteattr

from ..errors import ConfigError, QuasivelError
from .c_fmi2 import PARTS, fmi2_config, fmi2_wrapper

__all__ = ["Fmu", "FmuVariable", "PARTS", "build_fmu", "fmu_variables", "model_identifier", "parameter_rules"]

_AXES = {
    6: {"eta": [("x", "north position", "m"), ("y", "east position", "m"), ("z", "down position (depth)", "m"),
                ("phi", "roll angle", "rad"), ("theta", "pitch angle", "rad"), ("psi", "yaw angle", "rad")],
        "nu": [("u", "surge velocity", "m/s"), ("v", "sway velocity", "m/s"), ("w", "heave velocity", "m/s"),
               ("p", "roll rate", "rad/s"), ("q", "pitch rate", "rad/s"), ("r", "yaw rate", "rad/s")],
        "tau": [("X", "surge force", "N"), ("Y", "sway force", "N"), ("Z", "heave force", "N"),
                ("K", "roll moment", "N.m"), ("M", "pitch moment", "N.m"), ("N", "yaw moment", "N.m")]},
    3: {"eta": [("x", "north position", "m"), ("y", "east position", "m"), ("psi", "yaw angle", "rad")],
        "nu": [("u", "surge velocity", "m/s"), ("v", "sway velocity", "m/s"), ("r", "yaw rate", "rad/s")],
        "tau": [("X", "surge force", "N"), ("Y", "sway force", "N"), ("N", "yaw moment", "N.m")]},
    "vertical": {"eta": [("x", "north position", "m"), ("z", "down position (depth)", "m"),
                         ("theta", "pitch angle", "rad")],
                 "nu": [("u", "surge velocity", "m/s"), ("w", "heave velocity", "m/s"), ("q", "pitch rate", "rad/s")],
                 "tau": [("X", "surge force", "N"), ("Z", "heave force", "N"), ("M", "pitch moment", "N.m")]},
}

#: Base-unit exponents of the units used (FMI 2.0, sec. 2.2.2).
_UNITS = {"m": {"m": 1}, "rad": {"rad": 1}, "m/s": {"m": 1, "s": -1}, "rad/s": {"rad": 1, "s": -1},
          "m/s2": {"m": 1, "s": -2}, "rad/s2": {"rad": 1, "s": -2}, "N": {"kg": 1, "m": 1, "s": -2},
          "N.m": {"kg": 1, "m": 2, "s": -2}}

#: The blocks of n variables of each part, in value-reference order, and their causality.
_BLOCKS = {
    "plant": [("eta", "output"), ("nu", "output"), ("tau", "input"), ("eta0", "parameter"), ("nu0", "parameter")],
    "controller": [("eta", "input"), ("nu", "input"), ("nu_d", "input"), ("nu_d_dot", "input"), ("tau", "output")],
    "closed-loop": [("eta", "output"), ("nu", "output"), ("nu_d", "output"), ("tau", "output"),
                    ("eta0", "parameter"), ("nu0", "parameter")],
}

_WHAT = {"eta": "{d} {s} (eta, NED frame)", "nu": "{d} {s} (nu, body frame)", "tau": "{d} {s} (tau, body frame)",
         "eta0": "initial {d} {s}", "nu0": "initial {d} {s}", "nu_d": "desired {d} {s}",
         "nu_d_dot": "derivative of the desired {d} {s}",
         "eta_d": "desired {d} {s} (eta_d: the reference model's pose at the last control tick)",
         "f": "thrust command of thruster {s} (the allocation's f_cmd)",
         "thrust": "thrust delivered by thruster {s} over the last RK4 step (after its lag, rate limit and bounds)",
         "eta_m": "measured {d} {s} (the sensors' eta at the last control tick: delayed, biased, noisy)",
         "nu_m": "measured {d} {s} (the sensors' nu at the last control tick: delayed, biased, noisy)"}

#: With a pose reference: the blocks of the controller and the closed loop (the guidance inside).
_POSE_BLOCKS = {
    "controller": [("eta", "input"), ("nu", "input"), ("tau", "output"), ("eta_d", "output"), ("nu_d", "output"),
                   ("nu_d_dot", "output")],
    "closed-loop": [("eta", "output"), ("nu", "output"), ("eta_d", "output"), ("nu_d", "output"),
                    ("tau", "output"), ("eta0", "parameter"), ("nu0", "parameter")],
}

#: With thrusters (k > 0): the blocks of k variables, and where they go in each part's table.
_THRUST_BLOCKS = {"plant": ("tau", [("f", "input"), ("thrust", "output")]),
                  "controller": ("tau", [("tau", "output"), ("f", "output")]),
                  "closed-loop": ("tau", [("tau", "output"), ("f", "output"), ("thrust", "output")])}


@dataclass(frozen=True)
class FmuVariable:
    """One scalar variable of an FMU.

    Attributes
    ----------
    name : str
        E.g. ``nu_3``.
    vr : int
        Value reference (0, 1, ... in the order of the table).
    block : str
        ``eta``, ``nu``, ``tau``, ``nu_d``, ``nu_d_dot``, ``eta_d``, ``eta0``, ``nu0``, ``f``,
        ``thrust``, ``eta_m``, ``nu_m`` or ``gain``.
    causality : str
        ``input``, ``output`` or ``parameter``.
    start : float or None
        Start value (inputs and parameters); None for outputs (initial ``calculated``).
    unit : str
        SI unit (``m``, ``rad``, ``m/s``, ``rad/s``, ``m/s2``, ``rad/s2``, ``N``, ``N.m``); empty
        for a gain (its unit depends on the axis).
    description : str
        What it is, e.g. ``heave velocity w (nu, body frame)``.
    """

    name: str
    vr: int
    block: str
    causality: str
    start: float | None
    unit: str
    description: str


@dataclass(frozen=True)
class Fmu:
    """A built FMU.

    Attributes
    ----------
    path : Path
        The ``.fmu`` file written.
    part : str
        ``plant``, ``controller`` or ``closed-loop``.
    model_identifier : str
        Name of the shared library and of the model.
    guid : str
        The GUID of modelDescription.xml.
    n : int
        Degrees of freedom.
    step : float
        The unit of the communication step (s): dt (plant), the control period (controller:
        the only step accepted; closed loop: steps are whole multiples of it).
    variables : tuple of FmuVariable
    """

    path: Path
    part: str
    model_identifier: str
    guid: str
    n: int
    step: float
    variables: tuple


def fmu_variables(part: str, n: int, eta0=None, nu0=None, gains=(), thrusters=(), sensors=False,
                  plane: str | None = None, pose: bool = False) -> list[FmuVariable]:
    """The variable table of ``part`` for ``n`` degrees of freedom.

    Parameters
    ----------
    part : {"plant", "controller", "closed-loop"}
    n : {6, 3}
        Degrees of freedom.
    eta0, nu0 : array_like, optional
        Start values of the parameters ``eta0_*`` and ``nu0_*`` (zero by default).
    gains : sequence of (name, values, description), optional
        The law's tunable gains (:attr:`quasivel.codegen.c_law.CLaw.gains`): parameters of the
        controller and the closed loop, after the other variables.
    thrusters : sequence of str, optional
        The names of the thrusters the scenario allocates to, in order (none: tau is the plant's
        input). With k of them the plant's inputs are ``f_1..f_k`` (the thrust commands, N) in
        place of tau, and it outputs the delivered thrust ``thrust_1..thrust_k``; the controller
        outputs the allocated commands ``f_*`` after tau; the closed loop both.
    sensors : bool, optional
        Whether the scenario has ``[sensors]``: the plant then also outputs their measurement
        ``eta_m_*``, ``nu_m_*`` at each control tick (after ``nu_*``).
    plane : {None, "horizontal", "vertical"}, optional
        The plane of a 3-DOF vehicle, which names the axes (the vertical plane: ``[x, z, theta]``,
        ``[u, w, q]``, ``[X, Z, M]``); None is the horizontal plane.
    pose : bool, optional
        Whether the reference is a pose reference: the controller then takes ``eta_*``, ``nu_*``
        alone and outputs ``eta_d_*``, ``nu_d_*``, ``nu_d_dot_*`` after tau (the guidance's); the
        closed loop outputs ``eta_d_*`` before ``nu_d_*``. The plant has no reference: unchanged.
    """
    starts = {"eta0": list(eta0) if eta0 is not None else [0.0] * n,
              "nu0": list(nu0) if nu0 is not None else [0.0] * n}
    blocks = list(_POSE_BLOCKS[part] if pose and part in _POSE_BLOCKS else _BLOCKS[_part(part)])
    if thrusters:
        at, instead = _THRUST_BLOCKS[part]
        i = [b for b, _ in blocks].index(at)
        blocks[i:i + 1] = instead
    if sensors and part == "plant":
        blocks[2:2] = [("eta_m", "output"), ("nu_m", "output")]
    out = []
    for block, causality in blocks:
        if block in ("f", "thrust"):
            for j, name in enumerate(thrusters):
                out.append(FmuVariable(name=f"{block}_{j + 1}", vr=len(out), block=block, causality=causality,
                                       start=0.0 if causality == "input" else None, unit="N",
                                       description=_WHAT[block].format(s=f"{j + 1} ({name})")))
            continue
        base = "tau" if block == "tau" else ("eta" if block.startswith("eta") else "nu")
        for i, (sym, what, unit) in enumerate(_AXES["vertical" if n == 3 and plane == "vertical" else n][base]):
            if block == "nu_d_dot":
                unit = unit + "2"
            start = None if causality == "output" else float(starts[block][i]) if block in starts else 0.0
            out.append(FmuVariable(name=f"{block}_{i + 1}", vr=len(out), block=block, causality=causality,
                                   start=start, unit=unit, description=_WHAT[block].format(d=what, s=sym)))
    if part != "plant":
        for name, values, what in gains:
            for i, value in enumerate(values):
                out.append(FmuVariable(name=f"{name}_{i + 1}", vr=len(out), block="gain", causality="parameter",
                                       start=float(value), unit="", description=what.format(i=i + 1)))
    return out


def _part(part: str) -> str:
    if part not in PARTS:
        raise ConfigError(f"unknown part {part!r}: choose one of {', '.join(PARTS)}", source="--part")
    return part


def model_identifier(scenario_name: str, part: str) -> str:
    """The model identifier (a C identifier and file name): ``qv_<scenario>_<part>``.

    Parameters
    ----------
    scenario_name : str
    part : str
    """
    raw = f"qv_{scenario_name}_{part}"
    return "".join(ch if (ch.isascii() and ch.isalnum()) or ch == "_" else "_" for ch in raw)


def _dependencies(part: str, n: int, variables: list[FmuVariable], plane: str | None = None) -> tuple[dict, dict]:
    """``{output name: [indices]}`` for ModelStructure/Outputs and for InitialUnknowns (1-based indices)."""
    index = {v.name: v.vr + 1 for v in variables}
    gains = [v.vr + 1 for v in variables if v.block == "gain"]
    outputs, initial = {}, {}
    pose = "eta_d_1" in index
    state0 = [index[f"{b}0_{k + 1}"] for b in ("eta", "nu") for k in range(n)] if part != "controller" else []
    for v in variables:
        if v.causality != "output":
            continue
        if part == "controller" and pose:  # the guidance's outer loop reads the whole measurement (eta, nu)
            deps = [index[f"eta_{i + 1}"] for i in range(n)]
            if v.block != "eta_d":  # eta_d: the reference model, started at the first measured pose
                deps += [index[f"nu_{i + 1}"] for i in range(n)]
            outputs[v.name] = sorted(deps)
            initial[v.name] = sorted(deps + (gains if v.block in ("tau", "f") else []))
            continue
        if part == "controller":  # direct feedthrough: tau and f depend on nu, nu_d, nu_d_dot and g(eta)'s angles
            eta = [4, 5] if n == 6 else ([3] if plane == "vertical" else [])  # phi, theta; theta
            deps = [index[f"eta_{i}"] for i in eta] + [index[f"{b}_{i + 1}"] for b in ("nu", "nu_d", "nu_d_dot")
                                                       for i in range(n)]
            outputs[v.name] = sorted(deps)
            initial[v.name] = sorted(deps + gains)
            continue
        outputs[v.name] = []  # no direct feedthrough (the plant) or no inputs (the closed loop)
        i = v.name.rsplit("_", 1)[1]
        if v.block in ("eta", "nu"):
            initial[v.name] = [index[f"{v.block}0_{i}"]]
        elif v.block in ("eta_m", "nu_m"):  # the first measurement: of the initial state (and its delay)
            initial[v.name] = sorted(index[f"{b}0_{k + 1}"] for b in ("eta", "nu") for k in range(n))
        elif v.block in ("tau", "f"):  # the closed loop's first force: the law at the initial state
            initial[v.name] = sorted(state0 + gains)
        elif v.block == "eta_d":  # the reference model starts at the first measured pose
            initial[v.name] = [index[f"eta0_{k + 1}"] for k in range(n)]
        elif v.block == "nu_d" and pose:  # the outer loop at the first measurement
            initial[v.name] = sorted(state0)
        else:
            initial[v.name] = []
    return outputs, initial


def _xml(part: str, scenario, ident: str, guid: str, n: int, variables, step: float, sources) -> str:
    from .._version import version

    outputs, initial = _dependencies(part, n, variables, getattr(scenario.plant, "plane", None))
    t_final = _t_final(scenario)
    stop = min(t_final, 1000 * step) if part == "controller" else t_final
    variable_step = "false" if part == "controller" else "true"
    desc = f"{part} of scenario {scenario.name} (quasivel): {scenario.description or scenario.name}"
    units = sorted({v.unit for v in variables if v.unit})
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             f'<fmiModelDescription fmiVersion="2.0" modelName={quoteattr(ident)} guid={quoteattr(guid)}',
             f'  description={quoteattr(desc)}',
             f'  generationTool={quoteattr("quasivel " + version())} variableNamingConvention="flat"'
             ' numberOfEventIndicators="0">',
             f'  <CoSimulation modelIdentifier={quoteattr(ident)} needsExecutionTool="false"'
             f' canHandleVariableCommunicationStepSize="{variable_step}" canInterpolateInputs="false"'
             ' maxOutputDerivativeOrder="0" canRunAsynchronuously="false"'
             ' canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="false"'
             ' canGetAndSetFMUstate="true" canSerializeFMUstate="true" providesDirectionalDerivative="false">',
             '    <SourceFiles>',
             *(f'      <File name={quoteattr(name)}/>' for name in sources if name.endswith(".c")),
             '    </SourceFiles>',
             '  </CoSimulation>',
             '  <UnitDefinitions>']
    for u in units:
        base = " ".join(f'{k}="{e}"' for k, e in _UNITS[u].items())
        lines.append(f'    <Unit name={quoteattr(u)}><BaseUnit {base}/></Unit>')
    lines += ['  </UnitDefinitions>',
              '  <LogCategories>',
              '    <Category name="logStatusError" description="errors: a refused step, a non-finite input, '
              'the pitch singularity"/>',
              '  </LogCategories>',
              f'  <DefaultExperiment startTime="0.0" stopTime="{stop!r}" stepSize="{step!r}"/>',
              '  <ModelVariables>']
    for v in variables:
        if v.causality == "output":
            attrs, real = 'variability="continuous" initial="calculated"', f'<Real unit="{v.unit}"/>'
        elif v.causality == "input":
            attrs, real = 'variability="continuous"', f'<Real unit="{v.unit}" start="{v.start!r}"/>'
        else:
            unit = f' unit="{v.unit}"' if v.unit else ""
            attrs, real = 'variability="fixed" initial="exact"', f'<Real{unit} start="{v.start!r}"/>'
        lines += [f'    <!-- index {v.vr + 1} -->',
                  f'    <ScalarVariable name="{v.name}" valueReference="{v.vr}" description={quoteattr(v.description)}'
                  f' causality="{v.causality}" {attrs}>',
                  f'      {real}',
                  '    </ScalarVariable>']
    lines += ['  </ModelVariables>', '  <ModelStructure>', '    <Outputs>']
    index = {v.name: v.vr + 1 for v in variables}
    dep = lambda d: " ".join(map(str, d))  # noqa: E731
    lines += [f'      <Unknown index="{index[k]}" dependencies="{dep(d)}"/>' for k, d in outputs.items()]
    lines += ['    </Outputs>', '    <InitialUnknowns>']
    lines += [f'      <Unknown index="{index[k]}" dependencies="{dep(d)}"/>' for k, d in initial.items()]
    lines += ['    </InitialUnknowns>', '  </ModelStructure>', '</fmiModelDescription>', '']
    return "\n".join(lines)


def _compiler() -> str:
    from .._cache import c_compiler

    cc = c_compiler()
    if not cc:
        raise QuasivelError("no C compiler found to build the FMU: install gcc (e.g. apt-get install gcc) or set CC")
    return cc


def _thrusters(scenario) -> tuple:
    """The names of the thrusters the scenario allocates to (none without ``[actuators] allocation``)."""
    act = scenario.options.get("actuators")
    if act is None or not getattr(act, "allocation", False):
        return ()
    return tuple(getattr(th, "name", f"T{j + 1}") for j, th in enumerate(getattr(scenario.plant, "thrusters", ())))


def _t_final(scenario) -> float:
    return float(scenario.options.get("t_final") or 60.0)


def _sources(scenario, part: str, controller: str | None):
    """The generated C files ``{name: text}`` of ``part``, dt, the control period, the law (None for the
    plant) and the ``#define`` lines of the features (thrusters, sensors, a pose reference)."""
    from ..guidance.references import PoseReference
    from .c_current import c_current
    from .c_guidance import c_guidance
    from .c_law import c_law, control_period
    from .c_plant import c_plant, plant_step
    from .c_reference import c_reference
    from .c_sensors import c_sensors
    from .c_thrusters import c_thrusters

    dt, period = plant_step(scenario), control_period(scenario)
    files, law = {}, None
    thrusters = _thrusters(scenario)
    env = scenario.options.get("environment")
    sensors = scenario.options.get("sensors") if part != "controller" else None
    pose = part != "plant" and isinstance(scenario.reference, PoseReference)
    defines = {"QV_NTHR": str(len(thrusters)), "QV_SENSORS": str(int(sensors is not None)),
               "QV_POSE": str(int(pose))}
    if part != "controller":
        plant = c_plant(scenario.plant, dt, current=env is not None,
                        attitude=scenario.options.get("attitude") or "euler")
        files.update({"qv_plant.h": plant.header, "qv_plant.c": plant.source})
        if env is not None:
            cur = c_current(env, _t_final(scenario))
            files.update({"qv_current.h": cur.header, "qv_current.c": cur.source})
        if thrusters:
            thr = c_thrusters(scenario.plant, scenario.options["actuators"], dt)
            files.update({"qv_thrusters.h": thr.header, "qv_thrusters.c": thr.source})
    if part != "plant":
        law = c_law(scenario, controller, tunable=True)
        files.update({"qv_law.h": law.header, "qv_law.c": law.source})
        if law.k != len(thrusters):
            raise ConfigError(f"the law allocates to {law.k} thrusters, the plant has {len(thrusters)}")
    if pose:  # the guidance of quasivel codegen, ticked by the FMU at the control ticks
        g = c_guidance(scenario)
        if abs(g.dt - dt) > 1e-12 * dt or g.hold != round(period / dt):
            raise ConfigError(f"the guidance steps {g.hold} x {g.dt:g} s per tick, the FMU's loop "
                              f"{round(period / dt)} x {dt:g} s: give the scenario a dt", key="dt")
        files.update({"qv_guidance.h": g.header, "qv_guidance.c": g.source})
    elif part == "closed-loop":
        ref = c_reference(scenario.reference)
        files.update({"qv_reference.h": ref.header, "qv_reference.c": ref.source})
    if sensors is not None:
        sen = c_sensors(sensors, int(scenario.plant.dof), dt, round(period / dt), _t_final(scenario))
        files.update({"qv_sensors.h": sen.header, "qv_sensors.c": sen.source})
    return files, dt, period, law, thrusters, defines


def parameter_rules(variables, law=None) -> list:
    """The rule of each variable (:mod:`quasivel.codegen.checks`), None where there is none (inputs, outputs).

    Parameters
    ----------
    variables : sequence of FmuVariable
    law : CLaw, optional
        The tunable law, whose ``gain_rules`` the gain parameters take.
    """
    from .checks import initial_state_rule

    gains = {} if law is None else {name: rule for (name, _, _), rule in zip(law.gains, law.gain_rules)}
    out = []
    for v in variables:
        if v.block == "gain":
            out.append(gains[v.name.rsplit("_", 1)[0]])
        else:
            out.append(initial_state_rule(v.block) if v.block in ("eta0", "nu0") else None)
    return out


#: Scenario options the FMUs reproduce, and those of the features :mod:`quasivel.features` checks
#: (a current, thrusters, sensors, quaternion attitude, current feed-forward); any other is refused.
_OPTIONS = {"t_final", "dt", "control_period", "log_every", "eta0", "nu0", "z0", "integrator", "environment",
            "actuators", "sensors", "attitude", "current_feedforward"}


def _check_features(scenario, part: str, controller: str | None = None) -> None:
    from .. import features

    features.check("fmu_" + part.replace("-", "_"), scenario, controller)
    extra = sorted(k for k, v in scenario.options.items() if k not in _OPTIONS and v not in (None, False, "euler"))
    if extra:
        raise ConfigError(f"the FMUs do not model {', '.join(extra)} (docs/fmu.md lists what they carry); "
                          "remove it from the scenario to export it",
                          source=scenario.source or f"scenario {scenario.name}", key=extra[0])


def build_fmu(scenario, part: str, out, controller: str | None = None) -> Fmu:
    """Generate, compile (linux64) and zip the FMI 2.0 co-simulation FMU of ``part`` into ``out``.

    Parameters
    ----------
    scenario : Scenario
        Its plant (with its dt), its controller (with its control period) and its reference;
        ``eta0`` and ``nu0`` give the parameters' start values.
    part : {"plant", "controller", "closed-loop"}
        Which unit (module docstring).
    out : str or Path
        The ``.fmu`` file to write (its folder is created).
    controller : str, optional
        Another controller of the scenario by name, as ``quasivel codegen --controller``.

    Returns
    -------
    Fmu

    Raises
    ------
    ConfigError
        An unknown part, an output path that does not end in ``.fmu`` or is a folder, a
        control period that is not a whole multiple of dt (closed loop), a feature the part does
        not carry (:func:`quasivel.features.check`: the current feed-forward), a start
        value a parameter's rule refuses, or gains the scenario loader would refuse.
    QuasivelError
        Not on 64-bit Linux, no C compiler, or compilation failed.
    """
    _part(part)
    out = Path(out)
    if out.suffix != ".fmu":
        raise ConfigError(f"the output must be a file ending in .fmu, got {str(out)!r}", source="--out")
    if out.is_dir():
        raise ConfigError(f"{out} is a folder: give a file name such as {out / 'plant.fmu'}", source="--out")
    if not (sys.platform.startswith("linux") and sys.maxsize > 2 ** 32):
        raise QuasivelError(f"FMUs are built for linux64 only; this is {sys.platform}")
    _check_features(scenario, part, controller)
    try:
        files, dt, period, law, thrusters, features = _sources(scenario, part, controller)
    except ConfigError as exc:  # name the scenario's file
        raise exc.located(scenario.source) from None
    gains = () if law is None else law.gains
    hold = round(period / dt)
    if hold < 1 or abs(hold * dt - period) > 1e-9 * period:
        raise ConfigError(f"the control period {period:g} s is not a whole multiple of dt = {dt:g} s",
                          source=scenario.source, key="control_period")
    n = int(scenario.plant.dof)
    variables = fmu_variables(part, n, scenario.options.get("eta0"), scenario.options.get("nu0"), gains, thrusters,
                              features["QV_SENSORS"] == "1", getattr(scenario.plant, "plane", None),
                              features["QV_POSE"] == "1")
    rules = parameter_rules(variables, law)
    for v, r in zip(variables, rules):  # the start values pass the rules fmi2SetReal applies
        why = None if r is None else r.refusal(v.start, v.name)
        if why is not None:
            key = v.block if v.block != "gain" else f"controller.{v.name.rsplit('_', 1)[0]}"
            raise ConfigError(f"parameter {why}", source=scenario.source, key=key)
    dissipation = None if law is None else law.dissipation
    ident = model_identifier(scenario.name, part)
    digest = hashlib.sha256(repr((part, ident, sorted(files.items()), variables)).encode()).hexdigest()
    guid = "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, "quasivel-fmu:" + digest)) + "}"
    step = {"plant": dt, "controller": period, "closed-loop": period}[part]
    first = {b: next(v.vr for v in variables if v.block == b) for b in {v.block for v in variables}}
    rule = {"plant": '"a whole multiple of the plant\'s RK4 step dt"', "controller": '"the control period QV_PERIOD"',
            "closed-loop": '"a whole multiple of the control period QV_PERIOD"'}[part]
    defines = {f"QV_VR_{b.upper()}": str(vr) for b, vr in sorted(first.items())}
    defines.update(features)
    defines.update({"QV_UNIT": "QVP_DT" if part == "plant" else "QV_PERIOD", "QV_STEP_RULE": rule,
                    "QV_HOLD": str(hold), "QV_NGAINS": str(sum(v.block == "gain" for v in variables))})
    if dissipation is not None:
        defines["QV_VR_K_D"] = str(next(v.vr for v in variables if v.name == "k_D_1"))
    files["qv_fmu_config.h"] = fmi2_config(part, n, guid, variables, defines, rules, dissipation)
    files["qv_fmu.c"] = fmi2_wrapper()
    xml = _xml(part, scenario, ident, guid, n, variables, step, files)
    with tempfile.TemporaryDirectory(prefix="quasivel-fmu-") as tmp:
        src = Path(tmp) / "sources"
        src.mkdir()
        for name, text in files.items():
            (src / name).write_text(text)
        lib = Path(tmp) / f"{ident}.so"
        cmd = [_compiler(), "-std=c99", "-O2", "-Wall", "-Wextra", "-fPIC", "-shared", "-fvisibility=hidden",
               *sorted(str(src / f) for f in files if f.endswith(".c")), "-o", str(lib), "-lm"]
        try:
            res = subprocess.run(cmd, capture_output=True, text=True)
        except OSError as exc:
            raise QuasivelError(f"cannot run the C compiler {cmd[0]}: {exc.strerror or exc}") from None
        if res.returncode != 0:
            first_error = next((ln for ln in res.stderr.splitlines() if "error" in ln), res.stderr.strip()[:200])
            raise QuasivelError(f"compiling the {part} FMU failed: {first_error}")
        out.parent.mkdir(parents=True, exist_ok=True)
        part_file = out.with_name(out.name + ".part")
        with zipfile.ZipFile(part_file, "w", zipfile.ZIP_DEFLATED) as zf:
            zf.writestr("modelDescription.xml", xml)
            zf.write(lib, f"binaries/linux64/{ident}.so")
            for name in sorted(files):
                zf.writestr(f"sources/{name}", files[name])
        os.replace(part_file, out)
    return Fmu(path=out, part=part, model_identifier=ident, guid=guid, n=n, step=step, variables=tuple(variables))

