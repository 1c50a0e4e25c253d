"""The closed loop: plant (1)-(2), a controller of the family (28), a desired velocity.

:func:`simulate` integrates the closed-loop state ``x = [eta, nu, z]`` with the
classical fixed-step RK4 scheme in a compiled kernel (:mod:`quasivel.engine._kernel`);
the control is computed at the start of each control period and held over it
(zero-order hold). :func:`simulate_ivp` is the verification path: the same
closed loop written with the NumPy model and the literal controller (13),
integrated by ``scipy.integrate.solve_ivp`` (DOP853) at tight tolerances.

Both return a :class:`~quasivel.sim.result.Result` (:mod:`quasivel.sim.result`); the limits that
refuse or stop a run (steps, log memory, pitch singularity, divergence) are in
:mod:`quasivel.sim.limits`. The public names of both are re-exported here.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

from ..engine import entries, layout, run_c, structures
from ..control.base import LawController
from ..errors import ConfigError, SimulationError
from ..model.kinematics import PITCH_SINGULARITY_MARGIN, J
# the run's limits and its log, re-exported: `from quasivel.sim.simulate import ...` is their public path too
from .limits import (DIVERGENCE_FACTOR, MAX_LOG_BYTES, MAX_LOG_BYTES_ENV, MAX_STEPS, DivergenceBounds,
                     _check_log_size, _pitch_singular, _stop_message, log_byte_limit, log_bytes, quantity_name)
from ..guidance.references import PoseReference, refuse_pose
from .references import VelocityReference
from .result import Result, _plant_decomposition_metadata
from ..model.vehicle import Vehicle

__all__ = ["Result", "simulate_closed_loop", "simulate_ivp", "plant_arrays", "DivergenceBounds",
           "DIVERGENCE_FACTOR", "MAX_STEPS", "MAX_LOG_BYTES", "MAX_LOG_BYTES_ENV", "log_byte_limit", "log_bytes", "quantity_name"]


# ----------------------------------------------------------------------------- options
def _steps(t_final: float, dt: float, control_period: float | None, log_every: int) -> tuple[int, int]:
    for key, v in (("dt", dt), ("t_final", t_final)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ConfigError(f"must be a finite number > 0 s, got {v!r}", key=key)
    if not t_final / dt <= MAX_STEPS + 0.5:
        raise ConfigError(f"t_final = {t_final:g} s at dt = {dt:g} s is {t_final / dt:.3g} RK4 steps, more than "
                          f"the limit of {MAX_STEPS:.0e} per run (hours of computing): use a larger dt or a "
                          "shorter t_final")
    n_steps = round(t_final / dt)
    if abs(n_steps * dt - t_final) > 1e-9 * max(1.0, t_final):
        raise ConfigError(f"t_final = {t_final:g} s is not a whole number of steps dt = {dt:g} s", key="t_final")
    hold = 1
    if control_period is not None:
        if not (isinstance(control_period, (int, float)) and math.isfinite(control_period / dt)):
            raise ConfigError(f"must be a finite number > 0 s, got {control_period!r}", key="control_period")
        hold = round(control_period / dt)
        if hold < 1 or abs(hold * dt - control_period) > 1e-9 * control_period:
            raise ConfigError(f"must be a whole multiple of dt = {dt:g} s, got {control_period!r}",
                              key="control_period")
    if not (isinstance(log_every, int) and log_every >= 1):
        raise ConfigError(f"must be an integer >= 1, got {log_every!r}", key="log_every")
    return n_steps, hold


def _initial_state(n: int, eta0, nu0, z0, check_pitch: bool = True) -> np.ndarray:
    x = np.zeros(3 * n)
    for k, (key, v) in enumerate((("eta0", eta0), ("nu0", nu0), ("z0", z0))):
        if v is None:
            continue
        a = np.array(v, dtype=float)
        if a.shape != (n,) or not np.all(np.isfinite(a)):
            from ..model.checks import fmt

            raise ConfigError(f"must be {n} finite numbers, got {fmt(a, one_line=True)}", key=key)
        x[k * n : (k + 1) * n] = a
    if check_pitch and n == 6 and _pitch_singular(x[4]):
        raise ConfigError(f"initial pitch theta = {math.degrees(x[4]):.6g} deg is at the Euler-angle singularity "
                          f"(|cos theta| < {PITCH_SINGULARITY_MARGIN:g}, within "
                          f"{90 - math.degrees(math.acos(PITCH_SINGULARITY_MARGIN)):.2g} deg of +-90 deg)",
                          key="eta0")
    return x


def plant_arrays(plant: Vehicle) -> tuple:
    """The plant's constants as the kernel's named structure ``quasivel.engine.entries.Plant``.

    Parameters
    ----------
    plant : Vehicle
        The simulated vehicle.
    """
    return entries.plant_structure(plant)


def kernel_for(n: int, plane: str | None = None, attitude: str = "euler", features: bool = True,
               engine: str = "numba"):
    """The compiled closed-loop entry point for a form of the model (compiled or built on first use).

    Parameters
    ----------
    n : int
        Degrees of freedom.
    plane : str, optional
        ``"vertical"`` for a 3-DOF vertical-plane vehicle.
    attitude : str
        ``"euler"`` or ``"quaternion"``.
    features : bool
        Whether any real-vehicle feature (current, thrusters, sensors, discrete integrator,
        current feed-forward) is on. Without them the entry with those features compiled out
        (``quasivel.engine.entries.RUN_PLAIN``) runs: the same operations, bit-identical results,
        about twice as fast (``benchmarks/run.py --only 9``).
    engine : {"numba", "c"}
        The numba entry, or the C run of :mod:`quasivel.engine.run_c` (the same signature; the
        features are branches taken at run time there).
    """
    v = entries.variant(n, plane, attitude)
    if engine == "c":
        return run_c.entry(v)
    return entries.RUN[v] if features else entries.RUN_PLAIN[v]



def reference_arrays(reference: PoseReference, eta0, dt: float, n_steps: int, hold: int, log_every: int):
    """The kernel's reference structure of a pose reference, and the desired pose at the log's rows.

    The reference model is tabulated from ``eta0`` at the control ticks (``pose``, one row per
    tick, :func:`quasivel.guidance.kernel.reference_model_table`) and at the log's rows.

    Parameters
    ----------
    reference : PoseReference
        The reference.
    eta0 : array_like, shape (n,)
        The initial pose (m, rad).
    dt : float
        RK4 step (s).
    n_steps, hold, log_every : int
        Steps of the run, steps per control tick, steps per log row.

    Returns
    -------
    RefArrays, ndarray of shape (rows, n)
    """
    n = reference.dof
    g = math.gcd(hold, log_every)  # one integration serves both: rows every g steps (and the last)
    table = reference.tabulate(eta0, dt, n_steps, g)
    pose = table[:: hold // g][: n_steps // hold + 1]
    eta_d = table[:: log_every // g]
    if n_steps % log_every:
        eta_d = np.vstack([eta_d, table[-1:]])
    eta_d = eta_d[:, :n]
    arrays = entries.RefArrays(np.zeros(n), np.zeros((0, 4)), np.zeros(0), np.zeros((0, n)),
                               np.ascontiguousarray(pose), np.array(reference.K_p))
    return arrays, np.ascontiguousarray(eta_d)


def _check_compatible(plant: Vehicle, controller: LawController, reference: VelocityReference):
    if controller.model.dof != plant.dof or reference.dof != plant.dof:
        raise ConfigError(
            f"degrees of freedom differ: plant {plant.dof}, controller model {controller.model.dof}, "
            f"reference {reference.dof}"
        )


# ----------------------------------------------------------------------------- RK4 kernel
def simulate_closed_loop(
    plant: Vehicle,
    controller: LawController,
    reference: VelocityReference,
    *,
    t_final: float = 60.0,
    dt: float = 1e-3,
    control_period: float | None = None,
    log_every: int = 1,
    eta0=None,
    nu0=None,
    z0=None,
    metadata: dict | None = None,
    max_log_bytes: float | None = None,
    environment=None,
    actuators=None,
    sensors=None,
    integrator: str = "continuous",
    current_feedforward: bool = False,
    attitude: str = "euler",
    engine: str | None = None,
) -> Result:
    """Simulate the closed loop with fixed-step RK4 in the compiled kernel.

    Parameters
    ----------
    plant : Vehicle
        The simulated vehicle.
    controller : LawController
        E.g. :class:`~quasivel.control.GVCController`; its ``model`` may differ from ``plant``.
    reference : VelocityReference or PoseReference
        Desired velocity nu_d(t); or a pose reference (:mod:`quasivel.guidance`): its reference
        model is tabulated at the control ticks, from rest at the controller's first measurement of
        the pose (``eta0`` without sensors), and the kinematic outer loop turns
        each tick's measured pose into nu_d and nu_d_dot (with the discrete integrator, implied;
        6 DOF with Euler angles or a plane). ``Result.eta_d`` then holds the desired pose.
    t_final, dt : float
        Horizon and RK4 step (s); ``t_final`` must be a whole number of steps.
    control_period : float, optional
        Zero-order-hold period of the control (a multiple of dt); default dt.
    log_every : int
        Log every k-th step (the final state is always logged).
    eta0, nu0, z0 : array_like, optional
        Initial state; zero by default.
    metadata : dict, optional
        Extra entries for ``Result.metadata``.
    max_log_bytes : float, optional
        Limit on the log's memory (bytes); default :func:`log_byte_limit` (``$QUASIVEL_MAX_LOG_BYTES``
        or 2 GiB). The log takes ``(t_final / (dt log_every) + 2) (6n + 2) 8`` bytes.
    environment : Current, optional
        A current (wind for an airship), :class:`quasivel.model.environment.Current`: the plant
        moves in the fluid (Fossen 2011, eq. 10.1). Default: still water.
    actuators : Actuators, optional
        :class:`quasivel.model.thrusters.Actuators`: allocate the law's tau to the plant's
        thrusters, which have their lag, rate limit and bounds; the plant feels ``T f``.
    sensors : Sensors, optional
        :class:`quasivel.model.sensors.Sensors`: the controller reads delayed, biased, noisy
        measurements (implies the discrete integrator).
    integrator : {"continuous", "discrete"}
        ``"continuous"``: z is RK4 state (14); ``"discrete"``: the controller owns z and updates
        ``z_{k+1} = z_k + h (nu_d(t_k) - y_nu,k)`` once per control period h.
    current_feedforward : bool
        The controller uses the known current (``nu_r = nu - nu_c``) in its C_A and D terms.
    attitude : {"euler", "quaternion"}
        The plant's attitude: Euler angles (stops at the pitch singularity) or a unit quaternion
        (``Result.quaternion``; ``Result.eta`` holds the Euler angles computed from it). 6 DOF.
    engine : {"c", "numba"}, optional
        The single-run engine (:mod:`quasivel.engine.run_c`): default ``$QUASIVEL_RUN_ENGINE``,
        else the C run where a C compiler is found, else numba's; ``Result.metadata["engine"]``
        records it.

    Raises
    ------
    ConfigError
        Before any work, if the log would exceed ``max_log_bytes`` (the message gives the
        ``log_every`` that fits) or the run would take more than :data:`MAX_STEPS` steps.
    SimulationError
        If the state or the commanded force becomes non-finite or leaves its
        :class:`DivergenceBounds` (diverged), or the pitch reaches the singularity
        (``|cos theta| <`` :data:`~quasivel.model.kinematics.PITCH_SINGULARITY_MARGIN`); its
        ``time`` and ``quantity`` say when and what, its ``partial`` attribute holds the
        samples logged until then.
    """
    _check_compatible(plant, controller, reference)
    guided = isinstance(reference, PoseReference)
    if guided:
        if reference.plane != getattr(plant, "plane", None) and plant.dof == 3:
            raise ConfigError(f"the pose reference is in the {reference.plane or 'horizontal'} plane, the plant in the "
                              f"{getattr(plant, 'plane', None) or 'horizontal'} plane", key="reference")
        integrator = "discrete"
    n = plant.dof
    n_steps, hold = _steps(t_final, dt, control_period, log_every)
    _check_log_size(t_final, dt, n_steps, log_every, n, log_byte_limit(max_log_bytes))
    if attitude not in structures.ATTITUDES:
        raise ConfigError(f"must be one of {', '.join(structures.ATTITUDES)}, got {attitude!r}", key="attitude")
    if attitude == "quaternion" and n != 6:
        raise ConfigError("quaternion attitude needs a 6-DOF vehicle", key="attitude")
    plane = getattr(plant, "plane", None)
    v = entries.variant(n, plane, attitude)
    x = _initial_state(n, eta0, nu0, z0, check_pitch=v != entries.Q6)
    eta_start = x[:n].copy()  # the initial pose with Euler angles, before a quaternion state replaces them
    bounds = DivergenceBounds.for_loop(plant, controller, reference, x, t_final)
    lim = bounds.kernel_arrays()
    if v == entries.Q6:
        x, lim = structures.quaternion_state(x), structures.quaternion_bounds(lim)
    ne = entries.eta_length(v)
    flags = structures.loop_flags(integrator, current_feedforward, sensors, environment)
    env = structures.env_structure(environment, t_final)
    act = structures.act_structure(plant, actuators, dt)
    sens = structures.sens_structure(sensors, n_steps // hold + 1, n, dt)
    kf = act.T.shape[1]
    info = np.zeros(2)
    K = entries.n_log_samples(n_steps, log_every)
    log_t = np.empty(K)
    log = np.empty((K, entries.log_width(n, ne, kf)))  # rows [x, nu_d, tau_cmd, tau, L, f, f_cmd]
    c_law = controller.kernel_arrays()
    if guided:  # the reference model starts at rest at the controller's first measurement, as on a vehicle
        first = structures.first_measurement(eta_start, sens.noise[0, :n] if sens.noise.shape[0] else None,
                                              v == entries.Q6)
        ref_arrays, eta_d = reference_arrays(reference, first, dt, n_steps, hold, log_every)
    else:
        ref_arrays, eta_d = reference.kernel_arrays(), None
    engine = run_c.engine(engine)
    status, steps, k = kernel_for(n, plane, attitude, structures.features_on(env, act, sens, flags), engine)(
        x, 0.0, float(dt), n_steps, hold, log_every, plant_arrays(plant), c_law,
        structures.law_extras(controller, c_law), env, act, sens, flags, ref_arrays, log_t, log,
        np.zeros(0), False, lim, info,
    )
    meta = {
        "vehicle": plant.name,
        "controller": controller.name,
        "controller_model": controller.model.name,
        "gains": controller.gains,
        "tau_max": None if controller.tau_max is None else controller.tau_max.tolist(),
        "reference": reference.name,
        "dt": dt,
        "t_final": t_final,
        "control_period": hold * dt,
        "log_every": log_every,
        "integrator": "rk4",
        "engine": engine,
        **_plant_decomposition_metadata(plant),
        **_feature_metadata(plant, plane, attitude, flags, environment, actuators, sensors),
        **(metadata or {}),
    }
    log = log[:k]
    col = layout.log_fields(n, ne, kf)
    eta = log[:, col["eta"]]
    quaternion = None
    if v == entries.Q6:
        quaternion = eta[:, 3:7]
        eta = np.column_stack([eta[:, :3], structures.euler_from_quat(quaternion)])
    result = Result(
        t=log_t[:k], eta=eta, nu=log[:, col["nu"]], z=log[:, col["z"]], nu_d=log[:, col["nu_d"]],
        tau_cmd=log[:, col["tau_cmd"]], tau=log[:, col["tau"]], lyapunov=log[:, col["lyapunov"].start],
        metadata=meta, quaternion=quaternion,
        thrust=log[:, col["thrust"]] if kf else None,
        thrust_cmd=log[:, col["thrust_cmd"]] if kf else None,
        eta_d=None if eta_d is None else eta_d[:k],
    )
    if status == entries.OK:
        return result
    t_fail = steps * dt
    if v == entries.Q6:  # name the component in the Euler layout the messages know, or the quaternion's
        q_euler, q_name = structures.quaternion_quantity(int(info[0]))
        if q_name is not None:
            raise SimulationError(f"simulation diverged at t = {t_fail:g} s: {q_name} = {info[1]:.3g}", time=t_fail,
                                  quantity=q_name, partial=result)
        info = np.array([q_euler, info[1]])
    raise SimulationError(_stop_message(status, n, info, t_fail, bounds, log_t[k - 1] if k else None, plane),
                          time=t_fail, quantity=quantity_name(n, int(info[0]), plane), partial=result)


def _feature_metadata(plant, plane, attitude, flags, environment, actuators, sensors) -> dict:
    """The metadata entries of the real-vehicle features that are on (none when all are off)."""
    import dataclasses

    def plain(obj):
        if obj is None:
            return None
        if dataclasses.is_dataclass(obj):
            return {f.name: plain(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
        if isinstance(obj, np.ndarray):
            return obj.tolist()
        if isinstance(obj, (list, tuple)):
            return [plain(o) for o in obj]
        return obj

    meta = {}
    if plane is not None:
        meta["plane"] = plane
    if attitude != "euler":
        meta["attitude"] = attitude
    if flags[0]:
        meta["controller_integrator"] = "discrete"
    if flags[1]:
        meta["current_feedforward"] = True
    if environment is not None:
        meta["environment"] = plain(environment)
    if sensors is not None:
        meta["sensors"] = plain(sensors)
    if actuators is not None:
        meta["actuators"] = plain(actuators)
        T = np.asarray(plant.thruster_matrix, dtype=float)
        meta["thrusters"] = [{"name": th.name, "f_min": th.f_min, "f_max": th.f_max, "column": T[:, i].tolist()}
                             for i, th in enumerate(plant.thrusters)]
    return meta


# ----------------------------------------------------------------------------- solve_ivp oracle
def simulate_ivp(
    plant: Vehicle,
    controller,
    reference: VelocityReference,
    *,
    t_final: float,
    dt: float = 1e-3,
    zoh: bool = True,
    rtol: float = 1e-10,
    atol: float = 1e-12,
    eta0=None,
    nu0=None,
    z0=None,
) -> Result:
    """The closed loop integrated by ``solve_ivp`` (DOP853), for verification.

    Uses the NumPy model (:class:`Vehicle` methods) and the controller's own
    ``__call__`` (for GVC the literal quasi-velocity form (13)), independent of
    the compiled kernel.

    Parameters
    ----------
    plant, controller, reference
        As in :func:`simulate_closed_loop` (a PID, whose memory this path does not model, is refused).
    t_final, dt : float
        Horizon and output / hold interval (s).
    zoh : bool
        True: the control is held over each interval of ``dt`` (each interval
        integrated separately), matching :func:`simulate_closed_loop`; False: continuous control.
    rtol, atol : float
        Tolerances of DOP853.
    eta0, nu0, z0 : array_like, optional
        Initial state; zero by default.

    Raises
    ------
    SimulationError
        Where the pitch reaches the singularity, by the kernel's rule: an interval of dt
        during which a stage of the solver, or its end, has ``|cos theta| <``
        :data:`~quasivel.model.kinematics.PITCH_SINGULARITY_MARGIN` (``partial`` holds the samples
        before it). The divergence bounds of :func:`simulate_closed_loop` are not applied.
    """
    refuse_pose(reference, "simulate_ivp (the verification path)")
    _check_compatible(plant, controller, reference)
    if getattr(controller, "name", "") == "pid":
        raise ConfigError("simulate_ivp does not model a PID's memory and anti-windup; use simulate")
    n = plant.dof
    n_steps, _ = _steps(t_final, dt, None, 1)
    _check_log_size(t_final, dt, n_steps, 1, n, log_byte_limit())
    x = _initial_state(n, eta0, nu0, z0)

    def control(t, x):
        nu_d, nu_d_dot = reference.evaluate_numpy(t)  # the NumPy form, independent of the kernel
        return controller(x[:n], x[n : 2 * n], x[2 * n :], nu_d, nu_d_dot)

    def rhs(t, x, tau):
        eta, nu = x[:n], x[n : 2 * n]
        if n == 6 and _pitch_singular(eta[4]):  # the kernel's rule: no stage inside the margin
            raise _PitchSingularity
        if tau is None:  # continuous control
            tau = control(t, x).tau
        return np.concatenate([J(eta) @ nu, plant.acceleration(eta, nu, tau), reference.evaluate_numpy(t)[0] - nu])

    ts = np.arange(n_steps + 1) * dt
    xs = np.empty((n_steps + 1, 3 * n))
    taus, tau_cmds, Ls = np.empty((n_steps + 1, n)), np.empty((n_steps + 1, n)), np.empty(n_steps + 1)
    xs[0] = x
    stop = None  # (time, rows kept, theta) where the pitch singularity stopped the run, as in the kernel
    intervals = range(n_steps)  # with a hold: one solve per interval of dt
    if not zoh:  # one solve over the horizon; interval by interval only to find where the singularity stops it
        try:
            xs[:] = solve_ivp(rhs, (0.0, ts[-1]), x, method="DOP853", rtol=rtol, atol=atol, t_eval=ts,
                              args=(None,)).y.T
            if n != 6 or not any(_pitch_singular(th) for th in xs[:, 4]):
                intervals = ()
        except _PitchSingularity:
            pass
    for i in intervals:
        tau = None
        if zoh:
            sig = control(ts[i], xs[i])
            taus[i], tau_cmds[i], Ls[i] = sig.tau, sig.tau_cmd, sig.lyapunov
            tau = sig.tau
        try:
            sol = solve_ivp(rhs, (ts[i], ts[i + 1]), xs[i], method="DOP853", rtol=rtol, atol=atol, args=(tau,))
        except _PitchSingularity:
            stop = (ts[i], i + 1, xs[i, 4])
            break
        xs[i + 1] = sol.y[:, -1]
        if n == 6 and _pitch_singular(xs[i + 1, 4]):
            stop = (ts[i + 1], i + 1, xs[i + 1, 4])
            break
    rows = n_steps + 1 if stop is None else stop[1]
    # the control at the samples the loop did not record: all (continuous control), the last (hold, finished)
    pending = range(rows) if not zoh else ([n_steps] if stop is None else [])
    for i in pending:
        sig = control(ts[i], xs[i])
        taus[i], tau_cmds[i], Ls[i] = sig.tau, sig.tau_cmd, sig.lyapunov
    ts = ts[:rows]
    result = Result(
        t=ts, eta=xs[:rows, :n], nu=xs[:rows, n : 2 * n], nu_d=reference.evaluate_numpy(ts)[0], tau=taus[:rows],
        tau_cmd=tau_cmds[:rows], z=xs[:rows, 2 * n :], lyapunov=Ls[:rows],
        metadata={"vehicle": plant.name, "controller": controller.name, "dt": dt, "t_final": t_final,
                  "integrator": "solve_ivp/DOP853", "zoh": zoh, "rtol": rtol, "atol": atol,
                  **_plant_decomposition_metadata(plant)},
    )
    if stop is None:
        return result
    raise SimulationError(_stop_message(entries.SINGULAR, n, (4, stop[2]), stop[0]), time=stop[0],
                          quantity=quantity_name(n, 4), partial=result)


class _PitchSingularity(Exception):
    """Raised inside :func:`simulate_ivp`'s right-hand side at the pitch singularity; never escapes it."""
