"""The logged trajectory of a closed-loop run, :class:`Result`, and its CSV, JSON and energy forms.

Every run of :mod:`quasivel.sim.simulate` (and a re-run of a sweep) returns one; the
plant's decomposition (3) in its metadata gives the kinetic energy of each
quasi-velocity (Sec. 3.3 of Herman & Adamski 2017).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.linalg import solve_triangular

from ..errors import ArgumentError
from ..model.vehicle import DOF_LABELS, Vehicle

__all__ = ["Result", "ARRAYS", "OPTIONAL_ARRAYS", "SATURATION_TOLERANCE"]

_ETA_LABELS = {6: ("x", "y", "z", "phi", "theta", "psi"), 3: ("x", "y", "psi")}
_TAU_LABELS = {6: ("X", "Y", "Z", "K", "M", "N"), 3: ("X", "Y", "N")}
#: Names in the vertical plane (``metadata["plane"] == "vertical"``): surge, heave, pitch.
_VERTICAL_LABELS = {"eta": ("x", "z", "theta"), "nu": ("u", "w", "q"), "tau": ("X", "Z", "M")}


def signal_labels(n: int, plane: str | None = None) -> dict[str, tuple[str, ...]]:
    """Names of the components of ``eta``, ``nu`` and ``tau`` for n DOF (``x, z, theta`` ... in the vertical plane).

    Parameters
    ----------
    n : {6, 3}
        Degrees of freedom.
    plane : str, optional
        ``"vertical"`` for a 3-DOF vertical-plane vehicle (else the horizontal plane's names).
    """
    if n == 3 and plane == "vertical":
        return dict(_VERTICAL_LABELS)
    return {"eta": _ETA_LABELS[n], "nu": DOF_LABELS[n], "tau": _TAU_LABELS[n]}

#: The per-sample arrays every Result has, in file order.
ARRAYS = ("t", "eta", "nu", "nu_d", "tau", "tau_cmd", "z", "lyapunov")
#: The per-sample arrays that may be None (thruster allocation, quaternion attitude, a pose reference).
OPTIONAL_ARRAYS = ("thrust", "thrust_cmd", "quaternion", "eta_d")

#: A thrust counts as saturated when within this fraction of ``max(|f_min|, |f_max|)`` of a bound.
SATURATION_TOLERANCE = 1e-9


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
    thrust, thrust_cmd : ndarray, shape (K, k), or None
        With thruster allocation on: the actual thrust f of each thruster over the step that starts
        at the sample, and the thrust the allocation asked for (N); None without allocation.
    quaternion : ndarray, shape (K, 4), or None
        With quaternion attitude: the unit quaternion ``[q_w, q_x, q_y, q_z]`` the plant integrates
        (``eta`` then holds the Euler angles computed from it); None with Euler angles.
    eta_d : ndarray, shape (K, n), or None
        With a pose reference (:mod:`quasivel.guidance`): the desired pose of the reference model
        (m, rad); None with a velocity reference.
    metadata : dict
        Scenario, vehicle, controller, gains, dt and the like; a run of
        :func:`~quasivel.sim.simulate.simulate_closed_loop` or :func:`~quasivel.sim.simulate.simulate_ivp` also records the plant's decomposition (3), ``"plant_Upsilon"`` (n x n)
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
    thrust: np.ndarray | None = None
    thrust_cmd: np.ndarray | None = None
    quaternion: np.ndarray | None = None
    eta_d: np.ndarray | None = None

    @property
    def dof(self) -> int:
        return self.nu.shape[1]

    @property
    def plane(self) -> str | None:
        """``"horizontal"`` or ``"vertical"`` for a 3-DOF run (``metadata["plane"]``, default horizontal); None in 6 DOF."""
        if self.dof != 3:
            return None
        return "vertical" if self.metadata.get("plane") == "vertical" else "horizontal"

    @property
    def labels(self) -> tuple[str, ...]:
        """Names of the velocity components (``u, w, q`` in the vertical plane)."""
        return _VERTICAL_LABELS["nu"] if self.plane == "vertical" else DOF_LABELS[self.dof]

    @property
    def eta_labels(self) -> tuple[str, ...]:
        """Names of the position and attitude components (``x, z, theta`` in the vertical plane)."""
        return _VERTICAL_LABELS["eta"] if self.plane == "vertical" else _ETA_LABELS[self.dof]

    @property
    def tau_labels(self) -> tuple[str, ...]:
        """Names of the generalized forces (``X, Z, M`` in the vertical plane; Fossen's SNAME names)."""
        return _VERTICAL_LABELS["tau"] if self.plane == "vertical" else _TAU_LABELS[self.dof]

    @property
    def n_thrusters(self) -> int:
        """Number of thrusters k logged in :attr:`thrust` (0 without allocation)."""
        return 0 if self.thrust is None else int(np.shape(self.thrust)[1])

    @property
    def thruster_names(self) -> tuple[str, ...]:
        """The thrusters' names from ``metadata["thrusters"]``, else ``T1..Tk``."""
        info = self.metadata.get("thrusters") or []
        return tuple(str(info[i].get("name") or f"T{i + 1}") if i < len(info) else f"T{i + 1}"
                     for i in range(self.n_thrusters))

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

        ``t``, ``eta``, ``nu``, ``nu_d``, with a pose reference ``eta_d`` (``x_d, y_d, ...``), applied ``tau``, ``L``, then ``K1..Kn``
        (:attr:`quasi_velocity_energy`) when the plant's decomposition is recorded, then
        ``f1..fk`` (the actual thrust of each thruster, N, held over the step from the sample)
        with thruster allocation and ``qw, qx, qy, qz`` (the unit quaternion) with quaternion
        attitude. Names follow :attr:`eta_labels`, :attr:`labels` and :attr:`tau_labels`
        (in the vertical plane ``x, z, theta``, ``u, w, q`` and ``X, Z, M``).
        """
        n = self.dof
        cols = {"t": self.t}
        for i, k in enumerate(self.eta_labels):
            cols[k] = self.eta[:, i]
        for i, k in enumerate(self.labels):
            cols[k] = self.nu[:, i]
        for i, k in enumerate(self.labels):
            cols[f"{k}_d"] = self.nu_d[:, i]
        if self.eta_d is not None:
            for i, k in enumerate(self.eta_labels):
                cols[f"{k}_d"] = self.eta_d[:, i]
        for i, k in enumerate(self.tau_labels):
            cols[k] = self.tau[:, i]
        cols["L"] = self.lyapunov
        if self.has_plant_decomposition:
            K = self.quasi_velocity_energy
            for i in range(n):
                cols[f"K{i + 1}"] = K[:, i]
        if self.thrust is not None:
            f = np.asarray(self.thrust, dtype=float)
            for i in range(f.shape[1]):
                cols[f"f{i + 1}"] = f[:, i]
        if self.quaternion is not None:
            q = np.asarray(self.quaternion, dtype=float)
            for i, k in enumerate(("qw", "qx", "qy", "qz")):
                cols[k] = q[:, i]
        return cols

    def thruster_summary(self) -> dict:
        """Per-thruster peak, impulse and saturation of the actual thrust f (``summary.json``'s ``thrusters``).

        The thrust is held over each step from its sample (the kernel's zero-order hold), so the
        integrals are sums of ``value_k (t_(k+1) - t_k)`` over the samples before the last: exact
        on a run logged every step. A thrust is at a bound when within
        :data:`SATURATION_TOLERANCE` of ``max(|f_min|, |f_max|)`` of ``f_min`` or ``f_max``
        (bounds from ``metadata["thrusters"]``).

        Returns
        -------
        dict
            Empty without thrust. Else ``"thrusters"``: a list, thruster 1..k, of ``name``,
            ``f_min``, ``f_max`` (N), ``peak_abs_thrust`` (max |f|, N), ``impulse`` (∫|f| dt, N s:
            the "energy" of issue 8, honestly an impulse; proportional to the energy only for a
            thruster whose power is proportional to its thrust), ``integral_f_squared`` (∫f² dt,
            N² s), ``time_saturated`` (s) and ``saturated_fraction`` (time saturated over the
            run's duration; None for a thruster without bounds in the metadata);
            ``"thruster_saturated_fraction"``: the fraction of the time in which any thruster is
            at a bound; and, where the metadata has the thrusters' columns of T,
            ``"allocation_residual"``: per axis the largest ``|tau_cmd - T f_cmd|`` (N, N m), what the
            allocation alone could not deliver (the thrusters' lag is not in it; ``saturated_fraction``
            of the metrics compares tau_cmd with its clipped value only).
        """
        if self.thrust is None:
            return {}
        f = np.asarray(self.thrust, dtype=float)
        t = np.asarray(self.t, dtype=float)
        h = np.diff(t)
        held = f[:-1]
        duration = float(t[-1] - t[0]) if len(t) else 0.0
        info = self.metadata.get("thrusters") or []
        names = self.thruster_names
        rows, any_sat = [], np.zeros(len(h), dtype=bool)
        for i in range(f.shape[1]):
            d = info[i] if i < len(info) else {}
            lo, hi = d.get("f_min"), d.get("f_max")
            row = {"name": names[i], "f_min": None if lo is None else float(lo),
                   "f_max": None if hi is None else float(hi),
                   "peak_abs_thrust": float(np.max(np.abs(f[:, i]))) if len(t) else 0.0,
                   "impulse": float(np.sum(np.abs(held[:, i]) * h)),
                   "integral_f_squared": float(np.sum(held[:, i] ** 2 * h)),
                   "time_saturated": None, "saturated_fraction": None}
            if lo is not None and hi is not None:
                tol = SATURATION_TOLERANCE * max(abs(float(lo)), abs(float(hi)))
                sat = (np.abs(held[:, i] - float(lo)) <= tol) | (np.abs(held[:, i] - float(hi)) <= tol)
                any_sat |= sat
                row["time_saturated"] = float(np.sum(h[sat]))
                row["saturated_fraction"] = row["time_saturated"] / duration if duration > 0 else 0.0
            rows.append(row)
        frac = float(np.sum(h[any_sat])) / duration if duration > 0 else 0.0
        out = {"thrusters": rows, "thruster_saturated_fraction": frac}
        if info and all("column" in d for d in info) and self.thrust_cmd is not None:
            T = np.array([d["column"] for d in info], dtype=float).T
            gap = np.abs(np.asarray(self.tau_cmd, dtype=float) - np.asarray(self.thrust_cmd, dtype=float) @ T.T)
            out["allocation_residual"] = {k: float(v) for k, v in zip(self.tau_labels, gap.max(axis=0))}
        return out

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
        """Write metadata and all logged arrays to a JSON file (``thrust``, ``thrust_cmd``, ``quaternion`` when present).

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
            **{k: np.asarray(getattr(self, k)).tolist() for k in OPTIONAL_ARRAYS if getattr(self, k) is not None},
        }
        path.write_text(json.dumps(doc))
        return path

    def truncated(self, k: int) -> "Result":
        """The first k samples (of every logged array, the optional ones included).

        Parameters
        ----------
        k : int
            Number of samples kept (recorded as ``metadata["truncated_at_sample"]``).
        """
        return self.samples(slice(None, k), {"truncated_at_sample": k})

    def samples(self, index, metadata: dict | None = None) -> "Result":
        """The Result of the samples ``index`` selects, in every logged array (the optional ones included).

        Parameters
        ----------
        index : slice or array_like of int
            Which samples (rows) to keep.
        metadata : dict, optional
            Entries added to (or replacing those of) the metadata.
        """
        arrays = {a: getattr(self, a)[index] for a in ARRAYS}
        extra = {a: np.asarray(getattr(self, a))[index] for a in OPTIONAL_ARRAYS if getattr(self, a) is not None}
        return Result(**arrays, **extra, metadata={**self.metadata, **(metadata or {})})


def _plant_decomposition_metadata(plant: Vehicle) -> dict:
    """``{"plant_Upsilon": ..., "plant_N": ...}``, the plant's decomposition (3) as lists, for ``Result.metadata``.

    Parameters
    ----------
    plant : Vehicle
        The simulated vehicle.
    """
    return {"plant_Upsilon": plant.Upsilon.tolist(), "plant_N": plant.N.tolist()}

