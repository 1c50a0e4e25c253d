"""Which feature of a scenario each path of quasivel carries: the capability declarations.

One table, :data:`CARRIED`, says for each path (a single run, the batch engines, the studies on
them, the real-time law, the generated C, the FMUs, python-control) which features it computes as
the single run does; :data:`NOT_APPLICABLE` names what belongs to the plant and so has no meaning
on a path that is the law alone (a current, the sensors' noise: the vehicle's own sensors give the
law its input there). Every path calls :func:`check` with the scenario it is given: a feature that
is active (:func:`active`) and neither carried nor inapplicable is refused in one line naming the
feature and the path, before anything is compiled or run. ``docs/features.md`` is
:func:`matrix_markdown` (``quasivel features``); ``tests/test_features.py`` holds both directions: a
"yes" is run on its path and compared with the single run, a "no" is refused.

This module is a leaf: it reads a scenario's attributes (duck-typed) and imports only
:mod:`quasivel.errors`.
"""

from __future__ import annotations

from .errors import ConfigError

__all__ = ["FEATURES", "PATHS", "CARRIED", "NOT_APPLICABLE", "LAWS", "active", "check", "carries", "cell",
           "matrix_markdown"]

#: Feature -> (label used in messages and the table, the scenario key that sets it).
FEATURES: dict[str, tuple[str, str]] = {
    "current": ("a current", "environment"),
    "current_feedforward": ("current feed-forward", "controller.current_feedforward"),
    "thrusters": ("thrusters and allocation", "actuators"),
    "thruster_dynamics": ("thruster dynamics (lag, rate limit)", "thrusters"),
    "sensor_noise": ("sensor noise", "sensors.noise_eta"),
    "sensor_bias": ("sensor bias", "sensors.bias_eta"),
    "sensor_rate": ("a sampled controller (the sensors' rate, control_period > dt)", "control_period"),
    "sensor_delay": ("sensor delay", "sensors.delay"),
    "discrete_integrator": ("the discrete integrator", "controller.integrator"),
    "quaternion": ("quaternion attitude", "simulation.attitude"),
    "horizontal_plane": ("the horizontal plane (3 DOF)", "vehicle"),
    "vertical_plane": ("the vertical plane (3 DOF)", "plane"),
    "beta": ("the robust term of (37) (beta)", "controller.beta"),
    "saturation": ("saturation (tau_max)", "controller.saturate"),
    "damping_terms": ("extra damping terms", "damping_terms"),
    "pose_reference": ("a pose reference (guidance)", "reference.type"),
    "law_gvc": ("the law gvc (28)", "controller.type"),
    "law_slotine_li": ("the law slotine_li (Upsilon = I)", "controller.type"),
    "law_pid": ("the law pid", "controller.type"),
    "law_smc": ("the law smc", "controller.type"),
    "law_computed_torque": ("the law computed_torque", "controller.type"),
}

#: Path -> its label (what a user calls it).
PATHS: dict[str, str] = {
    "run": "a single run (quasivel run, qv.simulate)",
    "batch_scalar": "the scalar batch engine (simulate_batch engine='scalar')",
    "batch_vectorized": "the vectorized batch engine (simulate_batch engine='soa')",
    "sweep": "quasivel sweep",
    "tune": "quasivel tune",
    "certificate": "the robustness certificate (quasivel certificate)",
    "realtime": "RealTimeLaw",  # with a pose reference, PoseLaw (the law behind the guidance cascade)
    "c_code": "quasivel codegen (the C law)",
    "fmu_plant": "the plant FMU",
    "fmu_controller": "the controller FMU",
    "fmu_closed_loop": "the closed-loop FMU",
    "python_control": "python-control (quasivel.interop.control)",
}

#: The laws by feature name.
LAWS = {"law_gvc": "gvc", "law_slotine_li": "slotine_li", "law_pid": "pid", "law_smc": "smc",
        "law_computed_torque": "computed_torque"}

_ALL = frozenset(FEATURES)
_OTHER_LAWS = frozenset({"law_pid", "law_smc", "law_computed_torque"})
#: What belongs to the plant: on a path that is the law alone, the vehicle gives it.
_PLANT_SIDE = frozenset({"current", "thruster_dynamics", "sensor_noise", "sensor_bias", "sensor_delay"})
_BATCH = _ALL
#: The vectorized kernel: the law (28) (gvc, slotine_li) with (37), E6/H3/V3, and a current, thrusters and
#: sensors in 6 DOF (:func:`quasivel.engine._kernel_soa.soa_supported` is the kernel's own statement of it).
_VECTORIZED = frozenset({"current", "thrusters", "thruster_dynamics", "sensor_noise", "sensor_bias",
                         "sensor_rate", "sensor_delay", "discrete_integrator", "horizontal_plane",
                         "vertical_plane", "beta", "saturation", "law_gvc", "law_slotine_li"})
_LAW = frozenset({"sensor_rate", "discrete_integrator", "quaternion", "horizontal_plane", "beta", "saturation",
                  *LAWS})
#: The FMUs: the law of the C code; a pose reference through the C guidance in the controller and the closed
#: loop; on the plant FMU, as the laws' features, it is carried by the plant co-simulated with the controller.
_FMU = frozenset({"sensor_rate", "discrete_integrator", "horizontal_plane", "beta", "saturation", "pose_reference",
                  *LAWS})
_FMU_CONTROLLER = _FMU | {"thrusters", "vertical_plane", "damping_terms", "quaternion"}
_FMU_PLANT = _FMU | {"current", "thrusters", "thruster_dynamics", "sensor_noise", "sensor_bias", "sensor_delay",
                     "vertical_plane", "damping_terms", "quaternion"}
_FMU_CLOSED_LOOP = _FMU_PLANT

#: Path -> the features it computes as the single run does.
CARRIED: dict[str, frozenset[str]] = {
    "run": _ALL,
    "batch_scalar": _BATCH,
    "batch_vectorized": _VECTORIZED,
    "sweep": _BATCH,
    "tune": _BATCH,
    "certificate": _BATCH - _OTHER_LAWS,
    "realtime": _LAW | {"thrusters", "vertical_plane", "damping_terms", "pose_reference"},
    "c_code": _LAW | {"thrusters", "vertical_plane", "damping_terms", "pose_reference"},
    "fmu_plant": _FMU_PLANT,
    "fmu_controller": _FMU_CONTROLLER,
    "fmu_closed_loop": _FMU_CLOSED_LOOP,
    "python_control": frozenset({"horizontal_plane", "vertical_plane", "beta", "saturation", "damping_terms",
                                 "law_gvc", "law_slotine_li", "law_smc", "law_computed_torque"}),
}

#: Path -> the features that have no meaning on it: the plant's, on a path that is the law alone; on
#: the certificate, the laws other than (28), whose robust term it certifies.
NOT_APPLICABLE: dict[str, frozenset[str]] = {
    **{p: frozenset() for p in PATHS},
    "realtime": _PLANT_SIDE,
    "c_code": _PLANT_SIDE,
    "fmu_controller": _PLANT_SIDE,
    "certificate": _OTHER_LAWS,
}


def carries(path: str, feature: str) -> bool:
    """Whether ``path`` computes ``feature`` as the single run does.

    Parameters
    ----------
    path, feature : str
        Keys of :data:`PATHS` and :data:`FEATURES`.
    """
    return feature in CARRIED[path]


def cell(path: str, feature: str) -> str:
    """The matrix's entry: ``"yes"``, ``"no"`` or ``"n/a"``.

    Parameters
    ----------
    path, feature : str
        Keys of :data:`PATHS` and :data:`FEATURES`.
    """
    if feature in CARRIED[path]:
        return "yes"
    return "n/a" if feature in NOT_APPLICABLE[path] else "no"


def _nonzero(v) -> bool:
    try:
        return any(float(x) != 0.0 for x in (v if hasattr(v, "__len__") else [v]))
    except TypeError:
        return v is not None


def active(scenario, controller=None) -> tuple[str, ...]:
    """The features ``scenario`` (with ``controller``, default its own) uses, in :data:`FEATURES` order.

    Parameters
    ----------
    scenario : Scenario
        A loaded scenario (:func:`quasivel.load_scenario`).
    controller : Controller or str, optional
        The controller of the run (a name is resolved by ``scenario.controller_for``).
    """
    opts = scenario.options
    ctrl = scenario.controller if controller is None else (
        scenario.controller_for(controller) if isinstance(controller, str) else controller)
    plant = scenario.plant
    on = set()
    env = opts.get("environment")
    if env is not None:
        on.add("current")
    if opts.get("current_feedforward"):
        on.add("current_feedforward")
    act = opts.get("actuators")
    if act is not None and getattr(act, "allocation", False) and getattr(plant, "thrusters", ()):
        on.add("thrusters")
        if any(t.time_constant > 0 or t.rate_limit != float("inf") for t in plant.thrusters):
            on.add("thruster_dynamics")
    sens = opts.get("sensors")
    if sens is not None:
        if _nonzero(getattr(sens, "noise_eta", 0.0)) or _nonzero(getattr(sens, "noise_nu", 0.0)):
            on.add("sensor_noise")
        if _nonzero(getattr(sens, "bias_eta", 0.0)) or _nonzero(getattr(sens, "bias_nu", 0.0)):
            on.add("sensor_bias")
        if getattr(sens, "delay", 0.0) > 0:
            on.add("sensor_delay")
    period, dt = opts.get("control_period"), opts.get("dt")
    if period is not None and dt is not None and period > dt * (1 + 1e-9):
        on.add("sensor_rate")
    if opts.get("integrator") == "discrete" or sens is not None:
        on.add("discrete_integrator")
    if opts.get("attitude") == "quaternion":
        on.add("quaternion")
    if plant.dof == 3:
        on.add("vertical_plane" if getattr(plant, "plane", None) == "vertical" else "horizontal_plane")
    if getattr(ctrl, "beta", None) is not None and _nonzero(ctrl.beta):
        on.add("beta")
    if getattr(ctrl, "saturate", False):
        on.add("saturation")
    if any(len(getattr(v, "damping_terms", ())) for v in (plant, getattr(ctrl, "model", None))):
        on.add("damping_terms")
    if type(scenario.reference).__name__ == "PoseReference":
        on.add("pose_reference")
    name = getattr(ctrl, "name", None)
    for f, law in LAWS.items():
        if name == law:
            on.add(f)
    return tuple(f for f in FEATURES if f in on)


def check(path: str, scenario, controller=None, *, only: frozenset[str] | None = None) -> None:
    """Refuse, in one line naming the feature and the path, what ``path`` does not carry.

    Parameters
    ----------
    path : str
        A key of :data:`PATHS`.
    scenario : Scenario
        The scenario given to the path.
    controller : Controller or str, optional
        The controller of the run (default the scenario's own).
    only : frozenset of str, optional
        Check only these features (a path that refuses others with a message of its own).

    Raises
    ------
    ConfigError
        Naming the features the path does not carry, the first one's scenario key and docs/features.md.
    """
    missing = [f for f in active(scenario, controller) if (only is None or f in only) and cell(path, f) == "no"]
    if missing:
        labels = [FEATURES[f][0] for f in missing]
        what = labels[0] if len(labels) == 1 else ", ".join(labels[:-1]) + " and " + labels[-1]
        raise ConfigError(f"{PATHS[path]} does not carry {what} yet (docs/features.md lists what each path "
                          "carries)", source=getattr(scenario, "source", None) or f"scenario {scenario.name}",
                          key=FEATURES[missing[0]][1])


def matrix_markdown() -> str:
    """``docs/features.md``'s table: one row per feature, one column per path."""
    short = {"run": "run", "batch_scalar": "batch (scalar)", "batch_vectorized": "batch (vectorized)",
             "sweep": "sweep", "tune": "tune", "certificate": "certificate", "realtime": "RealTimeLaw",
             "c_code": "C code", "fmu_plant": "plant FMU", "fmu_controller": "controller FMU",
             "fmu_closed_loop": "closed-loop FMU", "python_control": "python-control"}
    lines = ["| feature | " + " | ".join(short[p] for p in PATHS) + " |",
             "|---|" + "---|" * len(PATHS)]
    for f, (label, _key) in FEATURES.items():
        lines.append(f"| {label} | " + " | ".join(cell(p, f) for p in PATHS) + " |")
    return "\n".join(lines) + "\n"
