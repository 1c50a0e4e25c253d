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
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp
from scipy.linalg import solve_triangular

from . import _kernel
from .controllers.base import LawController
from .errors import ArgumentError, ConfigError, SimulationError
from .kinematics import PITCH_SINGULARITY_MARGIN, J
from .references import VelocityReference
from .vehicle import DOF_LABELS, Vehicle

__all__ = ["Result", "simulate", "simulate_closed_loop", "simulate_ivp", "plant_arrays", "DivergenceBounds",
           "DIVERGENCE_FACTOR", "MAX_STEPS", "MAX_LOG_BYTES", "MAX_LOG_BYTES_ENV", "log_byte_limit", "log_bytes", "quantity_name"]

#: A run has diverged when a speed, an integral z or a commanded force exceeds this many
#: times the scale the scenario sets for it (:class:`DivergenceBounds`).
DIVERGENCE_FACTOR = 1e6
#: Most RK4 steps one run may take (about 1.5 h of computing at 2 million steps/s).
MAX_STEPS = 10**10
#: Default limit on the memory of a run's log (bytes), 2 GiB; see :func:`log_byte_limit`.
MAX_LOG_BYTES = 2 * 2**30
#: Environment variable that overrides :data:`MAX_LOG_BYTES`.
MAX_LOG_BYTES_ENV = "QUASIVEL_MAX_LOG_BYTES"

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
        Scenario, vehicle, controller, gains, dt and the like; a run of :func:`simulate_closed_loop`
        or :func:`simulate_ivp` also records the plant's decomposition (3), ``"plant_Upsilon"`` (n x n)
        and ``"plant_N"`` (n), from which :attr:`quasi_velocity_energy` is computed.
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

    @property
    def has_plant_decomposition(self) -> bool:
        """Whether ``metadata`` holds the plant's ``Upsilon`` and ``N`` (every run of quasivel does)."""
        return "plant_Upsilon" in self.metadata and "plant_N" in self.metadata

    @property
    def quasi_velocity_energy(self) -> np.ndarray:
        """``K_i = 1/2 N_i xi_i^2`` with ``xi = Upsilon^-1 nu`` (3), shape (K, n) (J).

        The kinetic energy carried by each quasi-velocity (Sec. 3.3 point 2 of Herman &
        Adamski 2017), with the PLANT's decomposition ``M = Upsilon^-T N Upsilon^-1``; each row
        sums to the kinetic energy ``1/2 nu^T M nu`` of the plant. Computed from the logged
        ``nu``, so exact at the logged samples.

        Raises
        ------
        ArgumentError
            If ``metadata`` lacks ``"plant_Upsilon"`` or ``"plant_N"`` (a Result built by hand).
        """
        if not self.has_plant_decomposition:
            raise ArgumentError("Result.quasi_velocity_energy: metadata has no 'plant_Upsilon' and 'plant_N' "
                                "(the plant's decomposition (3)); simulate() records them")
        Upsilon = np.asarray(self.metadata["plant_Upsilon"], dtype=float)
        N = np.asarray(self.metadata["plant_N"], dtype=float)
        xi = solve_triangular(Upsilon, self.nu.T, lower=False, unit_diagonal=True).T
        return 0.5 * N * xi * xi

    def columns(self) -> dict[str, np.ndarray]:
        """The trajectory as named columns, in the order of ``trajectory.csv``.

        ``t``, ``eta``, ``nu``, ``nu_d``, applied ``tau``, ``L``, then ``K1..Kn``
        (:attr:`quasi_velocity_energy`) when the plant's decomposition is recorded.
        """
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
        if self.has_plant_decomposition:
            K = self.quasi_velocity_energy
            for i in range(n):
                cols[f"K{i + 1}"] = K[:, i]
        return cols

    def to_csv(self, path) -> Path:
        """Write the trajectory (header ``t,x,...,L,K1,...,Kn``; tau applied) to a CSV file.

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


def _plant_decomposition_metadata(plant: Vehicle) -> dict:
    """``{"plant_Upsilon": ..., "plant_N": ...}``, the plant's decomposition (3) as lists, for ``Result.metadata``.

    Parameters
    ----------
    plant : Vehicle
        The simulated vehicle.
    """
    return {"plant_Upsilon": plant.Upsilon.tolist(), "plant_N": plant.N.tolist()}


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


def _initial_state(n: int, eta0, nu0, z0) -> np.ndarray:
    x = np.zeros(3 * n)
    for k, (key, v) in enumerate((("eta0", eta0), ("nu0", nu0), ("z0", z0))):
        if v is None:
            continue
        a = np.array(v, dtype=float)
        if a.shape != (n,) or not np.all(np.isfinite(a)):
            raise ConfigError(f"must be {n} finite numbers, got {v!r}", key=key)
        x[k * n : (k + 1) * n] = a
    if n == 6 and _pitch_singular(x[4]):
        raise ConfigError(f"initial pitch theta = {math.degrees(x[4]):.6g} deg is at the Euler-angle singularity "
                          f"(|cos theta| < {PITCH_SINGULARITY_MARGIN:g}, within "
                          f"{90 - math.degrees(math.acos(PITCH_SINGULARITY_MARGIN)):.2g} deg of +-90 deg)",
                          key="eta0")
    return x


def _pitch_singular(theta: float) -> bool:
    """The one rule for the pitch singularity of J(eta): ``|cos(theta)| < PITCH_SINGULARITY_MARGIN``."""
    return abs(math.cos(theta)) < PITCH_SINGULARITY_MARGIN


def _format_bytes(b: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if b < 1024 or unit == "PiB":
            return f"{b:.3g} {unit}"
        b /= 1024


def log_byte_limit(value: float | None = None) -> int:
    """The memory limit (bytes) on a run's log: ``value``, else ``$QUASIVEL_MAX_LOG_BYTES``, else 2 GiB.

    Parameters
    ----------
    value : float, optional
        An explicit limit in bytes (> 0).

    Raises
    ------
    ConfigError
        If the value or the environment variable is not a number > 0.
    """
    source, key, raw = None, "max_log_bytes", value
    if value is None:
        raw = os.environ.get(MAX_LOG_BYTES_ENV)
        if raw is None or not raw.strip():
            return MAX_LOG_BYTES
        source, key = f"environment variable {MAX_LOG_BYTES_ENV}", None
    try:
        limit = float(raw)
    except (TypeError, ValueError):
        limit = math.nan
    if isinstance(raw, bool) or not (math.isfinite(limit) and limit > 0):
        raise ConfigError(f"must be a number of bytes > 0, got {raw!r}", source=source, key=key)
    return int(limit)


def log_bytes(n_steps: int, log_every: int, dof: int) -> int:
    """Memory (bytes) of the log of a run of ``n_steps`` steps logged every ``log_every`` steps.

    Parameters
    ----------
    n_steps : int
        RK4 steps of the run.
    log_every : int
        Steps between logged samples (the final state is always logged).
    dof : int
        Degrees of freedom n; a sample holds t and ``[eta, nu, z, nu_d, tau_cmd, tau, L]`` (6n + 2 doubles).
    """
    return _kernel.n_log_samples(n_steps, log_every) * 8 * (6 * dof + 2)


def _check_log_size(t_final: float, dt: float, n_steps: int, log_every: int, n: int, limit: int):
    need = log_bytes(n_steps, log_every, n)
    if need <= limit:
        return
    rows = limit // (8 * (6 * n + 2))
    k = max(1, -(-n_steps // (rows - 1))) if rows >= 2 else n_steps
    raise ConfigError(
        f"the log of t_final = {t_final:g} s at dt = {dt:g} s every {log_every} step(s) would take "
        f"{_format_bytes(need)}, more than the limit {_format_bytes(limit)} (max_log_bytes, ${MAX_LOG_BYTES_ENV}): "
        f"log every {k} steps or more (log_every, --log-every {k})")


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


@dataclass(frozen=True, eq=False)
class DivergenceBounds:
    """When a run counts as diverged: a speed, integral or commanded force beyond these bounds.

    The scale of each axis i comes from the scenario: ``S_i = max(1, sup_t |nu_d_i(t)| + |nu0_i|)``
    (m/s or rad/s; the supremum is the bound ``|offset| + sum |A| + max |pwl|`` of the
    reference), and the force that moves the plant at that scale,
    ``F_i = sum_j |M_ij| (S_j / 1 s + sup |nu_d_dot_j|) + (|D_lin_ij| + |D_quad_ij| S_j) S_j + W + B``
    (N or N m). With f = :data:`DIVERGENCE_FACTOR` = 1e6 the bounds are ``|nu_i| <= f S_i``,
    ``|z_i| <= |z0_i| + f S_i max(t_final, 1 s)`` and ``|tau_cmd_i| <= f max(F_i, tau_max_i)``;
    eta is only required to be finite (its rate J(eta) nu is bounded through nu, and
    angles may wind). No physical run comes near them; a numerically unstable one (a
    step too large for the gains) crosses them long before it overflows.

    Attributes
    ----------
    nu, z, tau_cmd : ndarray, shape (n,)
        Bounds on ``|nu_i|`` (m/s, rad/s), ``|z_i|`` (m, rad) and ``|tau_cmd_i|`` (N, N m).
    """

    nu: np.ndarray
    z: np.ndarray
    tau_cmd: np.ndarray

    @classmethod
    def for_loop(cls, plant: Vehicle, controller: LawController, reference: VelocityReference, x0,
                 t_final: float) -> "DivergenceBounds":
        """The bounds of one closed loop.

        Parameters
        ----------
        plant, controller, reference
            As in :func:`simulate_closed_loop`.
        x0 : array_like, shape (3n,)
            Initial state ``[eta0, nu0, z0]``.
        t_final : float
            Horizon (s).
        """
        return cls._of(plant, controller.tau_max, _reference_bounds(reference), x0, t_final)

    @classmethod
    def for_batch(cls, plants, controllers, reference: VelocityReference, x0, t_final: float) -> np.ndarray:
        """The stopping rules of a batch of closed loops, one row of :meth:`kernel_arrays` per run.

        Computed once per distinct (plant, tau_max) pair: batches repeat plants.

        Parameters
        ----------
        plants, controllers : sequence
            One plant and one controller per run.
        reference : VelocityReference
            Shared by all runs.
        x0 : array_like, shape (3n,)
            Initial state, shared.
        t_final : float
            Horizon (s).
        """
        ref, rows, done = _reference_bounds(reference), [], {}
        for p, c in zip(plants, controllers):
            key = (id(p), None if c.tau_max is None else np.asarray(c.tau_max, dtype=float).tobytes())
            if key not in done:
                done[key] = cls._of(p, c.tau_max, ref, x0, t_final).kernel_arrays()
            rows.append(done[key])
        return np.stack(rows)

    @classmethod
    def _of(cls, plant: Vehicle, tau_max, ref: tuple, x0, t_final: float) -> "DivergenceBounds":
        n = plant.dof
        x0 = np.asarray(x0, dtype=float)
        v_ref, a_ref = ref
        S = np.maximum(1.0, v_ref + np.abs(x0[n : 2 * n]))
        F = (np.abs(plant.M) @ (S + a_ref) + (np.abs(plant.linear_damping) + np.abs(plant.quadratic_damping) * S) @ S
             + abs(plant.weight) + abs(plant.buoyancy))
        tau_max = np.zeros(n) if tau_max is None else np.asarray(tau_max, dtype=float)
        f = DIVERGENCE_FACTOR
        return cls(nu=f * S, z=np.abs(x0[2 * n :]) + f * S * max(float(t_final), 1.0), tau_cmd=f * np.maximum(F, tau_max))

    def kernel_arrays(self) -> np.ndarray:
        """The stopping rule ``lim`` of :mod:`quasivel._kernel` (bounds, then the pitch margin)."""
        n = self.nu.size
        return np.concatenate([np.full(n, sys.float_info.max), self.nu, self.z, self.tau_cmd,
                               [PITCH_SINGULARITY_MARGIN]])

    def bound(self, q: int) -> float:
        """The bound on quantity q (kernel numbering: index into ``[eta, nu, z]``, then ``3n + i`` for tau_cmd).

        Parameters
        ----------
        q : int
            The quantity, 0 <= q < 4n.
        """
        return float(self.kernel_arrays()[q])


def _reference_bounds(reference: VelocityReference) -> tuple[np.ndarray, np.ndarray]:
    """Upper bounds of ``|nu_d_i(t)|`` and ``|nu_d_dot_i(t)|`` over all t, from the reference's parts."""
    ref = reference.kernel_arrays()
    n = ref.offset.size
    axes = ref.terms[:, 0].astype(int)
    v_ref, a_ref = np.abs(ref.offset).astype(float), np.zeros(n)
    np.add.at(v_ref, axes, np.abs(ref.terms[:, 1]))
    np.add.at(a_ref, axes, np.abs(ref.terms[:, 1] * ref.terms[:, 2]))
    if ref.times.size:
        v_ref += np.max(np.abs(ref.values), axis=0)
    if ref.times.size > 1:
        a_ref += np.max(np.abs(np.diff(ref.values, axis=0) / np.diff(ref.times)[:, None]), axis=0)
    return v_ref, a_ref


def quantity_name(n: int, q: int) -> str:
    """Name of a state component or commanded force, e.g. ``"nu[2] (w)"`` or ``"tau_cmd[0] (X)"``.

    Parameters
    ----------
    n : int
        Degrees of freedom.
    q : int
        Index into ``[eta, nu, z]`` (0 to 3n - 1), or ``3n + i`` for ``tau_cmd[i]``: the
        numbering of the kernel's ``info`` (:mod:`quasivel._kernel`).
    """
    block, i = divmod(int(q), n)
    if block == 0:
        return f"eta[{i}] ({_ETA_LABELS[n][i]})"
    if block == 1:
        return f"nu[{i}] ({DOF_LABELS[n][i]})"
    if block == 2:
        return f"z[{i}] (integral of {DOF_LABELS[n][i]} error)"
    return f"tau_cmd[{i}] ({_TAU_LABELS[n][i]})"


def _unit(n: int, q: int) -> str:
    block, i = divmod(int(q), n)
    linear = i < (3 if n == 6 else 2)
    return {0: ("m", "rad"), 1: ("m/s", "rad/s"), 2: ("m", "rad"), 3: ("N", "N m")}[block][0 if linear else 1]


def _stop_message(status: int, n: int, info, time: float, bounds: DivergenceBounds | None = None,
                 last: float | None = None) -> str:
    """The one-line reason a run stopped.

    Parameters
    ----------
    status : int
        The kernel's status code (not OK).
    n : int
        Degrees of freedom.
    info : sequence of 2 floats
        The kernel's ``[quantity, value]``.
    time : float
        Time of the stop (s).
    bounds : DivergenceBounds, optional
        The run's bounds, quoted for a run beyond them.
    last : float, optional
        Time of the last logged sample (s).
    """
    q, value = int(info[0]), float(info[1])
    name, unit = quantity_name(n, q), _unit(n, q)
    at = f"at t = {time:.6g} s: "
    logged = f"last logged sample t = {last:.6g} s" if last is not None else ""
    if status == _kernel.SINGULAR:
        margin = 90.0 - math.degrees(math.acos(PITCH_SINGULARITY_MARGIN))
        return (f"simulation stopped {at}pitch theta reached the singularity of the zyx Euler angles in J(eta) (2) "
                f"(|cos theta| < {PITCH_SINGULARITY_MARGIN:g}, within {margin:.2g} deg of +-90 deg; "
                f"theta = {math.degrees(value):.6g} deg at t)")
    if status == _kernel.NONFINITE:
        return f"simulation diverged {at}{name} is not finite" + (f" ({logged})" if logged else "")
    bound = f" {bounds.bound(q):.3g} {unit}" if bounds is not None else ""
    factor = f"{DIVERGENCE_FACTOR:.0e}".replace("e+0", "e")
    return (f"simulation diverged {at}{name} = {value:.3g} {unit} is beyond the divergence bound{bound} "
            f"({factor} x the scenario's scale, docs/limits.md" + (f"; {logged})" if logged else ")"))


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
    max_log_bytes : float, optional
        Limit on the log's memory (bytes); default :func:`log_byte_limit` (``$QUASIVEL_MAX_LOG_BYTES``
        or 2 GiB). The log takes ``(t_final / (dt log_every) + 2) (6n + 2) 8`` bytes.

    Raises
    ------
    ConfigError
        Before any work, if the log would exceed ``max_log_bytes`` (the message gives the
        ``log_every`` that fits) or the run would take more than :data:`MAX_STEPS` steps.
    SimulationError
        If the state or the commanded force becomes non-finite or leaves its
        :class:`DivergenceBounds` (diverged), or the pitch reaches the singularity
        (``|cos theta| <`` :data:`~quasivel.kinematics.PITCH_SINGULARITY_MARGIN`); its
        ``time`` and ``quantity`` say when and what, its ``partial`` attribute holds the
        samples logged until then.
    """
    _check_compatible(plant, controller, reference)
    n = plant.dof
    n_steps, hold = _steps(t_final, dt, control_period, log_every)
    _check_log_size(t_final, dt, n_steps, log_every, n, log_byte_limit(max_log_bytes))
    x = _initial_state(n, eta0, nu0, z0)
    bounds = DivergenceBounds.for_loop(plant, controller, reference, x, t_final)
    info = np.zeros(2)
    K = _kernel.n_log_samples(n_steps, log_every)
    log_t = np.empty(K)
    log = np.empty((K, 6 * n + 1))  # rows [eta, nu, z, nu_d, tau_cmd, tau, L]
    status, steps, k = kernel_for(n)(
        x, 0.0, float(dt), n_steps, hold, log_every, plant_arrays(plant), controller.kernel_arrays(),
        reference.kernel_arrays(), log_t, log, np.zeros(0), False, bounds.kernel_arrays(), info,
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
        **_plant_decomposition_metadata(plant),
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
    raise SimulationError(_stop_message(status, n, info, t_fail, bounds, log_t[k - 1] if k else None),
                          time=t_fail, quantity=quantity_name(n, int(info[0])), partial=result)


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

    Raises
    ------
    SimulationError
        Where the pitch reaches the singularity, by the kernel's rule: an interval of dt
        during which a stage of the solver, or its end, has ``|cos theta| <``
        :data:`~quasivel.kinematics.PITCH_SINGULARITY_MARGIN` (``partial`` holds the samples
        before it). The divergence bounds of :func:`simulate_closed_loop` are not applied.
    """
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
    raise SimulationError(_stop_message(_kernel.SINGULAR, n, (4, stop[2]), stop[0]), time=stop[0],
                          quantity=quantity_name(n, 4), partial=result)


class _PitchSingularity(Exception):
    """Raised inside :func:`simulate_ivp`'s right-hand side at the pitch singularity; never escapes it."""
