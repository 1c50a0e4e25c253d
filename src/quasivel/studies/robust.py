"""The bound beta of the robust term of (37): the error terms of law (34) over an uncertainty box.

With the controller's model (the hats) different from the plant, the derivative of
the Lyapunov function (30) of Herman & Adamski (2017) along the plant carries the term
``-s_xi^T delta`` with (Sec. 3.2, eqs. (34)-(37))::

    delta = Upsilon_hat^T (M~ nu_r_dot + C~(nu) nu_r + D~(nu) nu_r + g~(eta)),
    M~ = M_hat - M,  C~ = C_hat(nu) - C(nu),  D~ = D_hat(nu) - D(nu),  g~ = g_hat(eta) - g(eta),
    nu_r = nu_d + Lambda z,  nu_r_dot = nu_d_dot + Lambda nu~,  nu = nu_d - nu~.

The robust law adds ``beta_i sat(s_xi_i / phi_i)`` to ``pi_i``; outside the boundary
layer ``L_dot <= -sum_i (beta_i - |delta_i|) |s_xi_i| - s^T (D + K_D_hat) s - z^T Lambda k_I z``,
so ``beta_i >= max |delta_i|`` over the plants of the box and the states the closed loop
visits gives the decrease the theorem needs. :func:`robust_bound` computes that maximum:
over the vertices and random samples of an :class:`~quasivel.model.uncertainty.UncertaintySpec`
(plants), and over a set of states (the reference's ``nu_d(t)``, ``nu_d_dot(t)`` on
``[0, t_final]``, an :class:`ErrorBall` of ``nu~`` and ``z``, the attitudes ``phi``,
``theta``): vectorized NumPy over many candidate states, then local refinement
(:func:`scipy.optimize.minimize`, L-BFGS-B within the bounds) from the best ones. For a box
without ``r_g``, ``r_b`` the maximum over its entry-wise box (every matrix entry its own
factor, as the samples draw them) is also taken, exactly at each state: delta is affine in the
factors (:mod:`quasivel.studies.robust_terms`).
docs/robustness.md derives it and explains the choices. Saturation of tau is outside
the theorem.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ConfigError, SimulationError
from ..guidance.references import refuse_pose
from ..model.kinematics import PITCH_SINGULARITY_MARGIN
from .robust_terms import (box_maximum, coriolis_times, corner_factors, damping_times, delta_terms,
                           entry_partials, restoring_many)
from ..model.uncertainty import DEFAULT_SPEC, UncertaintySpec, load_spec
from ..model.vehicle import Vehicle

__all__ = ["ErrorBall", "WorstCase", "RobustBound", "robust_bound", "delta_terms", "coriolis_times",
           "damping_times", "restoring_many", "DEFAULT_MARGIN", "DEFAULT_SAFETY"]

#: Default margin on the nominal run's envelope of |nu~|, |z| and of the attitudes.
DEFAULT_MARGIN = 2.0
#: Default safety factor: beta = max |delta_i| x safety.
DEFAULT_SAFETY = 1.2
#: The plant label of the exact maximum over the entry-wise box (:mod:`quasivel.studies.robust_terms`).
ENTRYWISE = "box corner"
#: Largest |theta| of the attitude box (rad): away from the pitch singularity of J(eta).
MAX_PITCH = math.acos(10 * PITCH_SINGULARITY_MARGIN)


# ----------------------------------------------------------------------------- results
@dataclass(frozen=True, eq=False)
class ErrorBall:
    """The box of closed-loop states the bound is taken over, besides the reference.

    Parameters
    ----------
    nu_tilde, z : ndarray, shape (n,)
        Half-widths: ``|nu~_i| <= nu_tilde_i`` (m/s, rad/s), ``|z_i| <= z_i`` (m, rad).
    phi, theta : tuple of float
        ``(low, high)`` roll and pitch (rad); ``(0, 0)`` in 3 DOF.
    how : str
        Where the sizes came from (e.g. ``2 x the nominal run's envelope``).
    """

    nu_tilde: np.ndarray
    z: np.ndarray
    phi: tuple = (0.0, 0.0)
    theta: tuple = (0.0, 0.0)
    how: str = "given"

    def __post_init__(self):
        for k in ("nu_tilde", "z"):
            a = np.asarray(getattr(self, k), dtype=float)
            if a.ndim != 1 or not np.all(np.isfinite(a)) or np.any(a < 0):
                raise ConfigError(f"must be finite half-widths >= 0, one per axis, got {getattr(self, k)!r}",
                                  key=f"error_ball.{k}")
            a.setflags(write=False)
            object.__setattr__(self, k, a)
        for k in ("phi", "theta"):
            lo, hi = (float(x) for x in getattr(self, k))
            if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
                raise ConfigError(f"must be low..high with low <= high (rad), got {getattr(self, k)!r}",
                                  key=f"error_ball.{k}")
            if k == "theta" and max(abs(lo), abs(hi)) > MAX_PITCH:
                raise ConfigError(f"|theta| must be <= {MAX_PITCH:.4g} rad (away from the pitch singularity)",
                                  key="error_ball.theta")
            object.__setattr__(self, k, (lo, hi))

    def describe(self) -> str:
        """One line: the half-widths and the attitude ranges."""
        f = lambda a: "[" + ", ".join(f"{x:.4g}" for x in a) + "]"  # noqa: E731
        att = ""
        if self.phi != (0.0, 0.0) or self.theta != (0.0, 0.0):
            att = (f", phi in [{self.phi[0]:.4g}, {self.phi[1]:.4g}] rad, "
                   f"theta in [{self.theta[0]:.4g}, {self.theta[1]:.4g}] rad")
        return f"|nu~| <= {f(self.nu_tilde)}, |z| <= {f(self.z)}{att} ({self.how})"


@dataclass(frozen=True, eq=False)
class WorstCase:
    """Where ``|delta_i|`` of one axis is largest: the plant and the state.

    Attributes
    ----------
    value : float
        ``max |delta_i|``.
    plant : str
        Which plant: ``vertex k``, ``sample i`` (drawn as sample i of ``quasivel sweep`` with the same seed)
        or ``plant k`` (given).
    factors : dict
        The plant's factors (offsets, m, for r_g, r_b), as :meth:`UncertaintySpec.sample` reports them;
        for the box corner ``{key: factor}`` or ``{key: {"i,j": factor}}`` per matrix entry.
    t : float or None
        Time of the reference (s); None for a given state.
    eta, nu, z, nu_d, nu_d_dot : ndarray, shape (n,)
        The state.
    """

    value: float
    plant: str
    factors: dict
    t: float | None
    eta: np.ndarray
    nu: np.ndarray
    z: np.ndarray
    nu_d: np.ndarray
    nu_d_dot: np.ndarray


@dataclass(frozen=True, eq=False)
class RobustBound:
    """What :func:`robust_bound` found.

    Attributes
    ----------
    beta : ndarray, shape (n,)
        ``delta_max x safety``: the ``beta`` of the robust law.
    delta_max : ndarray, shape (n,)
        ``max |delta_i|`` over the plants and states evaluated.
    safety : float
    worst : tuple of WorstCase
        Per axis, where the maximum is reached.
    labels : tuple of str
        Axis names (u, v, w, p, q, r).
    ball : ErrorBall or None
        The state set (None when the states were given).
    spec : UncertaintySpec or None
        The box (None when the plants were given); ``spec.around`` says around what.
    n_plants, n_invalid, n_states, n_refined : int
        Plants evaluated (vertices + samples, or given), draws that were no valid vehicle,
        candidate states per plant, and evaluations of the local refinement.
    entrywise : bool
        True when the exact maximum over the entry-wise box was taken as well (plant ``box corner``).
    settings : dict
        ``samples``, ``seed``, ``candidates``, ``refine``, the scenario's ``scenario`` name,
        ``source`` file and ``t_final``: what :mod:`quasivel.studies.robust_cli` writes in its header.
    """

    beta: np.ndarray
    delta_max: np.ndarray
    safety: float
    worst: tuple
    labels: tuple
    ball: ErrorBall | None
    spec: UncertaintySpec | None
    n_plants: int
    n_invalid: int
    n_states: int
    n_refined: int = 0
    entrywise: bool = False
    settings: dict = field(default_factory=dict)


# ----------------------------------------------------------------------------- the plants
def _box_plants(spec: UncertaintySpec, nominal: Vehicle, samples: int, seed: int):
    """Vertices, then samples 0..samples-1 drawn as the sweep draws them; (plants, labels, factors, n_invalid)."""
    if not spec.ranges:
        return [nominal], ["nominal"], [{}], 0
    # a matrix that is all zero stays zero (the airship's D_lin): its bounds would only repeat the vertices
    inert = {k: None for k in spec.ranges if k not in ("mass", "buoyancy", "r_g", "r_b", "inertia")
             and not np.any(getattr(nominal, k))}
    plants, labels, factors, invalid = [], [], [], 0
    for k, values in enumerate(dataclasses.replace(spec, **inert).vertices()):
        v, params, status = spec.at(nominal, values)
        if v is None:
            invalid += 1
            continue
        plants.append(v), labels.append(f"vertex {k}"), factors.append(params)
    for i in range(samples):
        v, params, status = spec.sample(nominal, np.random.default_rng([seed, i]))
        if v is None:
            invalid += 1
            continue
        plants.append(v), labels.append(f"sample {i}"), factors.append(params)
    return plants, labels, factors, invalid


# ----------------------------------------------------------------------------- the states
def _default_ball(scenario, margin: float, dt, given: dict) -> ErrorBall:
    """The ball from the scenario's own closed-loop run: ``margin`` x its envelope (|nu~|, |z|, phi, theta)."""
    n = scenario.plant.dof
    try:
        res = scenario.simulate(dt=dt, log_every=1)
    except SimulationError as exc:
        raise SimulationError(f"{exc}; this run sizes the error ball: give it explicitly (--error-ball "
                              "'nu=...;z=...;phi=lo..hi;theta=lo..hi') to skip it", time=exc.time,
                              quantity=exc.quantity) from None
    nu_t = margin * np.max(np.abs(res.error), axis=0)
    z = margin * np.max(np.abs(res.z), axis=0)
    att = {}
    for k, col in (("phi", 3), ("theta", 4)):
        if n == 3:
            att[k] = (0.0, 0.0)
            continue
        lo, hi = float(np.min(res.eta[:, col])), float(np.max(res.eta[:, col]))
        c, h = 0.5 * (lo + hi), 0.5 * (hi - lo)
        att[k] = (c - margin * h, c + margin * h)
    th = att["theta"]
    att["theta"] = (max(th[0], -MAX_PITCH), min(th[1], MAX_PITCH))
    how = f"{margin:g} x the envelope of the scenario's own run (dt = {res.metadata.get('dt', dt)} s)"
    kw = {"nu_tilde": nu_t, "z": z, **att}
    for k, v in given.items():
        kw[k] = v
    if given:
        how = f"{', '.join(given)} given; the rest {how}"
    return ErrorBall(how=how, **kw)


def _reference_times(scenario, t_final: float, n_t: int) -> np.ndarray:
    ts = np.linspace(0.0, t_final, n_t)
    times = np.asarray(getattr(scenario.reference, "times", np.zeros(0)), dtype=float)
    eps = 1e-9 * max(1.0, t_final)
    extra = [t + d for t in times for d in (-eps, 0.0, eps) if 0.0 <= t + d <= t_final]
    return np.unique(np.concatenate([ts, extra]))


def _candidates(ball: ErrorBall, ts: np.ndarray, n: int, count: int, rng: np.random.Generator):
    """(t, nu~, z, phi, theta) rows: the reference with zero error at every t, then random states of the ball,
    half of their coordinates at the ball's faces (the maximum over z is on a face: delta is affine in z)."""
    k = len(ts)
    m = max(count - k, 0)

    def coords(half, size):
        u = rng.uniform(-1.0, 1.0, size=(size, len(half)))
        face = rng.random((size, len(half))) < 0.5
        u = np.where(face, np.sign(u), u)
        return u * half

    def angles(lo_hi, size):
        lo, hi = lo_hi
        u = rng.uniform(lo, hi, size)
        face = rng.random(size) < 0.5
        return np.where(face, np.where(rng.random(size) < 0.5, lo, hi), u)

    t = np.concatenate([ts, ts[rng.integers(0, k, m)]])
    nu_t = np.concatenate([np.zeros((k, n)), coords(ball.nu_tilde, m)])
    z = np.concatenate([np.zeros((k, n)), coords(ball.z, m)])
    phi = np.concatenate([np.full(k, 0.5 * sum(ball.phi)), angles(ball.phi, m)])
    theta = np.concatenate([np.full(k, 0.5 * sum(ball.theta)), angles(ball.theta, m)])
    return t, nu_t, z, phi, theta


def _states(scenario, t, nu_t, z, phi, theta):
    """The (eta, nu, z, nu_d, nu_d_dot) arrays of candidate rows."""
    nu_d, nu_d_dot = scenario.reference.evaluate_numpy(t)
    nu_d, nu_d_dot = np.atleast_2d(nu_d), np.atleast_2d(nu_d_dot)
    n = nu_d.shape[1]
    eta = np.zeros((len(t), n))
    if n == 6:
        eta[:, 3], eta[:, 4] = phi, theta
    return eta, nu_d - nu_t, z, nu_d, nu_d_dot


def _given_states(states: dict, n: int):
    keys = ("eta", "nu", "z", "nu_d", "nu_d_dot")
    unknown = sorted(set(states) - set(keys))
    if unknown:
        raise ConfigError(f"unknown state array (known: {', '.join(keys)})", key=f"states.{unknown[0]}")
    out = []
    S = None
    for k in keys:
        if k not in states:
            raise ConfigError(f"missing: give {', '.join(keys)}, each of shape (S, {n})", key=f"states.{k}")
        a = np.atleast_2d(np.asarray(states[k], dtype=float))
        if a.ndim != 2 or a.shape[1] != n or (S is not None and a.shape[0] != S) or not np.all(np.isfinite(a)):
            raise ConfigError(f"must be a finite array of shape (S, {n}) like the others, got {a.shape}",
                              key=f"states.{k}")
        S = a.shape[0]
        out.append(a)
    return tuple(out)


# ----------------------------------------------------------------------------- the bound
def robust_bound(scenario, spec: UncertaintySpec | str | Path | None = None, *, samples: int = 100, seed: int = 0,
                 safety: float = DEFAULT_SAFETY, error_ball=DEFAULT_MARGIN, around: str | None = None,
                 candidates: int = 20000, refine: int = 3, dt: float | None = None, plants=None,
                 states: dict | None = None, entrywise: bool = True) -> RobustBound:
    """``beta_i = safety x max |delta_i|`` of (37) over the plants of a box and the states the loop visits.

    Parameters
    ----------
    scenario : Scenario, str or Path
        Supplies the controller (a GVC law: its model is the hats, its Lambda), the
        reference and t_final, and (for the default ball) the closed-loop run.
    spec : UncertaintySpec, str, Path or None
        The box (SPEC grammar of ``quasivel sweep``; uniform ranges and intervals only).
        None: the scenario's ``[uncertainty]`` table, else the default SPEC.
    samples : int
        Random plants besides the vertices; sample ``i`` is drawn from
        ``numpy.random.default_rng([seed, i])``, as ``quasivel sweep`` draws it.
    seed : int
        Seed of the samples and of the candidate states.
    safety : float
        ``>= 1``: beta is the maximum times this.
    error_ball : float, ErrorBall or dict
        A margin (``2.0``: twice the envelope of |nu~|, |z| and of the attitudes of the
        scenario's own closed-loop run); an :class:`ErrorBall`; or a dict with some of
        ``nu_tilde``, ``z``, ``phi``, ``theta``, the others from the run with
        :data:`DEFAULT_MARGIN`.
    around : {"model", "plant"}, optional
        What the box is around; default the SPEC's ``around``, else the controller's
        model (the hats of (34)-(37)).
    candidates : int
        Candidate states per plant (the first are the reference with zero error at every time).
    refine : int
        Best distinct candidate states per axis refined by a local search, each with its worst plant
        (and the entry-wise box from its own best ones as well); 0: none.
    dt : float, optional
        Step of the nominal run (s); default the scenario's.
    plants : sequence of Vehicle, optional
        Evaluate these plants instead of the box.
    states : dict, optional
        Arrays ``eta``, ``nu``, ``z``, ``nu_d``, ``nu_d_dot`` of shape (S, n): evaluate
        these states only (no ball, no refinement).
    entrywise : bool
        Also take, at every state, the exact maximum over the entry-wise box (every
        entry of a matrix its own factor, as the samples draw them;
        :mod:`quasivel.studies.robust_terms`); not available with ``r_g`` or ``r_b`` in the box.

    Returns
    -------
    RobustBound

    Raises
    ------
    ConfigError
        A controller other than GVC, a normal range in the box (no bounds), bad arguments.
    """
    from ..control import GVCController
    from ..sim.scenarios import Scenario, load_scenario

    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    refuse_pose(sc.reference, "quasivel robust (the robustness bound)", sc.source)
    law = sc.controller
    if not isinstance(law, GVCController):
        raise ConfigError(f"the bound of (37) is for the GVC law (13), not '{law.name}'", key="controller.type")
    model, n = law.model, law.model.dof
    if isinstance(safety, bool) or not isinstance(safety, (int, float)) or not (math.isfinite(safety) and safety >= 1):
        raise ConfigError(f"must be a finite number >= 1, got {safety!r}", key="safety")
    for key, v, lo in (("samples", samples, 0), ("seed", seed, 0), ("candidates", candidates, 1),
                       ("refine", refine, 0)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo:
            raise ConfigError(f"must be an integer >= {lo}, got {v!r}", key=key)
    # -- plants
    box = None
    if plants is not None:
        plants = list(plants)
        if not plants or any(not isinstance(p, Vehicle) or p.dof != n for p in plants):
            raise ConfigError(f"must be a non-empty list of {n}-DOF vehicles", key="plants")
        labels, factors, invalid = [f"plant {k}" for k in range(len(plants))], [{} for _ in plants], 0
    else:
        box = load_spec(spec if spec is not None else (sc.uncertainty or DEFAULT_SPEC))
        if around is not None and around not in ("plant", "model"):
            raise ConfigError(f"must be plant or model, got {around!r}", key="around")
        box = box.with_around(around or box.around or "model")
        try:
            box.bounds()  # a normal range has none
        except ConfigError as exc:
            if isinstance(spec, UncertaintySpec):
                raise
            if spec is None:  # the scenario's [uncertainty] table (or the default SPEC)
                raise exc.located(sc.source if sc.uncertainty else "the default SPEC", "uncertainty") from None
            text = str(spec)
            if text.endswith(".toml") or Path(text).is_file():
                raise exc.located(text, "uncertainty") from None
            raise exc.located("--uncertainty") from None
        plants, labels, factors, invalid = _box_plants(box, box.nominal(sc), samples, seed)
        if not plants:
            raise ConfigError("no vertex and no sample of the box is a valid vehicle", key="uncertainty")
    rng = np.random.default_rng([seed, 2**31 - 1])
    t_final = float(sc.options.get("t_final") or 60.0)
    # -- states
    ball = None
    if states is not None:
        rows = _given_states(states, n)
        cand = None
    else:
        ball = _ball(sc, error_ball, dt, n)
        ts = _reference_times(sc, t_final, max(2, min(2001, candidates // 5)))  # 1/5 on the reference itself
        cand = _candidates(ball, ts, n, candidates, rng)
        rows = _states(sc, *cand)
    # -- the evaluators: |delta| at many states for one plant, or the exact maximum over the entry-wise box
    evaluators = [(lab, f, _plant_evaluator(model, plant, law.Lambda))
                  for lab, f, plant in zip(labels, factors, plants)]
    partials = None
    if box is not None and entrywise and box.ranges:
        partials = entry_partials(box, box.nominal(sc))
        if partials is not None:
            evaluators.append((ENTRYWISE, None, lambda rows: box_maximum(model, partials, law.Lambda, rows)[0]))
    # -- vectorized over the states, one evaluator at a time
    S = rows[0].shape[0]
    best = np.full(n, -1.0)
    where = [(0, 0)] * n
    K = min(max(refine, 1), S)
    top_c = np.empty((len(evaluators), K, n), dtype=int)  # per evaluator and axis, its K best candidates
    top_v = np.empty((len(evaluators), K, n))
    for p, (_, _, fn) in enumerate(evaluators):
        d = fn(rows)
        c = np.argpartition(-d, K - 1, axis=0)[:K] if K < S else np.argsort(-d, axis=0)
        top_c[p], top_v[p] = c, np.take_along_axis(d, c, axis=0)
        j = np.argmax(top_v[p], axis=0)
        for i in np.flatnonzero(top_v[p, j, np.arange(n)] > best):
            best[i], where[i] = top_v[p, j[i], i], (p, int(top_c[p, j[i], i]))
    at = [(where[i][0], None if cand is None else cand[0][where[i][1]], tuple(r[where[i][1]] for r in rows))
          for i in range(n)]
    # -- local refinement from the best candidates of each axis
    evals = 0
    if cand is not None and refine > 0:
        box_at = len(evaluators) - 1 if partials is not None else None
        for i in range(n):
            # the `refine` best distinct candidate states of the plants, each with its best plant; the box
            # (which dominates every plant at every state) from those and from its own best ones
            pairs = sorted(((top_v[p, k, i], p, int(top_c[p, k, i])) for p in range(len(plants)) for k in range(K)),
                           reverse=True)
            runs, seen = [], {}
            for _, p, c in pairs:
                if c not in seen and len(runs) < refine:
                    runs.append((p, c))
                    seen[c] = None
            if box_at is not None:
                own = [int(c) for c in top_c[box_at, np.argsort(-top_v[box_at, :, i]), i]]
                runs += [(box_at, c) for c in dict.fromkeys([*own, *seen])]
            for p, c in runs:
                x0 = np.concatenate([[cand[0][c]], cand[1][c], cand[2][c], [cand[3][c], cand[4][c]]])
                value, x, k = _refine(sc, evaluators[p][2], ball, t_final, i, x0)
                evals += k
                if value > best[i]:
                    best[i] = value
                    t, nu_t, z, phi, theta = _split(x, n)
                    st = _states(sc, np.array([t]), nu_t[None], z[None], np.array([phi]), np.array([theta]))
                    at[i] = (int(p), float(t), tuple(r[0] for r in st))
    worst = []
    for i, (p, t, row) in enumerate(at):
        lab, f, _ = evaluators[p]
        if lab == ENTRYWISE:  # the corner of the box at this state
            one = tuple(np.asarray(r)[None] for r in row)
            upper = box_maximum(model, partials, law.Lambda, one)[1][0, i]
            f = corner_factors(model, partials, law.Lambda, one, i, upper)
        worst.append(_worst(best[i], lab, f, t, *row))
    return RobustBound(beta=best * safety, delta_max=best.copy(), safety=float(safety), worst=tuple(worst),
                       labels=model.labels, ball=ball, spec=box, n_plants=len(plants), n_invalid=invalid,
                       n_states=S, n_refined=evals, entrywise=partials is not None,
                       settings={"samples": samples, "seed": seed, "candidates": candidates, "refine": refine,
                                 "scenario": sc.name, "source": sc.source, "t_final": t_final})


def _plant_evaluator(model, plant, Lambda):
    return lambda rows: np.abs(delta_terms(model, plant, Lambda, *rows))


def _ball(sc, error_ball, dt, n: int) -> ErrorBall:
    if isinstance(error_ball, ErrorBall):
        ball = error_ball
    elif isinstance(error_ball, dict):
        unknown = sorted(set(error_ball) - {"nu_tilde", "z", "phi", "theta"})
        if unknown:
            raise ConfigError("unknown part (known: nu_tilde, z, phi, theta)", key=f"error_ball.{unknown[0]}")
        given = {k: (np.broadcast_to(np.asarray(v, dtype=float), (n,)).copy() if k in ("nu_tilde", "z") else v)
                 for k, v in error_ball.items()}
        ball = given if len(given) == (4 if n == 6 else 2) else None
        ball = ErrorBall(**given, how="given") if ball else _default_ball(sc, DEFAULT_MARGIN, dt, given)
    elif isinstance(error_ball, (int, float)) and not isinstance(error_ball, bool) and math.isfinite(error_ball) \
            and error_ball >= 1:
        ball = _default_ball(sc, float(error_ball), dt, {})
    else:
        raise ConfigError(f"must be a margin >= 1, an ErrorBall or a dict of its parts, got {error_ball!r}",
                          key="error_ball")
    if ball.nu_tilde.shape != (n,) or ball.z.shape != (n,):
        raise ConfigError(f"nu_tilde and z must have {n} entries", key="error_ball")
    return ball


def _worst(value, plant, factors, t, eta, nu, z, nu_d, nu_d_dot) -> WorstCase:
    return WorstCase(float(value), plant, factors, None if t is None else float(t),
                     *(np.array(a, dtype=float) for a in (eta, nu, z, nu_d, nu_d_dot)))


def _split(x: np.ndarray, n: int):
    return x[0], x[1:1 + n], x[1 + n:1 + 2 * n], x[1 + 2 * n], x[2 + 2 * n]


def _refine(sc, evaluate, ball: ErrorBall, t_final: float, axis: int, x0: np.ndarray):
    """Maximize ``evaluate(rows)[:, axis]`` (|delta_axis| of a plant or over the entry-wise box) from
    x0 = (t, nu~, z, phi, theta) within the ball: L-BFGS-B with the bounds, its forward-difference
    gradient evaluated with the value in one vectorized call (1 + d states)."""
    from scipy.optimize import minimize

    n = len(ball.nu_tilde)
    bounds = np.array([(0.0, t_final), *[(-a, a) for a in ball.nu_tilde], *[(-b, b) for b in ball.z],
                       ball.phi, ball.theta], dtype=float)

    def values(X):
        t, nu_t, z = X[:, 0], X[:, 1:1 + n], X[:, 1 + n:1 + 2 * n]
        rows = _states(sc, t, nu_t, z, X[:, 1 + 2 * n], X[:, 2 + 2 * n])
        return evaluate(rows)[:, axis]

    x0 = np.clip(x0, bounds[:, 0], bounds[:, 1])
    idx = np.flatnonzero(bounds[:, 0] < bounds[:, 1])
    if idx.size == 0:
        return float(values(x0[None])[0]), x0, 1
    h = 1e-7 * np.maximum(1.0, bounds[idx, 1] - bounds[idx, 0])
    calls = 0

    def fg(y):
        nonlocal calls
        X = np.repeat(x0[None], 1 + idx.size, axis=0)
        X[:, idx] = y
        X[1 + np.arange(idx.size), idx] += h
        v = -values(X)
        calls += len(X)
        return v[0], (v[1:] - v[0]) / h

    res = minimize(fg, x0[idx], jac=True, method="L-BFGS-B", bounds=bounds[idx],
                   options={"maxiter": 200, "ftol": 1e-12, "gtol": 1e-10})
    x = x0.copy()
    x[idx] = np.clip(res.x, bounds[idx, 0], bounds[idx, 1])
    return float(values(x[None])[0]), x, calls
