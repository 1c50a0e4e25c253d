"""The tables of a scenario file that take the paper's loop to a real vehicle (issue 8).

``[environment]`` (a current, Fossen 2011 eq. 10.1), ``[actuators]`` (thrust allocation),
``[sensors]`` (noise, bias and delay of the measurement), ``[controller] integrator`` /
``current_feedforward`` and ``[simulation] attitude`` become keywords of
:func:`quasivel.sim.simulate.simulate_closed_loop`, stored in ``Scenario.options``:

=========================  ===============================================  ==========================
table / key                option                                           value
=========================  ===============================================  ==========================
``[environment]``          ``environment``                                  :class:`~quasivel.model.environment.Current`
``[actuators]``            ``actuators``                                    :class:`~quasivel.model.thrusters.Actuators`
``[sensors]``              ``sensors``                                      :class:`~quasivel.model.sensors.Sensors`
``[controller]``           ``integrator``, ``current_feedforward``          ``"continuous"``/``"discrete"``, bool
``[simulation]``           ``attitude``                                     ``"euler"``/``"quaternion"``
=========================  ===============================================  ==========================

An option is set only when its table (or key) is in the file, so a scenario without
them runs exactly as before. The keys, units and defaults: ``docs/scenarios.md``.
The dissipativity condition of Theorem 1 on the reference's velocity range is checked by
:func:`check_dissipativity`.
"""

from __future__ import annotations

import math
from typing import Any, Literal

import numpy as np

from .. import _config
from ..errors import ConfigError

__all__ = ["table_options", "check_dissipativity", "reference_box", "reference_values", "INTEGRATORS", "ATTITUDES"]

Number = float
Vec = list[Number]

#: Values of ``[controller] integrator``: z in the RK4 state (the paper's (14)), or owned by a sampled controller.
INTEGRATORS = ("continuous", "discrete")
#: Values of ``[simulation] attitude``.
ATTITUDES = ("euler", "quaternion")


class _GaussMarkovFile(_config.Closed):
    mu: Number = 0.0
    sigma: Number = 0.0
    mu_direction: Number = 0.0
    sigma_direction: Number = 0.0
    period: Number = 1.0
    speed_min: Number = 0.0
    speed_max: Number | None = None  # None: no upper limit


class _EnvironmentFile(_config.Closed):
    current: Vec | None = None
    gauss_markov: _GaussMarkovFile | None = None
    seed: int = 0


class _ActuatorsFile(_config.Closed):
    allocation: bool = True
    method: Literal["qp", "pinv"] = "qp"
    weights: Vec | None = None


class _SensorsFile(_config.Closed):
    noise_eta: Number | Vec | None = None
    noise_nu: Number | Vec | None = None
    bias_eta: Number | Vec | None = None
    bias_nu: Number | Vec | None = None
    delay: Number = 0.0
    seed: int = 0


class _SimulationFile(_config.Closed):
    attitude: Literal["euler", "quaternion"] = "euler"


#: The tables by top-level key (their pydantic models; tests/test_scenarios_real.py checks docs/scenarios.md lists them).
TABLES = {"environment": _EnvironmentFile, "actuators": _ActuatorsFile, "sensors": _SensorsFile,
          "simulation": _SimulationFile}


def _relocated(exc: ConfigError, source, prefix: str) -> ConfigError:
    """An error of a model constructor (its key relative to the table) at the file's dotted key."""
    key = exc.key if exc.key and exc.key.startswith(f"{prefix}.") else (f"{prefix}.{exc.key}" if exc.key else prefix)
    return ConfigError(exc.problem, source=exc.source or source, key=key)


def _environment(raw: dict, plant, source):
    from ..model.environment import Current

    try:
        return Current.from_config(raw, plant.dof, getattr(plant, "plane", None), source)
    except ConfigError as exc:
        raise _relocated(exc, source, "environment") from None


def _actuators(spec: _ActuatorsFile, plant, source):
    k = len(getattr(plant, "thrusters", ()) or ())
    if spec.allocation and k == 0:
        raise ConfigError(f"vehicle '{plant.name}' has no [[thrusters]]", source=source, key="actuators.allocation")
    if spec.weights is not None and len(spec.weights) != k:
        raise ConfigError(f"must have {k} entries, one per thruster of '{plant.name}', got {len(spec.weights)}",
                          source=source, key="actuators.weights")
    from ..model.thrusters import Actuators

    try:
        return Actuators(allocation=spec.allocation, method=spec.method,
                         weights=None if spec.weights is None else np.array(spec.weights, dtype=float))
    except ConfigError as exc:
        raise _relocated(exc, source, "actuators") from None


def _sensors(raw: dict, plant, dt: float, source):
    from ..model.sensors import Sensors, delay_steps

    try:
        sensors = Sensors.from_config(raw, plant.dof, source)
    except ConfigError as exc:
        raise _relocated(exc, source, "sensors") from None
    if math.isfinite(dt) and dt > 0:  # (a bad dt is reported at its own key)
        delay_steps(sensors, dt, source)  # the delay on the dt grid, the kernel's rule
    return sensors


def table_options(spec, data: dict[str, Any], plant, dt: float, source: str | None) -> dict[str, Any]:
    """The simulate_closed_loop keywords of a scenario file's issue-8 tables (only those it has).

    Parameters
    ----------
    spec : pydantic model
        The validated scenario file (its tables ``environment``, ``actuators``, ``sensors``,
        ``simulation`` and ``controller.integrator``, ``controller.current_feedforward``).
    data : dict
        The parsed scenario file, as read (the raw ``[environment]`` and ``[sensors]`` tables).
    plant : Vehicle
        The simulated plant (its DOF, plane and thrusters).
    dt : float
        The RK4 step (s): a sensor delay must be a multiple of it.
    source : str or None
        The file, named in the errors.

    Returns
    -------
    dict
        Some of ``environment``, ``actuators``, ``sensors``, ``integrator``,
        ``current_feedforward``, ``attitude``.

    Raises
    ------
    ConfigError
        Naming the file, the key and the problem.
    """
    options: dict[str, Any] = {}
    env, act, sens, sim = spec.environment, spec.actuators, spec.sensors, spec.simulation
    controller_table = spec.controller
    # the keys that depend on one another first, then the objects of each table
    integrator = controller_table.integrator
    if sens is not None:
        if integrator == "continuous":
            raise ConfigError("\"continuous\" cannot be used with the [sensors] table (key 'sensors'): a "
                              "sampled measurement needs integrator = \"discrete\" (or no integrator key)",
                              source=source, key="controller.integrator")
        integrator = "discrete"
    if controller_table.current_feedforward and env is None:
        raise ConfigError("true needs a current: the scenario has no [environment] table", source=source,
                          key="controller.current_feedforward")
    if env is not None:
        options["environment"] = _environment(data["environment"], plant, source)
    if act is not None:
        options["actuators"] = _actuators(act, plant, source)
    if sens is not None:
        options["sensors"] = _sensors(data["sensors"], plant, dt, source)
    if integrator is not None:
        options["integrator"] = integrator
    if controller_table.current_feedforward is not None:
        options["current_feedforward"] = controller_table.current_feedforward
    if sim is not None:
        if sim.attitude == "quaternion" and plant.dof != 6:
            raise ConfigError(f"\"quaternion\" is for 6-DOF vehicles; '{plant.name}' has {plant.dof} DOF "
                              "(its one attitude angle has no singularity)", source=source, key="simulation.attitude")
        options["attitude"] = sim.attitude
    return options


# ----------------------------------------------------------------------------- Theorem 1 on the reference's range
def reference_box(reference, t_final: float, samples: int = 2001) -> tuple[np.ndarray, np.ndarray]:
    """The box ``[min_t |nu_d_i(t)|, max_t |nu_d_i(t)|]`` per axis over ``[0, t_final]``.

    Parameters
    ----------
    reference : VelocityReference
        nu_d(t).
    t_final : float
        Horizon (s).
    samples : int
        Times sampled, evenly spaced, ends included (the breakpoints of a
        piecewise-linear reference are added).
    """
    t = np.linspace(0.0, float(t_final), int(samples))
    times = getattr(reference, "times", None)
    if isinstance(times, np.ndarray):
        t = np.union1d(t, times[(times >= 0) & (times <= t_final)])
    a = np.abs(reference_values(reference, t))
    return a.min(axis=0), a.max(axis=0)


def reference_values(reference, t) -> np.ndarray:
    """``nu_d(t)`` from the reference's NumPy form, for the checks before a run: no compiled kernel.

    A :class:`~quasivel.sim.references.VelocityReference` is evaluated by its ``evaluate_numpy``
    (its compiled ``__call__`` would compile the kernel's reference table first, 2 s); a pose
    reference's ``__call__`` is NumPy already.

    Parameters
    ----------
    reference : VelocityReference or PoseReference
        nu_d(t).
    t : array_like
        Times (s).
    """
    evaluate = getattr(reference, "evaluate_numpy", None)
    return np.asarray(evaluate(t)[0] if evaluate is not None else reference(t), dtype=float)


def check_dissipativity(controller, reference, t_final: float, source: str | None) -> None:
    """Refuse a pairing for which ``sym(Upsilon^T D(nu) Upsilon + k_D) > 0`` fails on the reference's range.

    Theorem 1 of Herman & Adamski (2017) needs the dissipation of the closed loop (13)
    positive; with a damping that is not dissipative everywhere (e.g. CyberShip II as
    published, Skjetne et al. 2004) it is checked only where the run goes, on the box of
    :func:`reference_box`. GVC and Slotine-Li controllers only; other laws pass.

    Parameters
    ----------
    controller : LawController
        Its model (damping D(nu), Upsilon of (3); Upsilon = I for Slotine-Li (38)) and ``k_D``: the
        scenario's ``vehicle`` (or ``[controller] model``) with its gains.
    reference : VelocityReference
        nu_d(t), whose range is checked.
    t_final : float
        Horizon (s).
    source : str or None
        The file, named in the error.

    Raises
    ------
    ConfigError
        Naming the smallest eigenvalue and the velocity where it is found (key ``controller.k_D``).
    """
    from ..control import GVCController, SlotineLiController

    if not isinstance(controller, (GVCController, SlotineLiController)):
        return
    from ..model.dissipativity import dissipativity_margin

    model = controller.model
    Upsilon = model.Upsilon if isinstance(controller, GVCController) else np.eye(model.dof)  # (38): Upsilon = I
    low, high = reference_box(reference, t_final)
    value, nu = dissipativity_margin(model, Upsilon, np.asarray(controller.k_D, dtype=float),
                                     np.column_stack([low, high]))
    if not value > 0:
        labels = model.labels
        at = ", ".join(f"|{labels[i]}| = {abs(float(x)):.3g}" for i, x in enumerate(nu))
        raise ConfigError(f"Theorem 1 needs Upsilon^T D(nu) Upsilon + k_D > 0 where the reference goes, but its "
                          f"smallest eigenvalue is {value:.4g} at {at}: raise k_D or narrow the reference",
                          source=source, key="controller.k_D")
