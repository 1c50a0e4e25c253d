"""When a run is refused or stopped: the step limit, the log's memory, the pitch singularity, divergence.

Before any work, a run longer than :data:`MAX_STEPS` steps or whose log would take
more than :func:`log_byte_limit` bytes is refused; while it runs, the compiled kernel
(:mod:`quasivel.engine._kernel`) stops it where the pitch reaches the singularity of J(eta)
(``|cos theta| <`` :data:`~quasivel.model.kinematics.PITCH_SINGULARITY_MARGIN`) or a speed,
integral or commanded force leaves its :class:`DivergenceBounds`, and
:func:`quantity_name` names what stopped it. The limits are documented in
``docs/limits.md``; :mod:`quasivel.sim.simulate` re-exports everything public here.
"""

from __future__ import annotations

import math
import os
import sys
from dataclasses import dataclass

import numpy as np

from ..engine import entries
from ..control.base import LawController
from ..errors import ConfigError
from ..model.kinematics import PITCH_SINGULARITY_MARGIN
from ..guidance.references import PoseReference
from .references import VelocityReference
from .result import signal_labels
from ..model.vehicle import Vehicle

__all__ = ["DivergenceBounds", "DIVERGENCE_FACTOR", "MAX_STEPS", "MAX_LOG_BYTES", "MAX_LOG_BYTES_ENV",
           "log_byte_limit", "log_bytes", "quantity_name"]

#: A run has diverged when a speed, an integral z or a commanded force exceeds this many
#: times the scale the scenario sets for it (:class:`DivergenceBounds`).
DIVERGENCE_FACTOR = 1e6
#: Most RK4 steps one run may take (about 1.5 h of computing at 2 million steps/s).
MAX_STEPS = 10**10
#: Default limit on the memory of a run's log (bytes), 2 GiB; see :func:`log_byte_limit`.
MAX_LOG_BYTES = 2 * 2**30
#: Environment variable that overrides :data:`MAX_LOG_BYTES`.
MAX_LOG_BYTES_ENV = "QUASIVEL_MAX_LOG_BYTES"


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
    return entries.n_log_samples(n_steps, log_every) * 8 * (6 * dof + 2)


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
            As in :func:`~quasivel.sim.simulate.simulate_closed_loop`.
        x0 : array_like, shape (3n,)
            Initial state ``[eta0, nu0, z0]``.
        t_final : float
            Horizon (s).
        """
        return cls._of(plant, controller.tau_max, _reference_bounds(reference, np.asarray(x0)[: plant.dof], t_final),
                       x0, t_final)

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
        """The stopping rule ``lim`` of :mod:`quasivel.engine._kernel` (bounds, then the pitch margin)."""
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


def _reference_bounds(reference, eta0=None, t_final: float = 60.0) -> tuple[np.ndarray, np.ndarray]:
    """Upper bounds of ``|nu_d_i(t)|`` and ``|nu_d_dot_i(t)|`` over all t, from the reference's parts.

    For a pose reference (:class:`~quasivel.guidance.PoseReference`) the scale of the outer loop's
    nu_d: the feed-forward ``J^-1 eta_d_dot`` plus ``K_p`` times the distance from ``eta0`` to the
    farthest target, and ``K_p`` times that for nu_d_dot.
    """
    if isinstance(reference, PoseReference):
        eta0 = np.zeros(reference.dof) if eta0 is None else np.asarray(eta0, dtype=float)
        ff = np.max(np.abs(reference.feedforward(eta0, t_final)), axis=0)
        span = np.max(np.abs(reference.target_from(eta0, reference.times) - eta0), axis=0)
        v_ref = ff + reference.K_p * np.max(span[: 3 if reference.dof == 6 else 2]) + reference.K_p * np.pi
        return v_ref, reference.K_p * v_ref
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


def quantity_name(n: int, q: int, plane: str | None = None) -> str:
    """Name of a state component or commanded force, e.g. ``"nu[2] (w)"`` or ``"tau_cmd[0] (X)"``.

    Parameters
    ----------
    n : int
        Degrees of freedom.
    q : int
        Index into ``[eta, nu, z]`` (0 to 3n - 1), or ``3n + i`` for ``tau_cmd[i]``: the
        numbering of the kernel's ``info`` (:mod:`quasivel.engine._kernel`).
    plane : str, optional
        ``"vertical"`` for a 3-DOF vertical-plane vehicle (``nu[1] (w)``, not ``(v)``).
    """
    labels = signal_labels(n, plane)
    block, i = divmod(int(q), n)
    if block == 0:
        return f"eta[{i}] ({labels['eta'][i]})"
    if block == 1:
        return f"nu[{i}] ({labels['nu'][i]})"
    if block == 2:
        return f"z[{i}] (integral of {labels['nu'][i]} error)"
    return f"tau_cmd[{i}] ({labels['tau'][i]})"


def _unit(n: int, q: int) -> str:
    block, i = divmod(int(q), n)
    linear = i < (3 if n == 6 else 2)
    return {0: ("m", "rad"), 1: ("m/s", "rad/s"), 2: ("m", "rad"), 3: ("N", "N m")}[block][0 if linear else 1]


def _stop_message(status: int, n: int, info, time: float, bounds: DivergenceBounds | None = None,
                 last: float | None = None, plane: str | None = None) -> str:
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
    plane : str, optional
        The 3-DOF vehicle's plane (names its components).
    """
    q, value = int(info[0]), float(info[1])
    name, unit = quantity_name(n, q, plane), _unit(n, q)
    at = f"at t = {time:.6g} s: "
    logged = f"last logged sample t = {last:.6g} s" if last is not None else ""
    if status == entries.SINGULAR:
        margin = 90.0 - math.degrees(math.acos(PITCH_SINGULARITY_MARGIN))
        return (f"simulation stopped {at}pitch theta reached the singularity of the zyx Euler angles in J(eta) (2) "
                f"(|cos theta| < {PITCH_SINGULARITY_MARGIN:g}, within {margin:.2g} deg of +-90 deg; "
                f"theta = {math.degrees(value):.6g} deg at t)")
    if status == entries.NONFINITE:
        return f"simulation diverged {at}{name} is not finite" + (f" ({logged})" if logged else "")
    bound = f" {bounds.bound(q):.3g} {unit}" if bounds is not None else ""
    factor = f"{DIVERGENCE_FACTOR:.0e}".replace("e+0", "e")
    return (f"simulation diverged {at}{name} = {value:.3g} {unit} is beyond the divergence bound{bound} "
            f"({factor} x the scenario's scale, docs/limits.md" + (f"; {logged})" if logged else ")"))
