"""Many closed loops at once: Monte Carlo over plants, gain sweeps, controller comparisons.

:func:`simulate_batch` runs B independent closed loops of one scenario (same
reference, horizon and step) in the compiled kernel, in parallel over the
machine's cores, and returns per-run tracking metrics, not trajectories. Each
run is the same computation as :func:`quasivel.simulate_closed_loop`, stopped
by the same rule (divergence bounds, pitch singularity).
"""

from __future__ import annotations

import os
import threading
from collections import namedtuple
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from ..engine import entries, structures
from .. import features
from ..control.base import LawController
from ..guidance.outer_loop import pose_error
from ..guidance.references import PoseReference
from ..errors import ConfigError
from .simulate import DivergenceBounds, _initial_state, _steps, plant_arrays, quantity_name, reference_arrays
from ..model.vehicle import Vehicle

__all__ = ["BatchResult", "simulate_batch", "pack_batch", "run_packed", "PackedBatch", "STATUS"]

#: Status names of the kernel codes: a non-finite state and one beyond its divergence bound are both "diverged".
STATUS = {entries.OK: "ok", entries.NONFINITE: "diverged", entries.BOUND: "diverged", entries.SINGULAR: "singular"}

#: Serialises the parallel kernel: numba's workqueue threading layer (the one used where
#: neither TBB nor OpenMP is available) aborts the process when two threads launch
#: parallel work at once, so simulate_batch calls from several threads run one after another.
_KERNEL_LOCK = threading.Lock()


@dataclass(frozen=True, eq=False)
class BatchResult:
    """Per-run outcome of :func:`simulate_batch`.

    Attributes
    ----------
    status : ndarray of str, shape (B,)
        ``"ok"``, ``"diverged"`` (a state or commanded force non-finite or beyond its
        :class:`~quasivel.sim.simulate.DivergenceBounds`) or ``"singular"`` (pitch at the singularity).
    steps : ndarray of int, shape (B,)
        RK4 steps completed.
    stopped_at : ndarray, shape (B,)
        Time (s) at which a run stopped (``steps * dt``; the horizon for finished runs).
    quantity : ndarray of str, shape (B,)
        What stopped the run, e.g. ``"nu[2] (w)"`` or ``"tau_cmd[0] (X)"``; ``""`` for finished runs.
    final_state : ndarray, shape (B, 3n)
        ``[eta, nu, z]`` at the end (or where the run stopped).
    metrics : dict of ndarray
        Per-axis metrics of shape (B, n): ``iae``, ``ise``, ``itae``,
        ``max_abs_error_after_{5,10,20,30}s``, ``rms_last_10s``, ``max_abs_tau``,
        ``saturated_fraction``, ``final_error``, ``tau_variation`` (the chattering measure,
        :func:`quasivel.sim.metrics.tau_variation`), ``max_abs_s_xi_last_10s``, ``max_abs_z``; scalars of shape (B,):
        ``final_lyapunov``, ``max_lyapunov``. Computed on every step (nan for
        runs that did not finish). With a pose reference also ``final_position_error`` (B, n):
        ``eta - eta_d`` at the end (angles wrapped), the reference model's pose at the last tick.
    metadata : dict
        The batch's dt, horizon and the like; ``"engine"`` names the engine that ran it
        (``"vectorized"`` or ``"scalar"``).
    """

    status: np.ndarray
    steps: np.ndarray
    final_state: np.ndarray
    metrics: dict
    metadata: dict = field(default_factory=dict)
    stopped_at: np.ndarray | None = None
    quantity: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.status)

    def run(self, i: int) -> dict:
        """Metrics of run i as a dict of plain floats / lists.

        Parameters
        ----------
        i : int
            Index of the run, 0 <= i < B.
        """
        out = {"status": str(self.status[i]), "steps": int(self.steps[i])}
        if self.stopped_at is not None:
            out["stopped_at"], out["quantity"] = float(self.stopped_at[i]), str(self.quantity[i])
        for k, v in self.metrics.items():
            out[k] = v[i].tolist() if v.ndim == 2 else float(v[i])
        return out


def _unpack_metrics(MT: np.ndarray, n: int) -> dict:
    out = {}
    for j, name in enumerate(entries.AXIS_METRICS):
        out[name] = MT[:, j * n : (j + 1) * n]
    base = len(entries.AXIS_METRICS) * n
    for j, name in enumerate(entries.SCALAR_METRICS[:2]):
        out[name] = MT[:, base + j]
    return out


def _stack(kind, structures, what):
    """One named structure of per-run arrays (leading axis B) from B structures of one run."""
    try:
        return kind(*(np.stack([getattr(s, f) for s in structures]) for f in kind._fields))
    except ValueError:
        raise ConfigError("the runs of a batch must have structures of one shape", key=what) from None


ENGINES = ("auto", "soa", "scalar")


def _use_soa(engine, v, C, P, LX, ENV, ACT, SENS, flags, active=()) -> bool:
    """Whether the batch runs on the vectorized kernel: ``engine`` (else ``$QUASIVEL_BATCH_ENGINE``, else auto).

    ``active``: the scenario's features (:func:`quasivel.features.active`); with ``engine="soa"``, the
    first the vectorized kernel does not carry is named in the refusal.
    """
    source = "engine"
    if engine is None:
        engine, source = os.environ.get("QUASIVEL_BATCH_ENGINE", "auto").strip().lower() or "auto", \
            "$QUASIVEL_BATCH_ENGINE"
    if engine not in ENGINES:
        raise ConfigError(f"must be one of {', '.join(ENGINES)}, got {engine!r}", key=source)
    if engine == "scalar":
        return False
    supported = "pose_reference" not in active and entries.soa_supported(v, C, P, LX, ENV, ACT, SENS, flags)
    if engine == "soa" and not supported:
        missing = [f for f in active if features.cell("batch_vectorized", f) == "no"]
        if missing:
            raise ConfigError(f"{features.PATHS['batch_vectorized']} does not carry {features.FEATURES[missing[0]][0]}"
                              " (docs/features.md); use engine='scalar' or 'auto'", key=source)
        raise ConfigError("the vectorized batch kernel covers the law (28) in 3 DOF or 6 DOF with Euler angles, "
                          "a current, sensors and at most 16 thrusters in 6 DOF only, no damping terms and no "
                          "current feed-forward; use engine='scalar' or 'auto'", key=source)
    return supported


#: A batch packed for the kernels (:func:`pack_batch`): the arguments of
#: ``quasivel.engine.entries.BATCH`` (but ``chunk``) in their order, then the variant, the plane
#: and the result's metadata.
PackedBatch = namedtuple("PackedBatch", "X t0 dt n_steps hold P C LX ENV ACT SENS flags ref MT status steps LIM INFO "
                                        "v plane meta")


def pack_batch(
    scenario=None,
    plants: Sequence[Vehicle] | None = None,
    *,
    controllers: Sequence[LawController] | None = None,
    reference=None,
    t_final: float | None = None,
    dt: float | None = None,
    control_period: float | None = None,
    nu0=None,
    eta0=None,
    environments=None,
    sensors=None,
) -> PackedBatch:
    """The arrays of a batch as the kernels take them: :func:`simulate_batch`'s first half.

    :func:`run_packed` runs the result in place. Exposed so that tests and benchmarks can run
    one packed batch on both engines.

    Parameters
    ----------
    scenario : Scenario, str or Path, optional
        Supplies the defaults, as for :func:`simulate_batch`.
    plants : sequence of Vehicle, optional
        One plant per run.
    controllers : sequence of LawController, optional
        One controller per run.
    reference : VelocityReference, optional
        Shared by all runs.
    t_final, dt, control_period, nu0, eta0 : optional
        Override the scenario.
    environments, sensors : sequence, optional
        One current, one set of sensors per run, as for :func:`simulate_batch`.

    Raises
    ------
    ConfigError
        As :func:`simulate_batch`.
    """
    from .scenarios import Scenario, load_scenario

    if scenario is not None and not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    opts = dict(scenario.options) if scenario is not None else {}
    for k, v in (("t_final", t_final), ("dt", dt), ("control_period", control_period), ("nu0", nu0),
                 ("eta0", eta0)):
        if v is not None:
            opts[k] = v
    if plants is None and controllers is None:
        raise ConfigError("simulate_batch needs plants or controllers (one per run)")
    for key, seq in (("plants", plants), ("controllers", controllers)):
        if seq is not None and len(seq) == 0:
            raise ConfigError(f"need at least one {key[:-1]}, got an empty sequence", key=key)
    if plants is None:
        plants = [scenario.plant] * len(controllers)
    if controllers is None:
        if scenario is None:
            raise ConfigError("simulate_batch needs a scenario or controllers")
        controllers = [scenario.controller] * len(plants)
    reference = reference if reference is not None else scenario.reference
    active = ()
    if scenario is not None:
        features.check("batch_scalar", scenario, controllers[0])
        active = features.active(scenario, controllers[0])
    if len(plants) != len(controllers):
        raise ConfigError(f"{len(plants)} plants but {len(controllers)} controllers")
    B = len(plants)
    n = reference.dof
    for i, (p, c) in enumerate(zip(plants, controllers)):
        if p.dof != n or c.model.dof != n:
            raise ConfigError(f"run {i}: plant/controller DOF differ from the reference's {n}")
    if "t_final" not in opts or "dt" not in opts:
        raise ConfigError("simulate_batch needs t_final and dt (from the scenario or as arguments)")
    n_steps, hold = _steps(opts["t_final"], opts["dt"], opts.get("control_period"), 1)
    dt_ = float(opts["dt"])
    attitude = opts.get("attitude", "euler")
    plane = getattr(plants[0], "plane", None)
    if any(getattr(p, "plane", None) != plane for p in plants):
        raise ConfigError("the plants of a batch must move in one plane", key="plants")
    v = entries.variant(n, plane, attitude)
    x0 = _initial_state(n, opts.get("eta0"), opts.get("nu0"), None, check_pitch=v != entries.Q6)
    eta_start = x0[:n].copy()
    LIM = DivergenceBounds.for_batch(plants, controllers, reference, x0, opts["t_final"])
    if v == entries.Q6:
        x0 = structures.quaternion_state(x0)
        LIM = np.stack([structures.quaternion_bounds(row) for row in LIM])
    X = np.tile(x0, (B, 1))
    P = _stack(entries.Plant, [plant_arrays(p) for p in plants], "plants (their damping terms)")
    C = np.stack([c.kernel_arrays() for c in controllers])
    LX = _stack(entries.LawX, [structures.law_extras(c, packed) for c, packed in zip(controllers, C)],
                "controllers (their models)")
    envs = environments if environments is not None else [opts.get("environment")] * B
    sens = sensors if sensors is not None else [opts.get("sensors")] * B
    for key, seq in (("environments", envs), ("sensors", sens)):
        if len(seq) != B:
            raise ConfigError(f"{len(seq)} {key} for {B} runs", key=key)
        if len({s is None for s in seq}) > 1:
            raise ConfigError("either every run has one or none has", key=key)
    ENV = _stack(entries.Env, [structures.env_structure(e, opts["t_final"]) for e in envs], "environments")
    acts = [structures.act_structure(p, opts.get("actuators"), dt_) for p in plants]
    ACT = entries.Act(*(np.stack([getattr(a, f) for a in acts]) for f in entries.Act._fields[:-1]),
                      acts[0].method)
    ss = [structures.sens_structure(s, n_steps // hold + 1, n, dt_) for s in sens]
    SENS = entries.Sens(np.stack([s.noise for s in ss]), np.array([s.delay for s in ss], dtype=np.int64))
    flags = structures.loop_flags(opts.get("integrator", "continuous"), opts.get("current_feedforward", False),
                                   sens[0], envs[0])
    return PackedBatch(X, 0.0, dt_, n_steps, hold, P, C, LX, ENV, ACT, SENS, flags,
                       _reference_arrays(reference, eta_start, ss, dt_, n_steps, hold, v == entries.Q6),
                       np.zeros((B, entries.metrics_size(n))), np.zeros(B, dtype=np.int64),
                       np.zeros(B, dtype=np.int64), LIM, np.zeros((B, 2)), v, plane,
                       {"n_runs": B, "dt": opts["dt"], "t_final": opts["t_final"], "control_period": hold * opts["dt"],
                        "scenario": getattr(scenario, "name", None), "features": list(active)})


def _reference_arrays(reference, eta_start, ss, dt, n_steps, hold, quaternion):
    """The kernel's reference structure, one for the batch; a pose reference's model starts at the first
    measurement, as in a single run, which must then be the same for every run."""
    if not isinstance(reference, PoseReference):
        return reference.kernel_arrays()
    n = reference.dof
    firsts = [structures.first_measurement(eta_start, s.noise[0, :n] if s.noise.shape[0] else None, quaternion)
              for s in ss]
    if any(not np.array_equal(firsts[0], f) for f in firsts[1:]):
        raise ConfigError("a batch of a pose reference needs one first measurement for every run (the same "
                          "initial pose and sensors): its reference model starts there", key="sensors")
    return reference_arrays(reference, firsts[0], dt, n_steps, hold, hold)[0]


def run_packed(pb: PackedBatch, engine: str | None = None, chunk: int = 16) -> bool:
    """Run a packed batch in place (``pb.X``, ``MT``, ``status``, ``steps``, ``INFO``); True if on the vectorized kernel.

    Parameters
    ----------
    pb : PackedBatch
        From :func:`pack_batch`.
    engine : {"auto", "soa", "scalar"}, optional
        As :func:`simulate_batch`.
    chunk : int
        Runs per parallel work item of the scalar engine.
    """
    X, t0, dt, n_steps, hold, P, C, LX, ENV, ACT, SENS, flags, ref, MT, status, steps, LIM, INFO, v = pb[:19]
    active = tuple(pb.meta.get("features", ())) + (("pose_reference",) if ref.pose.shape[0] else ())
    vectorized = _use_soa(engine, v, C, P, LX, ENV, ACT, SENS, flags, active)
    with _KERNEL_LOCK:
        if vectorized:
            entries.run_batch_soa(X, t0, dt, n_steps, hold, P, C, LX, ENV, ACT, SENS, flags, ref, MT, status,
                                      steps, LIM, INFO, v)
        else:
            entry = entries.BATCH if structures.features_on(ENV, ACT, SENS, flags) else entries.BATCH_PLAIN
            entry[v](X, t0, dt, n_steps, hold, P, C, LX, ENV, ACT, SENS, flags, ref, MT, status, steps,
                     max(1, int(chunk)), LIM, INFO)
    return vectorized


def simulate_batch(
    scenario=None,
    plants: Sequence[Vehicle] | None = None,
    *,
    controllers: Sequence[LawController] | None = None,
    reference=None,
    t_final: float | None = None,
    dt: float | None = None,
    control_period: float | None = None,
    nu0=None,
    eta0=None,
    chunk: int = 16,
    environments=None,
    sensors=None,
    engine: str | None = None,
) -> BatchResult:
    """Simulate B closed loops in parallel and return their metrics.

    Thread-safe: calls from several threads are serialised by a module-level lock
    (each call uses all of numba's threads anyway; numba's workqueue threading layer
    would abort on concurrent parallel launches). No trajectory is logged, so memory
    grows with B, not with the number of steps.

    The scenario's real-vehicle options (``environment``, ``actuators``, ``sensors``,
    ``integrator``, ``current_feedforward``, ``attitude``) apply to every run (``environments``
    and ``sensors`` may give each run its own); each run equals
    :func:`~quasivel.sim.simulate.simulate_closed_loop` of the same plant and options.

    Parameters
    ----------
    scenario : Scenario, str or Path, optional
        Supplies the defaults: plant, controller, reference, horizon, step, initial state.
    plants : sequence of Vehicle, optional
        One plant per run (default: the scenario's plant). The controllers keep their own model.
    controllers : sequence of LawController, optional
        One controller per run (default: the scenario's controller for every run).
    reference : VelocityReference, optional
        Shared by all runs (default: the scenario's).
    t_final, dt, control_period, nu0, eta0 : optional
        Override the scenario.
    chunk : int
        Runs per parallel work item; the runs of a chunk share the tabulated reference.
    environments : sequence of Current or None, optional
        One current per run (default: the scenario's ``environment`` for every run). Either
        every run has a current or none has, and their tables have one length.
    sensors : sequence of Sensors or None, optional
        One set of sensors per run (default: the scenario's for every run); likewise all or none.
    engine : {"auto", "soa", "scalar"}, optional
        ``"soa"``: the vectorized kernel (:mod:`quasivel.engine._kernel_soa`, W runs per SIMD block),
        which covers the law (28) in 3 DOF and in 6 DOF with Euler angles (in 6 DOF also with a
        current, thrusters and sensors), but not damping terms or the current feed-forward (a
        ConfigError elsewhere);
        ``"scalar"``: one run at a time per thread; ``"auto"`` (default, or
        ``$QUASIVEL_BATCH_ENGINE``): the vectorized kernel where it applies. The scalar engine
        equals the numba single run (``QUASIVEL_RUN_ENGINE=numba``) to the bit; the vectorized one
        (its own sin/cos, no reassociation) and the default single run in C (the written order of its
        sums) agree with it within about 1e-11 of each quantity's scale (``tests/test_batch_soa.py``,
        ``tests/test_run_c.py``).


    Raises
    ------
    ConfigError
        For an empty ``plants`` or ``controllers``, mismatched lengths or DOF, a bad step or
        horizon (more than :data:`~quasivel.sim.simulate.MAX_STEPS` steps included), an initial pitch
        at the singularity. A run that diverges is not an error: its ``status`` says so.
    """
    if scenario is not None and (engine or "").strip().lower() == "soa":
        features.check("batch_vectorized", scenario, None if controllers is None else controllers[0])
    pb = pack_batch(scenario, plants, controllers=controllers, reference=reference, t_final=t_final, dt=dt,
                    control_period=control_period, nu0=nu0, eta0=eta0, environments=environments, sensors=sensors)
    vectorized = run_packed(pb, engine, chunk)
    X, MT, status, steps, INFO, v, plane, meta = pb.X, pb.MT, pb.status, pb.steps, pb.INFO, pb.v, pb.plane, pb.meta
    n = 3 if v in (entries.H3, entries.V3) else 6
    quat_names = {}
    if v == entries.Q6:  # final states and quantities in the Euler layout; a quaternion entry keeps its own name
        X = np.column_stack([X[:, :3], structures.euler_from_quat(X[:, 3:7]), X[:, 7:]])
        for b, q in enumerate(INFO[:, 0]):
            index, name = structures.quaternion_quantity(int(q))
            if index is None:
                quat_names[b] = name
                INFO[b, 0] = 0
            else:
                INFO[b, 0] = index
    stopped = status != entries.OK
    MT[stopped] = np.nan
    metrics = _unpack_metrics(MT, n)
    if pb.ref.pose.shape[0]:  # a pose reference: the pose error at the end, against the last tick's eta_d
        metrics["final_position_error"] = pose_error(X[:, :n], pb.ref.pose[-1, :n])
        metrics["final_position_error"][stopped] = np.nan
    return BatchResult(
        status=np.array([STATUS[int(s)] for s in status]),
        steps=steps,
        final_state=X,
        metrics=metrics,
        stopped_at=steps * float(meta["dt"]),
        quantity=np.array([(quat_names.get(b) or quantity_name(n, int(q), plane)) if s else ""
                           for b, (q, s) in enumerate(zip(INFO[:, 0], stopped))]),
        metadata=dict(meta, engine="vectorized" if vectorized else "scalar"),
    )
