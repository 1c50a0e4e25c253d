"""The closed loop: plant (1)-(2), a controller of the family (28), a desired velocity.

:func:`simulate` integrates the closed-loop state ``x = [eta, nu, z]`` with the
classical fixed-step RK4 scheme in a compiled kernel (:mod:`quasivel._kernel`);
the control is computed at the start of each control period and held over it
(zero-order hold). :func:`simulate_ivp` is the verification path: the same
closed loop written with the NumPy model and the literal controller (13),
integrated by ``scipy.integrate.solve_ivp`` (DOP853) at tight tolerances.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

from . import _kernel
from .controllers.base import LawController
from .errors import ConfigError, SimulationError
from .kinematics import PITCH_SINGULARITY_MARGIN, J
from .references import VelocityReference
from .vehicle import DOF_LABELS, Vehicle

__all__ = ["Result", "simulate", "simulate_closed_loop", "simulate_ivp", "plant_arrays"]

_ETA_LABELS = {6: ("x", "y", "z", "phi", "theta", "psi"), 3: ("x", "y", "psi")}
_TAU_LABELS = {6: ("X", "Y", "Z", "K", "M", "N"), 3: ("X", "Y", "N")}


@dataclass(frozen=True, eq=False)
class Result:
    """Logged closed-loop trajectory, SI units, one row per sample.

    Attributes
    ----------
    t : ndarray, shape (K,)
        Time (s).
    eta : ndarray, shape (K, n)
        Position and Euler angles (m, rad).
    nu, nu_d : ndarray, shape (K, n)
        Body velocity and desired velocity (m/s, rad/s).
    tau, tau_cmd : ndarray, shape (K, n)
        Applied and commanded (before saturation) generalized forces (N, N m),
        held from each sample's time.
    z : ndarray, shape (K, n)
        Integral (14) of the velocity error.
    lyapunov : ndarray, shape (K,)
        L of (20)/(30) with the controller's model (J).
    metadata : dict
        Scenario, vehicle, controller, gains, dt and the like.
    """

    t: np.ndarray
    eta: np.ndarray
    nu: np.ndarray
    nu_d: np.ndarray
    tau: np.ndarray
    tau_cmd: np.ndarray
    z: np.ndarray
    lyapunov: np.ndarray
    metadata: dict = field(default_factory=dict)

    @property
    def dof(self) -> int:
        return self.nu.shape[1]

    @property
    def labels(self) -> tuple[str, ...]:
        """Names of the velocity components."""
        return DOF_LABELS[self.dof]

    @property
    def error(self) -> np.ndarray:
        """Velocity error ``nu~ = nu_d - nu`` (the paper's Delta nu)."""
        return self.nu_d - self.nu

    def columns(self) -> dict[str, np.ndarray]:
        """The trajectory as named columns, in the order of ``trajectory.csv``."""
        n = self.dof
        cols = {"t": self.t}
        for i, k in enumerate(_ETA_LABELS[n]):
            cols[k] = self.eta[:, i]
        for i, k in enumerate(DOF_LABELS[n]):
            cols[k] = self.nu[:, i]
        for i, k in enumerate(DOF_LABELS[n]):
            cols[f"{k}_d"] = self.nu_d[:, i]
        for i, k in enumerate(_TAU_LABELS[n]):
            cols[k] = self.tau[:, i]
        cols["L"] = self.lyapunov
        return cols

    def to_csv(self, path) -> Path:
        """Write the trajectory (header ``t,x,...,L``; tau applied) to a CSV file.

        Numbers are written in their shortest round-trip form (reading them back
        gives the same doubles), by Apache Arrow's C++ CSV writer.

        Parameters
        ----------
        path : str or Path
            The CSV file (overwritten).
        """
        import pyarrow as pa
        import pyarrow.csv as pacsv

        path = Path(path)
        cols = self.columns()
        with open(path, "wb") as f:
            f.write((",".join(cols) + "\n").encode())
            pacsv.write_csv(pa.table({k: np.ascontiguousarray(v) for k, v in cols.items()}), f,
                            pacsv.WriteOptions(include_header=False))
        return path

    def to_json(self, path) -> Path:
        """Write metadata and all logged arrays to a JSON file.

        Parameters
        ----------
        path : str or Path
            The JSON file (overwritten).
        """
        path = Path(path)
        doc = {
            "metadata": self.metadata,
            "t": self.t.tolist(),
            **{k: getattr(self, k).tolist() for k in ("eta", "nu", "nu_d", "tau", "tau_cmd", "z", "lyapunov")},
        }
        path.write_text(json.dumps(doc))
        return path

    def truncated(self, k: int) -> "Result":
        """The first k samples.

        Parameters
        ----------
        k : int
            Number of samples kept (recorded as ``metadata["truncated_at_sample"]``).
        """
        arrays = {a: getattr(self, a)[:k] for a in ("t", "eta", "nu", "nu_d", "tau", "tau_cmd", "z", "lyapunov")}
        return Result(**arrays, metadata={**self.metadata, "truncated_at_sample": k})


# ----------------------------------------------------------------------------- options
def _steps(t_final: float, dt: float, control_period: float | None, log_every: int) -> tuple[int, int]:
    for key, v in (("dt", dt), ("t_final", t_final)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ConfigError(f"must be a finite number > 0 s, got {v!r}", key=key)
    n_steps = round(t_final / dt)
    if abs(n_steps * dt - t_final) > 1e-9 * max(1.0, t_final):
        raise ConfigError(f"t_final = {t_final:g} s is not a whole number of steps dt = {dt:g} s", key="t_final")
    hold = 1
    if control_period is not None:
        hold = round(control_period / dt)
        if hold < 1 or abs(hold * dt - control_period) > 1e-9 * control_period:
            raise ConfigError(f"must be a whole multiple of dt = {dt:g} s, got {control_period!r}",
                              key="control_period")
    if not (isinstance(log_every, int) and log_every >= 1):
        raise ConfigError(f"must be an integer >= 1, got {log_every!r}", key="log_every")
    return n_steps, hold


def _initial_state(n: int, eta0, nu0, z0) -> np.ndarray:
    x = np.zeros(3 * n)
    for k, (key, v) in enumerate((("eta0", eta0), ("nu0", nu0), ("z0", z0))):
        if v is None:
            continue
        a = np.array(v, dtype=float)
        if a.shape != (n,) or not np.all(np.isfinite(a)):
            raise ConfigError(f"must be {n} finite numbers, got {v!r}", key=key)
        x[k * n : (k + 1) * n] = a
    if n == 6 and abs(math.cos(x[4])) < PITCH_SINGULARITY_MARGIN:
        raise ConfigError("initial pitch is at the Euler-angle singularity theta = +-90 deg", key="eta0")
    return x


def plant_arrays(plant: Vehicle) -> np.ndarray:
    """The plant's constants as the flat array of :mod:`quasivel._kernel` (``plant_size(n)`` entries).

    Parameters
    ----------
    plant : Vehicle
        The simulated vehicle.
    """
    return np.concatenate([
        plant.M.ravel(), plant.M_inv.ravel(), plant.linear_damping.ravel(), plant.quadratic_damping.ravel(),
        [plant.weight, plant.buoyancy], plant.r_g, plant.r_b,
    ])


def kernel_for(n: int):
    """The compiled closed-loop entry point for n degrees of freedom (compiled on first use)."""
    return _kernel.run6 if n == 6 else _kernel.run3


def _state_name(n: int, j: int) -> str:
    block, i = divmod(j, n)
    if block == 0:
        return f"eta[{i}] ({_ETA_LABELS[n][i]})"
    if block == 1:
        return f"nu[{i}] ({DOF_LABELS[n][i]})"
    return f"z[{i}] (integral of {DOF_LABELS[n][i]} error)"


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
) -> Result:
    """Simulate the closed loop with fixed-step RK4 in the compiled kernel.

    Parameters
    ----------
    plant : Vehicle
        The simulated vehicle.
    controller : LawController
        E.g. :class:`~quasivel.controllers.GVCController`; its ``model`` may differ from ``plant``.
    reference : VelocityReference
        Desired velocity nu_d(t).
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

    Raises
    ------
    SimulationError
        If the state becomes non-finite or the pitch reaches +-90 deg; its
        ``partial`` attribute holds the samples logged until then.
    """
    _check_compatible(plant, controller, reference)
    n = plant.dof
    n_steps, hold = _steps(t_final, dt, control_period, log_every)
    x = _initial_state(n, eta0, nu0, z0)
    K = _kernel.n_log_samples(n_steps, log_every)
    log_t = np.empty(K)
    log = np.empty((K, 6 * n + 1))  # rows [eta, nu, z, nu_d, tau_cmd, tau, L]
    status, steps, k = kernel_for(n)(
        x, 0.0, float(dt), n_steps, hold, log_every, plant_arrays(plant), controller.kernel_arrays(),
        reference.kernel_arrays(), log_t, log, np.zeros(0), False,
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
        **(metadata or {}),
    }
    log = log[:k]
    result = Result(
        t=log_t[:k], eta=log[:, :n], nu=log[:, n : 2 * n], z=log[:, 2 * n : 3 * n], nu_d=log[:, 3 * n : 4 * n],
        tau_cmd=log[:, 4 * n : 5 * n], tau=log[:, 5 * n : 6 * n], lyapunov=log[:, 6 * n], metadata=meta,
    )
    if status == _kernel.OK:
        return result
    t_fail = steps * dt
    if status == _kernel.SINGULAR:
        raise SimulationError(
            f"simulation stopped at t = {t_fail:.6g} s: pitch theta reached +-90 deg, the singularity of the "
            "zyx Euler angles in J(eta) (2)",
            time=t_fail, quantity="eta[4] (theta)", partial=result,
        )
    bad = [j for j in range(3 * n) if not math.isfinite(x[j])]
    quantity = _state_name(n, bad[0]) if bad else "state"
    raise SimulationError(
        f"simulation diverged at t = {t_fail:.6g} s: {quantity} is not finite "
        f"(last logged sample t = {log_t[k - 1] if k else 0.0:.6g} s)",
        time=t_fail, quantity=quantity, partial=result,
    )


def simulate(scenario_or_plant, controller=None, reference=None, **options) -> Result:
    """Simulate a scenario, or a plant with a controller and a reference.

    Parameters
    ----------
    scenario_or_plant : Scenario, str, Path or Vehicle
        ``simulate(scenario, dt=..., t_final=...)`` runs a :class:`~quasivel.scenarios.Scenario`
        (or its name or path) with optional overrides; ``simulate(plant, controller,
        reference, **options)`` is :func:`simulate_closed_loop`.
    controller, reference : optional
        With a plant: the controller and the desired velocity.
    **options
        Overrides (scenario) or keywords of :func:`simulate_closed_loop` (plant).
    """
    if isinstance(scenario_or_plant, Vehicle):
        if controller is None or reference is None:
            raise TypeError("simulate(plant, controller, reference, ...) needs a controller and a reference")
        return simulate_closed_loop(scenario_or_plant, controller, reference, **options)
    from .scenarios import Scenario, load_scenario

    if controller is not None or reference is not None:
        raise TypeError("simulate(scenario, **overrides) takes no controller or reference")
    scenario = scenario_or_plant if isinstance(scenario_or_plant, Scenario) else load_scenario(scenario_or_plant)
    return scenario.simulate(**options)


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
    """
    _check_compatible(plant, controller, reference)
    if getattr(controller, "name", "") == "pid":
        raise ConfigError("simulate_ivp does not model a PID's memory and anti-windup; use simulate")
    n = plant.dof
    n_steps, _ = _steps(t_final, dt, None, 1)
    x = _initial_state(n, eta0, nu0, z0)

    def control(t, x):
        nu_d, nu_d_dot = reference.evaluate(t)
        return controller(x[:n], x[n : 2 * n], x[2 * n :], nu_d, nu_d_dot)

    def rhs(t, x, tau):
        eta, nu = x[:n], x[n : 2 * n]
        return np.concatenate([J(eta) @ nu, plant.acceleration(eta, nu, tau), reference(t) - nu])

    ts = np.arange(n_steps + 1) * dt
    xs = np.empty((n_steps + 1, 3 * n))
    taus, tau_cmds, Ls = np.empty((n_steps + 1, n)), np.empty((n_steps + 1, n)), np.empty(n_steps + 1)
    xs[0] = x
    if zoh:
        for i in range(n_steps):
            sig = control(ts[i], xs[i])
            taus[i], tau_cmds[i], Ls[i] = sig.tau, sig.tau_cmd, sig.lyapunov
            sol = solve_ivp(rhs, (ts[i], ts[i + 1]), xs[i], method="DOP853", rtol=rtol, atol=atol, args=(sig.tau,))
            xs[i + 1] = sol.y[:, -1]
    else:
        sol = solve_ivp(lambda t, x: rhs(t, x, control(t, x).tau), (0.0, ts[-1]), x, method="DOP853",
                        rtol=rtol, atol=atol, t_eval=ts, dense_output=False)
        xs[:] = sol.y.T
    for i in range(n_steps + 1) if not zoh else [n_steps]:
        sig = control(ts[i], xs[i])
        taus[i], tau_cmds[i], Ls[i] = sig.tau, sig.tau_cmd, sig.lyapunov
    return Result(
        t=ts, eta=xs[:, :n], nu=xs[:, n : 2 * n], nu_d=reference(ts), tau=taus, tau_cmd=tau_cmds,
        z=xs[:, 2 * n :], lyapunov=Ls,
        metadata={"vehicle": plant.name, "controller": controller.name, "dt": dt, "t_final": t_final,
                  "integrator": "solve_ivp/DOP853", "zoh": zoh, "rtol": rtol, "atol": atol},
    )
