"""Gain tuning: differential evolution over a controller's gains for a tracking cost.

:func:`tune` searches the diagonal gains of a law of :data:`quasivel.CONTROLLERS`
(for the GVC law (13) of Herman & Adamski (2017): ``k_D``, ``k_I``, ``Lambda``)
with :func:`scipy.optimize.differential_evolution`. Every generation of the
population is one :func:`~quasivel.sim.batch.simulate_batch` call of
``candidates x plants`` closed loops. The command line ``quasivel tune`` and
the writer of the tuned scenario file, :func:`quasivel.studies.tune_cli.write_tuned_scenario`,
are in :mod:`quasivel.studies.tune_cli`, the search space (axis groups, factors) in
:mod:`quasivel.studies.tune_space`; the method is described in docs/tuning.md.

Parametrization
    Gain ``g`` on axis ``i`` is ``g0_i * 10**x[g, G(i)]``: the starting gain
    (the scenario's, see :func:`parametrization`) times one log10 factor per
    (gain, axis group). The default groups are ``uvw,pqr`` (6 DOF) and ``uv,r``
    (3 DOF), i.e. 6 factors for three gains; the factors are bounded to
    ``[1/span, span]`` (default 1/10 to 10). ``x = 0``, the starting gains, is in
    the initial population (``x0``), so the tuned cost is never above the
    starting one.

Cost of one run (dimensionless)
    ``J = mean_i ISE_i / (T s_i^2) + SATURATION_WEIGHT * mean_i sat_i``:
    the mean square velocity error of each axis relative to the mean square
    desired speed ``s^2`` of its unit group (linear or angular, see
    :func:`reference_scales`), plus the mean fraction of time an axis is clipped
    at the actuator limits (only with limits, i.e. ``saturate = true`` or
    ``tau_max`` in the scenario). A run that diverges or reaches the Euler-angle
    singularity costs :data:`DIVERGED_COST`. A candidate's cost is the mean (or a
    quantile) of ``J`` over the plants.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from .. import features
from .. import _config
from ..sim.batch import simulate_batch
from ..control import gain_names
from ..errors import ConfigError, GainError
from ..sim.scenarios import Scenario, scenario_from_dict
from .tune_space import (DEFAULT_GROUPS, DIGITS, Parametrization, law_class, parametrization, parse_groups,
                         round_significant)
from ..model.vehicle import Vehicle

__all__ = [
    "DEFAULT_GROUPS",
    "DIGITS",
    "DIVERGED_COST",
    "SATURATION_WEIGHT",
    "SPREAD",
    "Parametrization",
    "TuneResult",
    "evaluate",
    "gain_names",
    "parametrization",
    "parse_groups",
    "perturbed_plants",
    "reference_scales",
    "tracking_cost",
    "tune",
    "tuning_plants",
]

#: Cost of a run that diverged or hit the Euler-angle singularity, or of gains the law rejects.
DIVERGED_COST = 1e6
#: Weight of the mean fraction of time saturated (0..1) in the cost of a run.
SATURATION_WEIGHT = 1.0
#: Half-width of the default plant perturbation of robust mode: factors uniform in 1 +- SPREAD.
SPREAD = 0.2
#: Axes sharing a unit (m/s or rad/s), for the normalisation of the cost.
_UNIT_GROUPS = {6: ((0, 1, 2), (3, 4, 5)), 3: ((0, 1), (2,))}


# ----------------------------------------------------------------------------- the plants
def perturbed_plants(nominal: Vehicle, n: int, rng: np.random.Generator, spread: float = SPREAD) -> list[Vehicle]:
    """``n`` plants around ``nominal``, the default sampler of robust mode.

    Each plant draws three independent factors, uniform in ``1 +- spread``:
    the rigid body (m, I_g, W and B together, so the trim is kept, as in
    Case 2 of the paper), the added mass M_A, and the damping (D_lin and D_quad
    together). Any function ``f(nominal, n, rng)`` returning n vehicles can
    replace it (``sampler=`` of :func:`tune`), e.g. one drawing from a
    :class:`quasivel.model.uncertainty.UncertaintySpec`.

    Parameters
    ----------
    nominal : Vehicle
        The plant around which the parameters vary.
    n : int
        Number of plants.
    rng : numpy.random.Generator
        Consumed as one ``uniform`` draw of shape (n, 3).
    spread : float
        Relative half-width of the factors (default :data:`SPREAD`, 20 %).
    """
    f = rng.uniform(1.0 - spread, 1.0 + spread, size=(int(n), 3))
    return [nominal.scaled(mass=a, inertia=a, weight=a, buoyancy=a, added_mass=b, linear_damping=c,
                           quadratic_damping=c) for a, b, c in f]


def tuning_plants(scenario: Scenario, robust: int = 0, seed: int = 0,
                  sampler: Callable | None = None) -> list[Vehicle]:
    """The plants every candidate is evaluated on.

    Parameters
    ----------
    scenario : Scenario
        Its plant is the nominal one.
    robust : int
        0: the scenario's plant alone; N > 0: ``sampler(plant, N, rng)``.
    seed : int
        ``rng = numpy.random.default_rng([seed, 1])``.
    sampler : callable, optional
        Default :func:`perturbed_plants`.
    """
    if robust == 0:
        return [scenario.plant]
    sampler = perturbed_plants if sampler is None else sampler
    plants = list(sampler(scenario.plant, robust, np.random.default_rng([seed, 1])))
    if len(plants) != robust or not all(isinstance(p, Vehicle) and p.dof == scenario.plant.dof for p in plants):
        raise ConfigError(f"the plant sampler must return {robust} vehicles of {scenario.plant.dof} DOF")
    return plants


# ----------------------------------------------------------------------------- the cost
def _trapz(y, t):
    return np.trapezoid(y, t) if hasattr(np, "trapezoid") else np.trapz(y, t)


def reference_scales(reference, t_final: float) -> np.ndarray:
    """Per-axis speed scale ``s_i`` of the cost, shape (n,) (m/s, rad/s).

    The RMS over ``[0, t_final]`` of the norm of the desired velocity of the
    axis' unit group: linear (u, v, w) or angular (p, q, r), on 2001 points. A
    group whose desired velocity is zero throughout gets 1 (m/s or rad/s).

    Parameters
    ----------
    reference : VelocityReference
        The desired velocity nu_d(t).
    t_final : float
        Horizon (s).
    """
    n = reference.dof
    t = np.linspace(0.0, float(t_final), 2001)
    nu_d = np.asarray(reference(t))
    s = np.ones(n)
    for axes in _UNIT_GROUPS[n]:
        ms = _trapz(np.sum(nu_d[:, list(axes)] ** 2, axis=1), t) / float(t_final)
        if ms > 0:
            s[list(axes)] = math.sqrt(ms)
    return s


def tracking_cost(batch, scales, n_plants: int = 1, quantile: float | None = None,
                  position_scale: float | None = None) -> np.ndarray:
    """Cost of each candidate of a batch of ``candidates x n_plants`` runs, shape (S,).

    Per run ``J = mean_i ISE_i / (T s_i^2) + SATURATION_WEIGHT * mean_i saturated_fraction_i``,
    :data:`DIVERGED_COST` if the run did not finish; per candidate the mean of J
    over its plants, or its ``quantile``. With a pose reference (the batch reports
    ``final_position_error``) and ``position_scale`` p, the pose error at the end adds
    ``mean_i (e_i / p)^2`` (p: the reference's tolerance, m on the positions and rad on the angles).

    Parameters
    ----------
    batch : BatchResult
        Runs in candidate-major order: run ``s * n_plants + p`` is candidate s on plant p.
    scales : array_like, shape (n,)
        The ``s_i`` of :func:`reference_scales` (m/s, rad/s).
    n_plants : int
        Plants per candidate.
    quantile : float, optional
        In (0, 1]; None for the mean.
    position_scale : float, optional
        The scale p of the pose error term (None: no such term).
    """
    T = float(batch.metadata["t_final"])
    rel = batch.metrics["ise"] / (T * np.asarray(scales, dtype=float) ** 2)
    J = np.mean(rel, axis=1) + SATURATION_WEIGHT * np.mean(batch.metrics["saturated_fraction"], axis=1)
    if position_scale is not None and "final_position_error" in batch.metrics:
        J = J + np.mean((batch.metrics["final_position_error"] / float(position_scale)) ** 2, axis=1)
    J = np.where((batch.status == "ok") & np.isfinite(J), J, DIVERGED_COST).reshape(-1, n_plants)
    return J.mean(axis=1) if quantile is None else np.quantile(J, quantile, axis=1)


@dataclass(frozen=True, eq=False)
class _Problem:
    """Everything a cost evaluation needs; ``costs`` is one simulate_batch call."""

    scenario: Scenario
    law: type
    plants: tuple
    dt: float
    t_final: float
    scales: np.ndarray
    quantile: float | None

    def costs(self, gain_sets: Sequence[dict]) -> np.ndarray:
        c0 = self.scenario.controller
        controllers, rejected = [], []
        for s, gains in enumerate(gain_sets):
            try:
                c = self.law(c0.model, **gains, tau_max=c0.tau_max)
            except GainError:
                c = c0  # placeholder run, its cost is replaced below
                rejected.append(s)
            controllers += [c] * len(self.plants)
        b = simulate_batch(self.scenario, list(self.plants) * len(gain_sets), controllers=controllers,
                           dt=self.dt, t_final=self.t_final)
        J = tracking_cost(b, self.scales, len(self.plants), self.quantile,
                          getattr(self.scenario.reference, "tolerance", None))
        J[rejected] = DIVERGED_COST
        return J


# ----------------------------------------------------------------------------- checks
def _count(value, name: str, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise ConfigError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def _positive(value, name: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = math.nan
    if not (math.isfinite(v) and v > 0):
        raise ConfigError(f"{name} must be a finite number > 0, got {value!r}")
    return v


def _load(scenario) -> tuple[Scenario, str]:
    """The scenario and how to name it on a command line; an ``[uncertainty]`` table is ignored."""
    if isinstance(scenario, Scenario):
        return scenario, scenario.source or scenario.name
    path = _config.resolve("scenarios", scenario)
    data = _config.read_toml(path)
    data.pop("uncertainty", None)  # the table of `quasivel sweep`; kept in the tuned file
    return scenario_from_dict(data, source=str(path), name=path.stem), str(scenario)


def _settings(scenario, controller, robust, seed, dt, t_final, quantile, sampler):
    sc, arg = _load(scenario)
    name = controller if controller is not None else sc.controller.name
    law = law_class(name)
    features.check("tune", sc, name)
    robust, seed = _count(robust, "robust", 0), _count(seed, "seed", 0)
    dt = _positive(sc.options["dt"] if dt is None else dt, "dt")
    t_final = _positive(sc.options["t_final"] if t_final is None else t_final, "t_final")
    if quantile is not None and not (isinstance(quantile, (int, float)) and 0 < quantile <= 1):
        raise ConfigError(f"quantile must be in (0, 1], got {quantile!r}")
    problem = _Problem(sc, law, tuple(tuning_plants(sc, robust, seed, sampler)), dt, t_final,
                       reference_scales(sc.reference, t_final), None if quantile is None else float(quantile))
    return sc, arg, name, law, problem


# ----------------------------------------------------------------------------- tuning
@dataclass(frozen=True, eq=False)
class TuneResult:
    """Outcome of :func:`tune`.

    Attributes
    ----------
    controller : str
        The law, a key of :data:`quasivel.CONTROLLERS`.
    gains, initial_gains : dict
        Tuned and starting parameters of the law by name (searched and held, see
        :func:`parametrization`): a list of n floats per axis gain, a float for a scalar gain.
    cost, initial_cost : float
        Cost (module docstring) of the tuned and of the original gains, on the same plants, dt and horizon.
    n_evaluations : int
        Gain sets evaluated, each over ``n_plants`` closed loops.
    history : tuple of float
        Best cost in the population after its initialisation and after each generation.
    factors : dict
        Tuned factor per search parameter (label such as ``k_D[uvw]`` -> gain / original gain).
    at_bounds : tuple of str
        Labels of the factors that ended within 0.2 % of ``1/span`` or ``span``.
    n_plants : int
        Plants per candidate (1 without robust mode).
    check : dict or None
        When ``dt`` is not the scenario's step: ``{"dt", "initial_cost", "cost"}``, the costs of the
        original and tuned gains at the scenario's step (same plants and horizon), to see that the
        tuning step did not reward discretisation error.
    settings : dict
        ``scenario`` (as given), ``source``, ``robust``, ``seed``, ``maxiter``, ``popsize``, ``dt``,
        ``t_final``, ``groups``, ``span``, ``quantile``, ``generations``, ``base_gains`` (names of the
        scenario controller's gains), ``custom_sampler``.
    """

    controller: str
    gains: dict
    initial_gains: dict
    cost: float
    initial_cost: float
    n_evaluations: int
    history: tuple
    factors: dict
    at_bounds: tuple
    n_plants: int
    check: dict | None
    settings: dict


def _plain(gains: dict) -> dict:
    """Plain floats, lists of floats and flags, for printing and TOML."""
    def plain(v):
        if isinstance(v, (bool, np.bool_)):
            return bool(v)
        return np.asarray(v, dtype=float).tolist() if np.ndim(v) else float(v)

    return {k: plain(v) for k, v in gains.items()}


def _start_phrase(sc: Scenario, name: str) -> str:
    if name == sc.controller.name:
        return "the scenario's gains"
    if name in getattr(sc, "baselines", {}):
        return f"the scenario's [controllers.{name}] gains"
    return f"gains matched in bandwidth to the scenario's {sc.controller.name} law"


def _de_seed_keyword() -> str:
    from scipy.optimize import differential_evolution

    return "rng" if "rng" in inspect.signature(differential_evolution).parameters else "seed"


def tune(scenario, controller: str = "gvc", robust: int = 0, seed: int = 0, maxiter: int = 20, popsize: int = 10,
         dt: float | None = None, t_final: float | None = None, *, groups: str | None = None, span: float = 10.0,
         quantile: float | None = None, sampler: Callable | None = None,
         progress: Callable[[int, float], None] | None = None) -> TuneResult:
    """Tune the gains of ``controller`` on ``scenario`` by differential evolution.

    Parameters
    ----------
    scenario : Scenario, str or Path
        A built-in name (``case3``), a scenario file or a Scenario; its controller's gains are the start.
    controller : str
        Law to tune, a key of :data:`quasivel.CONTROLLERS`; its gains are :func:`gain_names`, their
        start :meth:`Scenario.controller_for` (see :func:`parametrization`).
    robust : int
        0: evaluate on the scenario's plant; N > 0: on N plants from ``sampler`` (the same for all candidates).
    seed : int
        Seeds the plants (``default_rng([seed, 1])``) and the search (``default_rng([seed, 0])``).
    maxiter, popsize : int
        Generations, and population size per search parameter, of
        :func:`scipy.optimize.differential_evolution` (population ``max(5, popsize * dims)``).
    dt, t_final : float, optional
        RK4 step and horizon (s); default: the scenario's.
    groups : str, optional
        Axis groups sharing one factor per gain, see :func:`parse_groups` (default ``uvw,pqr`` / ``uv,r``).
    span : float
        Factors are searched in ``[1/span, span]`` on a log scale (> 1).
    quantile : float, optional
        Aggregate the plants' costs by this quantile instead of the mean.
    sampler : callable, optional
        ``sampler(plant, n, rng) -> list of Vehicle`` (default :func:`perturbed_plants`).
    progress : callable, optional
        Called as ``progress(generation, best_cost)`` after each population evaluation.

    Returns
    -------
    TuneResult
        ``cost <= initial_cost`` always: the original gains are in the initial population.

    Raises
    ------
    ConfigError
        Unknown controller, a count or a step out of range, bad groups, or a scenario error.
    """
    from scipy.optimize import differential_evolution

    sc, arg, name, _, problem = _settings(scenario, controller, robust, seed, dt, t_final, quantile, sampler)
    maxiter, popsize = _count(maxiter, "maxiter", 1), _count(popsize, "popsize", 1)
    span = _positive(span, "span")
    if span <= 1:
        raise ConfigError(f"span must be > 1 (factors in [1/span, span]), got {span:g}")
    param = parametrization(sc, name, groups, span)
    x0 = np.zeros(param.dims)
    initial_gains = param.gains(x0)
    initial_cost = float(problem.costs([initial_gains])[0])
    history: list[float] = []
    evaluated = [1]

    def objective(x):
        X = np.asarray(x, dtype=float)
        X = X.T if X.ndim == 2 else X[None, :]  # vectorized DE passes shape (dims, S)
        J = problem.costs([param.gains(xs) for xs in X])
        evaluated[0] += len(X)
        history.append(float(min(J.min(), history[-1] if history else np.inf)))
        if progress is not None:
            progress(len(history) - 1, history[-1])
        return J if np.ndim(x) == 2 else float(J[0])

    res = differential_evolution(objective, param.bounds, maxiter=maxiter, popsize=popsize, polish=False, x0=x0,
                                 updating="deferred", vectorized=True,
                                 **{_de_seed_keyword(): np.random.default_rng([seed, 0])})
    x = np.asarray(res.x, dtype=float)
    gains = param.gains(x, digits=DIGITS)
    cost = float(problem.costs([gains])[0])
    evaluated[0] += 1
    if not cost <= initial_cost:  # rounding cannot make it worse than where we started
        x, gains, cost = x0, initial_gains, initial_cost
    check = None
    if problem.dt != sc.options["dt"]:  # are the gains as good at the scenario's own step?
        fine = dataclasses.replace(problem, dt=float(sc.options["dt"]))
        c_initial, c_tuned = fine.costs([initial_gains, gains])
        check = {"dt": fine.dt, "initial_cost": float(c_initial), "cost": float(c_tuned)}
    h = math.log10(span)
    return TuneResult(
        controller=name,
        gains=_plain(gains),
        initial_gains=_plain(initial_gains),
        cost=cost,
        initial_cost=initial_cost,
        n_evaluations=evaluated[0],
        history=tuple(history),
        factors={lab: round_significant(10.0**xj, 4) for lab, xj in zip(param.labels, x)},
        at_bounds=tuple(lab for lab, xj in zip(param.labels, x) if abs(xj) >= h - 1e-3),
        n_plants=len(problem.plants),
        check=check,
        settings={"scenario": arg, "source": sc.source, "name": sc.name, "robust": int(robust), "seed": int(seed),
                  "maxiter": maxiter, "popsize": popsize, "dt": problem.dt, "t_final": problem.t_final,
                  "groups": ",".join("".join(param.axis_labels[i] for i in g)
                                     for g in parse_groups(groups, sc.plant.dof)),
                  "span": span, "quantile": problem.quantile, "dof": sc.plant.dof, "generations": int(res.nit),
                  "base_gains": gain_names(type(sc.controller)), "custom_sampler": sampler is not None,
                  "searched": tuple(param.base), "held": tuple(param.fixed), "start": _start_phrase(sc, name)},
    )


def evaluate(scenario, gains: dict | None = None, *, controller: str | None = None, robust: int = 0, seed: int = 0,
             dt: float | None = None, t_final: float | None = None, quantile: float | None = None,
             sampler: Callable | None = None) -> float:
    """The cost :func:`tune` assigns to a set of gains, on the same plants.

    Loading a tuned file and calling ``evaluate(file, robust=..., seed=..., dt=..., t_final=...)``
    with the settings of the run reproduces ``TuneResult.cost``.

    Parameters
    ----------
    scenario : Scenario, str or Path
        As for :func:`tune`.
    gains : dict, optional
        Replace some or all of the law's starting gains (default: none, the scenario's own).
    controller : str, optional
        The law (default: the scenario's).
    robust, seed, dt, t_final, quantile, sampler
        As for :func:`tune`.

    Raises
    ------
    ConfigError
        A gain the law does not have, or an argument :func:`tune` would reject.
    """
    sc, _, name, law, problem = _settings(scenario, controller, robust, seed, dt, t_final, quantile, sampler)
    gains = dict(gains or {})
    unknown = sorted(set(gains) - set(gain_names(law)))
    if unknown:
        raise ConfigError(f"unknown gain(s) {', '.join(unknown)} of controller '{name}' "
                          f"(its gains: {', '.join(gain_names(law))})")
    param = parametrization(sc, name)
    return float(problem.costs([{**param.gains(np.zeros(param.dims)), **gains}])[0])

