"""The vehicle model (1) of Herman & Adamski (2017), after Fossen (2011).

``M nu_dot + C(nu) nu + D(nu) nu + g(eta) = tau`` with

* ``M = M_RB + M_A``: rigid-body inertia at the body origin (Fossen 2011, eq. 3.44)
  plus a symmetric added-mass matrix (entries positive in the sense ``-X_udot``);
* ``C(nu)``: Coriolis and centripetal matrix of M, skew-symmetric for every nu
  (Fossen 2011, Thm. 3.2 applied to ``M_RB + M_A``);
* ``D(nu)[i, j] = D_lin[i, j] + D_quad[i, j] * |nu_j|`` plus cross terms ``c |nu_k|^p``
  (:mod:`quasivel.model.dissipativity`);
* ``g(eta)``: weight W at ``r_g`` and buoyancy B at ``r_b`` (Fossen 2011, eq. 4.6).

In a current (Fossen 2011, eq. 10.1 with Property 10.1), with ``nu_r = nu - nu_c``:
``M_RB nu_dot + C_RB(nu) nu + M_A nu_r_dot + C_A(nu_r) nu_r + D(nu_r) nu_r + g(eta) = tau``.

A :class:`Vehicle` is frozen: its derived matrices (M, M^-1, Upsilon, N, T) are
computed and validated once, when it is built. 3-DOF vehicles move in the
horizontal plane (``nu = [u, v, r]``, ``eta = [x, y, psi]``, ``g = 0``) or in the
vertical plane (``nu = [u, w, q]``, ``eta = [x, z, theta]``, g the 6-DOF rows
u, w, q at ``phi = 0``): the rows and columns of the 6-DOF model with the other
velocities zero (:meth:`Vehicle.planar`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.linalg import solve_triangular

from .decomposition import decompose
from ..errors import ConfigError, DecompositionError
from .dissipativity import damping_matrix, parse_damping_terms, validate_terms
from .checks import bounded, check_symmetric, fmt, scalar, square, vector
from .kinematics import J, Smtrx
from .thrusters import Thruster, thruster_matrix as _thruster_matrix, thrusters_from_tables

__all__ = ["Vehicle", "rigid_body_inertia",
           "coriolis_matrix", "GRAVITY", "DOF_LABELS", "PLANES", "ETA_LABELS"]

#: Acceleration of gravity (m/s^2), as in Fossen (2011).
GRAVITY = 9.81

#: Names of the velocity components for each number of degrees of freedom.
DOF_LABELS = {6: ("u", "v", "w", "p", "q", "r"), 3: ("u", "v", "r")}

#: Rows/columns of the 6-DOF model kept in the horizontal plane (surge, sway, yaw).
PLANAR = (0, 1, 5)

#: Rows/columns of the 6-DOF model kept in each plane of a 3-DOF vehicle.
PLANES = {"horizontal": PLANAR, "vertical": (0, 2, 4)}

#: Names of the components of eta, by plane (None: 6 DOF).
ETA_LABELS = {None: ("x", "y", "z", "phi", "theta", "psi"), "horizontal": ("x", "y", "psi"),
              "vertical": ("x", "z", "theta")}

_NU6 = DOF_LABELS[6]

_PSD_RTOL = 1e-12

#: Physically sensible ranges (SI units), far outside any real vehicle but small enough that every
#: derived quantity (M, M^-1, Upsilon, N, the forces of the model) stays finite and accurate.
MASS_RANGE = (1e-6, 1e10)  # kg: a milligram micro-robot to 10 Mt (five times the largest ship)
MAX_ENTRY = 1e15  # |entry| of inertia (kg m^2), added mass (kg, kg m, kg m^2) and damping matrices
MAX_LENGTH = 1e4  # m, |coordinate| of r_g and r_b
MAX_FORCE = 1e13  # N (N m), weight, buoyancy and tau_max
MAX_COND = 1e12  # condition number of M: beyond it M^-1 has lost more than 12 of 16 digits


@dataclass(frozen=True, eq=False)
class Vehicle:
    """Frozen physical parameters of a fully actuated vehicle, SI units.

    Parameters
    ----------
    dof : {6, 3}
        Degrees of freedom: 6 (``nu = [u v w p q r]``) or 3 (``nu = [u v r]`` or ``[u w q]``, see ``plane``).
    mass : float
        Rigid-body mass m (kg).
    inertia : ndarray, shape (3, 3) or float
        Inertia tensor I_g about the centre of gravity (kg m^2); for 3 DOF the yaw
        inertia I_z (horizontal plane) or the pitch inertia I_y (vertical plane) about the CG.
    added_mass : ndarray, shape (n, n)
        Added-mass matrix M_A, symmetric, entries in the sense ``-X_udot``
        (kg, kg m, kg m^2).
    linear_damping, quadratic_damping : ndarray, shape (n, n)
        ``D_lin`` (N s/m, N m s/rad) and ``D_quad`` (N s^2/m^2, N m s^2/rad^2);
        an n-vector is a diagonal; ``D_quad`` defaults to zero.
    r_g, r_b : ndarray, shape (3,)
        Centres of gravity and buoyancy in body axes (m), relative to the body origin.
    weight, buoyancy : float, optional
        W and B (N). Omitted (None), ``W = m g`` and ``B = W`` (neutrally buoyant) are derived,
        and :meth:`replace` and :meth:`scaled` derive them again from a new mass; given, they are kept.
    tau_max : ndarray, shape (n,), optional
        Actuator limits per axis (N, N m); ``None`` for unlimited.
    name, description : str
        Identification.
    plane : {None, "horizontal", "vertical"}
        None for 6 DOF; for 3 DOF ``"horizontal"`` (the default: ``nu = [u, v, r]``, ``eta = [x, y, psi]``)
        or ``"vertical"`` (``nu = [u, w, q]``, ``eta = [x, z, theta]``).
    damping_terms : ndarray, shape (m, 5), optional
        Cross terms of D, rows ``[i, j, k, p, c]``: ``D(nu)[i, j] += c |nu_k|^p``, p in {1, 2}
        (:mod:`quasivel.model.dissipativity`); none by default.
    thrusters : tuple of Thruster, optional
        The thrusters (:mod:`quasivel.model.thrusters`); their matrix T must have rank n.
    """

    dof: int
    mass: float
    inertia: Any
    added_mass: np.ndarray
    linear_damping: np.ndarray
    quadratic_damping: np.ndarray | None = None
    r_g: np.ndarray = field(default_factory=lambda: np.zeros(3))
    r_b: np.ndarray = field(default_factory=lambda: np.zeros(3))
    weight: float | None = None
    buoyancy: float | None = None
    tau_max: np.ndarray | None = None
    name: str = "vehicle"
    description: str = ""
    plane: str | None = None
    damping_terms: np.ndarray | None = None
    thrusters: tuple = ()

    # derived, computed in __post_init__
    M_RB: np.ndarray = field(init=False, repr=False)
    #: Symmetric added mass, ``M = M_RB + M_A``
    M_A: np.ndarray = field(init=False, repr=False)
    #: Thrust configuration matrix T (n, k), ``tau = T f`` (:func:`quasivel.model.thrusters.thruster_matrix`)
    thruster_matrix: np.ndarray = field(init=False, repr=False)
    M: np.ndarray = field(init=False, repr=False)
    M_inv: np.ndarray = field(init=False, repr=False)
    Upsilon: np.ndarray = field(init=False, repr=False)
    N: np.ndarray = field(init=False, repr=False)
    #: True when W was derived as m g (``weight`` omitted), False when it was given
    weight_derived: bool = field(init=False, repr=False)
    #: True when B was derived as W (``buoyancy`` omitted), False when it was given
    buoyancy_derived: bool = field(init=False, repr=False)

    def __post_init__(self):
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731  (frozen dataclass)
        if self.dof not in (3, 6):
            raise ConfigError(f"must be 3 or 6, got {self.dof!r}", key="dof")
        n = self.dof
        if n == 6 and self.plane is not None:
            raise ConfigError(f"is only for dof = 3 (a 6-DOF vehicle has no plane), got {self.plane!r}", key="plane")
        if n == 3:
            if self.plane is None:
                set_("plane", "horizontal")
            elif self.plane not in PLANES:
                raise ConfigError(f"must be \"horizontal\" or \"vertical\", got {self.plane!r}", key="plane")
        mass = scalar(self.mass, "mass")
        if not mass > 0:
            raise ConfigError(f"must be > 0 kg, got {mass:g}", key="mass")
        if not MASS_RANGE[0] <= mass <= MASS_RANGE[1]:
            raise ConfigError(f"must be between {MASS_RANGE[0]:g} and {MASS_RANGE[1]:g} kg, got {mass:g}", key="mass")
        set_("mass", mass)
        set_("r_g", bounded(vector(self.r_g, 3, "r_g"), MAX_LENGTH, "m", "r_g"))
        set_("r_b", bounded(vector(self.r_b, 3, "r_b"), MAX_LENGTH, "m", "r_b"))
        if n == 6:
            I_g = bounded(square(self.inertia, 3, "inertia"), MAX_ENTRY, "kg m^2", "inertia")
            check_symmetric(I_g, "inertia")
            if np.linalg.eigvalsh(0.5 * (I_g + I_g.T))[0] <= 0:
                raise ConfigError("inertia tensor I_g is not positive definite", key="inertia")
            set_("inertia", 0.5 * (I_g + I_g.T))
        else:
            I_z = scalar(self.inertia, "inertia")
            if not I_z > 0:
                what = "pitch" if self.plane == "vertical" else "yaw"
                raise ConfigError(f"{what} inertia must be > 0 kg m^2, got {I_z:g}", key="inertia")
            bounded(np.array(I_z), MAX_ENTRY, "kg m^2", "inertia")
            set_("inertia", I_z)
        M_A = bounded(square(self.added_mass, n, "added_mass"), MAX_ENTRY, "(SI)", "added_mass")
        set_("added_mass", M_A)
        if self.quadratic_damping is None:
            set_("quadratic_damping", np.zeros((n, n)))
        labels = self.labels
        for key in ("linear_damping", "quadratic_damping"):
            D = bounded(square(getattr(self, key), n, key), MAX_ENTRY, "(SI)", key)
            # A negative diagonal entry makes an axis generate energy by itself: refused. Off-diagonal
            # couplings (e.g. Y_r, N_v of a ship) may make sym(D) indefinite at some velocities: a vehicle
            # file then loads with a warning naming where (dissipativity.damping_check), not an error.
            i = int(np.argmin(np.diag(D)))
            if D[i, i] < -_PSD_RTOL * max(1.0, np.max(np.abs(D))):
                raise ConfigError(
                    f"damping is not positive semi-definite: diagonal entry {labels[i]} is {D[i, i]:.4g} < 0, "
                    f"so axis {labels[i]} by itself would generate energy", key=key)
            set_(key, D)
        set_("damping_terms", validate_terms(self.damping_terms, n, MAX_ENTRY))
        set_("weight_derived", self.weight is None)
        set_("buoyancy_derived", self.buoyancy is None)
        weight = mass * GRAVITY if self.weight is None else scalar(self.weight, "weight")
        buoyancy = weight if self.buoyancy is None else scalar(self.buoyancy, "buoyancy")
        for key, value in (("weight", weight), ("buoyancy", buoyancy)):
            if value < 0:
                raise ConfigError(f"must be >= 0 N, got {value:g}", key=key)
            bounded(np.array(value), MAX_FORCE, "N", key)
        set_("weight", weight)
        set_("buoyancy", buoyancy)
        if self.tau_max is not None:
            tm = bounded(vector(self.tau_max, n, "tau_max"), MAX_FORCE, "N, N m", "tau_max")
            if np.any(tm <= 0):
                raise ConfigError(f"actuator limits must be > 0, got {fmt(tm, one_line=True)}", key="tau_max")
            set_("tau_max", tm)

        M_RB = rigid_body_inertia(mass, self.inertia, self.r_g, n, self.plane)
        set_("M_RB", M_RB)
        check_symmetric(M_A, "added_mass", what="M = M_RB + M_A")
        set_("M_A", 0.5 * (M_A + M_A.T))
        M = M_RB + self.M_A
        set_("M", M)
        try:
            Upsilon, N = decompose(M)
        except DecompositionError as exc:
            culprit = "added_mass" if np.linalg.eigvalsh(M_RB)[0] > 0 else "inertia"
            raise ConfigError(f"inertia matrix M = M_RB + M_A: {exc}", key=culprit) from None
        cond = np.linalg.cond(M)
        if not cond <= MAX_COND:
            culprit = "inertia" if not np.linalg.cond(M_RB) <= MAX_COND else "added_mass"
            raise ConfigError(
                f"inertia matrix M = M_RB + M_A is numerically singular (condition number {cond:.3g} > "
                f"{MAX_COND:g}): the magnitudes of mass, inertia, r_g and added_mass are too far apart",
                key=culprit)
        set_("Upsilon", Upsilon)
        set_("N", N)
        set_("M_inv", np.linalg.inv(M))
        self._set_thrusters()
        for k in ("M_RB", "M_A", "M", "M_inv", "Upsilon", "N", "added_mass", "linear_damping",
                  "quadratic_damping", "r_g", "r_b", "thruster_matrix"):
            getattr(self, k).setflags(write=False)
        if isinstance(self.inertia, np.ndarray):
            self.inertia.setflags(write=False)
        if self.tau_max is not None:
            self.tau_max.setflags(write=False)

    def _set_thrusters(self):
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731  (frozen dataclass)
        thrusters = []
        for i, t in enumerate(tuple(self.thrusters or ())):
            if not isinstance(t, Thruster):
                raise ConfigError(f"thruster {i + 1} must be a Thruster, got {type(t).__name__}", key="thrusters")
            for key, limit, unit in (("position", MAX_LENGTH, "m"), ("f_min", MAX_FORCE, "N"),
                                     ("f_max", MAX_FORCE, "N")):
                bounded(np.atleast_1d(getattr(t, key)), limit, unit, f"thrusters[{i}].{key}")
            thrusters.append(t)
        set_("thrusters", tuple(thrusters))
        T = _thruster_matrix(self.thrusters, self.dof, self.plane)
        if thrusters:
            rank = int(np.linalg.matrix_rank(T))
            if rank < self.dof:
                raise ConfigError(
                    f"the {len(thrusters)} thrusters span only rank {rank} of the {self.dof} degrees of freedom "
                    f"({', '.join(self.labels)}); a fully actuated vehicle needs rank {self.dof}", key="thrusters")
        set_("thruster_matrix", T)

    # ----------------------------------------------------------------- model terms
    @property
    def n(self) -> int:
        """Number of degrees of freedom (length of nu)."""
        return self.dof

    @property
    def labels(self) -> tuple[str, ...]:
        """Names of the components of nu: ``("u", "w", "q")`` in the vertical plane."""
        return tuple(_NU6[i] for i in self.six_dof_indices)

    @property
    def eta_labels(self) -> tuple[str, ...]:
        """Names of the components of eta: ``("x", "z", "theta")`` in the vertical plane."""
        return ETA_LABELS[self.plane]

    @property
    def six_dof_indices(self) -> tuple[int, ...]:
        """The rows/columns of the 6-DOF model this vehicle's nu holds: (0..5), (0, 1, 5) or (0, 2, 4)."""
        return PLANES[self.plane] if self.dof == 3 else tuple(range(6))

    def J(self, eta) -> np.ndarray:
        """J(eta) of kinematics (2), ``eta_dot = J(eta) nu``, in this vehicle's plane.

        Parameters
        ----------
        eta : array_like, shape (n,)
            Position and Euler angles (m, rad).
        """
        return J(eta, plane=self.plane)

    def coriolis(self, nu) -> np.ndarray:
        """C(nu) = C_RB(nu) + C_A(nu), skew-symmetric (Fossen 2011, Thm. 3.2).

        Parameters
        ----------
        nu : array_like, shape (n,)
            Body velocity (m/s, rad/s).
        """
        return coriolis_matrix(self.M, np.asarray(nu, dtype=float), self.plane)

    def damping(self, nu) -> np.ndarray:
        """D(nu) with ``D[i, j] = D_lin[i, j] + D_quad[i, j] |nu_j|`` plus the damping terms ``c |nu_k|^p``.

        Parameters
        ----------
        nu : array_like, shape (n,)
            Body velocity (m/s, rad/s), relative to the fluid.
        """
        nu = np.asarray(nu, dtype=float)
        D = self.linear_damping + self.quadratic_damping * np.abs(nu)[None, :]
        if len(self.damping_terms):
            D = damping_matrix(self.linear_damping, self.quadratic_damping, self.damping_terms, nu)
        return D

    def restoring(self, eta) -> np.ndarray:
        """g(eta): restoring forces and moments (Fossen 2011, eq. 4.6).

        Zero in the horizontal plane; in the vertical plane the rows u, w, q of eq. 4.6 at ``phi = 0``.

        Parameters
        ----------
        eta : array_like, shape (n,)
            Position and Euler angles (m, rad).
        """
        eta = np.asarray(eta, dtype=float)
        W, B = self.weight, self.buoyancy
        xg, yg, zg = self.r_g
        xb, yb, zb = self.r_b
        if self.plane == "horizontal":
            return np.zeros(3)
        if self.plane == "vertical":
            sth, cth = np.sin(eta[2]), np.cos(eta[2])
            return np.array([(W - B) * sth, -(W - B) * cth, (zg * W - zb * B) * sth + (xg * W - xb * B) * cth])
        phi, theta = eta[3], eta[4]
        sth, cth, sphi, cphi = np.sin(theta), np.cos(theta), np.sin(phi), np.cos(phi)
        return np.array(
            [
                (W - B) * sth,
                -(W - B) * cth * sphi,
                -(W - B) * cth * cphi,
                -(yg * W - yb * B) * cth * cphi + (zg * W - zb * B) * cth * sphi,
                (zg * W - zb * B) * sth + (xg * W - xb * B) * cth * cphi,
                -(xg * W - xb * B) * cth * sphi - (yg * W - yb * B) * sth,
            ]
        )

    def acceleration(self, eta, nu, tau, nu_c=None, nu_c_dot=None) -> np.ndarray:
        """nu_dot from (1): ``M^-1 (tau - C(nu) nu - D(nu) nu - g(eta))``; in a current, Fossen (2011) eq. 10.1.

        With a current ``nu_c`` (body axes) and ``nu_r = nu - nu_c``:
        ``(M_RB + M_A) nu_dot = tau - C_RB(nu) nu - C_A(nu_r) nu_r - D(nu_r) nu_r - g(eta) + M_A nu_c_dot``,
        ``C_RB`` and ``C_A`` each Fossen's Thm. 3.2 construction from ``M_RB`` and ``M_A``.

        Parameters
        ----------
        eta : array_like, shape (n,)
            Position and Euler angles (m, rad).
        nu : array_like, shape (n,)
            Body velocity relative to the earth (m/s, rad/s).
        tau : array_like, shape (n,)
            Generalized forces in body axes (N, N m).
        nu_c : array_like, shape (n,), optional
            Current velocity in body axes, ``[R^T v_c; 0]`` (m/s); None: still water, exactly (1).
        nu_c_dot : array_like, shape (n,), optional
            Its time derivative in body axes, ``[-S(omega) R^T v_c + R^T v_c_dot; 0]`` (m/s^2); None for zero.
        """
        nu = np.asarray(nu, dtype=float)
        if nu_c is None:
            rhs = np.asarray(tau, dtype=float) - (self.coriolis(nu) + self.damping(nu)) @ nu - self.restoring(eta)
            return self.M_inv @ rhs
        nu_r = nu - np.asarray(nu_c, dtype=float)
        rhs = (np.asarray(tau, dtype=float)
               - coriolis_matrix(self.M_RB, nu, self.plane) @ nu
               - coriolis_matrix(self.M_A, nu_r, self.plane) @ nu_r
               - self.damping(nu_r) @ nu_r
               - self.restoring(eta))
        if nu_c_dot is not None:
            rhs = rhs + self.M_A @ np.asarray(nu_c_dot, dtype=float)
        return self.M_inv @ rhs

    def kinetic_energy(self, nu) -> float:
        """``1/2 nu^T M nu`` (J); equals ``1/2 xi^T N xi`` for ``xi = Upsilon^-1 nu``.

        Parameters
        ----------
        nu : array_like, shape (n,)
            Body velocity (m/s, rad/s).
        """
        nu = np.asarray(nu, dtype=float)
        return 0.5 * float(nu @ self.M @ nu)

    def quasi_velocity(self, nu) -> np.ndarray:
        """``xi = Upsilon^-1 nu``, the inverse of (3).

        Parameters
        ----------
        nu : array_like, shape (n,)
            Body velocity (m/s, rad/s).
        """
        return solve_triangular(self.Upsilon, np.asarray(nu, dtype=float), unit_diagonal=True)

    # ----------------------------------------------------------------- variants
    def planar(self, plane: str) -> "Vehicle":
        """The 3-DOF vehicle in a plane: rows and columns (u, v, r) or (u, w, q) of this 6-DOF model.

        Its M, C(nu) nu, D(nu) nu, g(eta) and J(eta) nu equal the 6-DOF ones with the other
        velocities (and roll, and pitch or yaw) zero. The inertia kept is I_g[z, z] (horizontal) or
        I_g[y, y] (vertical); damping terms whose i, j, k all lie in the plane are kept (a term in
        ``|nu_k|`` of a velocity outside the plane vanishes there); every thruster is kept, with its
        column restricted (rank n is checked again).

        Parameters
        ----------
        plane : {"horizontal", "vertical"}
            The plane.
        """
        if plane not in PLANES:
            raise ConfigError(f"must be \"horizontal\" or \"vertical\", got {plane!r}", key="plane")
        if self.dof == 3:
            if plane == self.plane:
                return self
            raise ConfigError(f"a 3-DOF {self.plane}-plane vehicle has no {plane} restriction", key="plane")
        idx = PLANES[plane]
        sub = lambda A: np.asarray(A)[np.ix_(idx, idx)]  # noqa: E731
        where = {six: k for k, six in enumerate(idx)}
        terms = [[where[int(i)], where[int(j)], where[int(k)], p, c] for i, j, k, p, c in self.damping_terms
                 if {int(i), int(j), int(k)} <= set(idx)]
        axis = 1 if plane == "vertical" else 2  # I_y or I_z about the CG
        return Vehicle(
            dof=3, plane=plane, mass=self.mass, inertia=float(self.inertia[axis, axis]),
            added_mass=sub(self.added_mass), linear_damping=sub(self.linear_damping),
            quadratic_damping=sub(self.quadratic_damping), r_g=self.r_g, r_b=self.r_b,
            weight=None if self.weight_derived else self.weight,
            buoyancy=None if self.buoyancy_derived else self.buoyancy,
            tau_max=None if self.tau_max is None else self.tau_max[list(idx)],
            name=f"{self.name} ({plane} plane)", description=self.description,
            damping_terms=np.array(terms, dtype=float).reshape(-1, 5), thrusters=self.thrusters)

    def replace(self, **params) -> "Vehicle":
        """A new, re-validated vehicle with some parameters replaced.

        A weight W derived as ``m g`` (``weight`` omitted when the vehicle was made) is derived
        again from a new mass, and a buoyancy derived as ``B = W`` follows the weight; pass
        ``weight=None`` / ``buoyancy=None`` to derive them. A given buoyancy is kept (it is
        ``rho g V``, a property of the displaced volume). A given weight and a new mass without
        a new weight is refused: say what W becomes.

        Parameters
        ----------
        **params
            Vehicle parameters (the fields of :class:`Vehicle`).

        Raises
        ------
        ConfigError
            An unknown parameter, an invalid vehicle, or a new mass with a given weight and no new weight.
        """
        names = {f.name for f in dataclasses.fields(self) if f.init}
        unknown = sorted(set(params) - names)
        if unknown:
            raise ConfigError(f"unknown vehicle parameter(s): {', '.join(unknown)}")
        params = dict(params)
        if "weight" not in params:
            if self.weight_derived:
                params["weight"] = None  # W = m g with the (possibly new) mass
            elif "mass" in params:
                raise ConfigError(
                    f"was given (W = {self.weight:g} N), so it does not follow a new mass: pass the new weight "
                    "as well, e.g. scaled(mass=f, weight=f), or replace(mass=..., weight=None) for W = m g",
                    key="weight")
        if "buoyancy" not in params and self.buoyancy_derived:
            params["buoyancy"] = None  # B = W: a neutrally buoyant vehicle stays neutrally buoyant
        # tables as in a vehicle file (a scenario's [plant] override): row/column/by names, thruster tables
        tables = lambda x: isinstance(x, (list, tuple)) and x and all(isinstance(e, dict) for e in x)  # noqa: E731
        if tables(params.get("damping_terms")):
            plane = params.get("plane", self.plane)
            labels = tuple(DOF_LABELS[6][i] for i in (PLANES[plane] if plane in PLANES else range(6)))
            params["damping_terms"] = parse_damping_terms(params["damping_terms"], labels)
        if tables(params.get("thrusters")):
            params["thrusters"] = thrusters_from_tables(params["thrusters"])
        return dataclasses.replace(self, **params)

    def scaled(self, **factors) -> "Vehicle":
        """A new vehicle with parameters multiplied by factors, e.g. ``scaled(mass=0.5)``.

        W and B follow the mass as in :meth:`replace`: a derived ``W = m g`` (and a derived
        ``B = W``) follow, a given B is kept, a given W must be scaled explicitly.

        The ``quadratic_damping`` factor scales every speed-dependent part of D, that is
        ``D(nu) - D(0)``: ``D_quad`` and every damping term (p = 1, a force quadratic in the
        velocity like ``D_quad``'s, and p = 2, the cubic ``X_uuu``), so that
        ``scaled(linear_damping=f, quadratic_damping=f)`` is ``f D(nu)``.

        Parameters
        ----------
        **factors
            Finite factors > 0 for ``mass``, ``inertia``, ``added_mass``, ``linear_damping``,
            ``quadratic_damping``, ``weight``, ``buoyancy``, ``r_g``, ``r_b``, ``tau_max``.
        """
        allowed = {"mass", "inertia", "added_mass", "linear_damping", "quadratic_damping",
                   "weight", "buoyancy", "r_g", "r_b", "tau_max"}
        unknown = sorted(set(factors) - allowed)
        if unknown:
            raise ConfigError(f"cannot scale: {', '.join(unknown)} (scalable: {', '.join(sorted(allowed))})",
                              key=unknown[0])
        new = {}
        for k, f in factors.items():
            if isinstance(f, bool) or not (isinstance(f, (int, float)) and np.isfinite(f) and f > 0):
                raise ConfigError(f"scale factor must be a finite number > 0, got {f!r}", key=k)
            v = getattr(self, k)
            if v is None:
                raise ConfigError("is not set on this vehicle, cannot scale it", key=k)
            with np.errstate(over="ignore"):  # an overflow becomes inf, which validation rejects
                new[k] = np.asarray(v) * f if isinstance(v, np.ndarray) else v * f
                if k == "quadratic_damping" and len(self.damping_terms):
                    terms = np.array(self.damping_terms)
                    terms[:, 4] *= f
                    new["damping_terms"] = terms
        return self.replace(**new)

    def summary(self) -> str:
        """Human-readable M, Upsilon, N and the validation verdict."""
        lines = [
            f"{self.name}: {self.dof} DOF{f' ({self.plane} plane)' if self.dof == 3 else ''}, "
            f"m = {self.mass:g} kg, W = {self.weight:.6g} N"
            f"{' (m g)' if self.weight_derived else ''}, B = {self.buoyancy:.6g} N{' (= W)' if self.buoyancy_derived else ''}",
            f"  {self.description}" if self.description else "",
            "M = M_RB + M_A =",
            fmt(self.M),
            "Upsilon (nu = Upsilon xi) =",
            fmt(self.Upsilon),
            f"N = {fmt(self.N)}",
            f"tau_max = {fmt(self.tau_max) if self.tau_max is not None else 'none'}",
            f"damping terms: {len(self.damping_terms)}" if len(self.damping_terms) else "",
            f"thrusters: {len(self.thrusters)} ({', '.join(t.name for t in self.thrusters)}), T ="
            if self.thrusters else "",
            fmt(self.thruster_matrix) if self.thrusters else "",
            "valid: M symmetric positive definite, damping diagonal >= 0, "
            f"cond(M) = {np.linalg.cond(self.M):.3g}",
        ]
        return "\n".join(line for line in lines if line != "")


# --------------------------------------------------------------------- model pieces
def rigid_body_inertia(mass: float, inertia, r_g, dof: int, plane: str | None = None) -> np.ndarray:
    """M_RB at the body origin (Fossen 2011, eq. 3.44); for 3 DOF rows/cols (u, v, r) or (u, w, q).

    ``M_RB = [[m I, -m S(r_g)], [m S(r_g), I_g - m S(r_g)^2]]`` with ``I_g`` about the CG.

    Parameters
    ----------
    mass : float
        m (kg).
    inertia : ndarray, shape (3, 3) or float
        I_g about the CG (kg m^2); for 3 DOF I_z (horizontal) or I_y (vertical).
    r_g : array_like, shape (3,)
        Centre of gravity in body axes (m).
    dof : {6, 3}
        Degrees of freedom.
    plane : {None, "horizontal", "vertical"}
        The plane of a 3-DOF vehicle (None: horizontal).
    """
    r_g = np.asarray(r_g, dtype=float)
    S = Smtrx(r_g)
    if dof == 6:
        I_g = np.asarray(inertia, dtype=float)
    elif plane == "vertical":
        I_g = np.diag([1.0, float(inertia), 1.0])
    else:
        I_g = np.diag([1.0, 1.0, float(inertia)])
    M6 = np.block([[mass * np.eye(3), -mass * S], [mass * S, I_g - mass * S @ S]])
    if dof == 6:
        return M6
    idx = PLANES[plane or "horizontal"]
    return M6[np.ix_(idx, idx)]


def coriolis_matrix(M: np.ndarray, nu: np.ndarray, plane: str | None = None) -> np.ndarray:
    """Skew-symmetric C(nu) of a symmetric inertia matrix M (Fossen 2011, Thm. 3.2).

    6 DOF: ``[[0, -S(M11 nu1 + M12 nu2)], [-S(M11 nu1 + M12 nu2), -S(M21 nu1 + M22 nu2)]]``.
    3 DOF: the same formula restricted to (u, v, r) with ``w = p = q = 0`` (with ``a = M nu``:
    ``[[0, 0, -a_v], [0, 0, a_u], [a_v, -a_u, 0]]``), or to (u, w, q) with ``v = p = r = 0``, which
    is the negative of the horizontal form: ``[[0, 0, a_w], [0, 0, -a_u], [-a_w, a_u, 0]]``.

    Parameters
    ----------
    M : ndarray, shape (n, n)
        Symmetric inertia matrix (M_RB, M_A or their sum).
    nu : ndarray, shape (n,)
        Velocity (m/s, rad/s): ``[u v w p q r]``, ``[u v r]`` or ``[u w q]``.
    plane : {None, "horizontal", "vertical"}
        For n = 3: the plane (None: horizontal).
    """
    a = M @ nu
    if nu.shape == (6,):
        C = np.zeros((6, 6))
        S1 = Smtrx(a[:3])
        C[:3, 3:] = -S1
        C[3:, :3] = -S1
        C[3:, 3:] = -Smtrx(a[3:])
        return C
    if plane == "vertical":
        return np.array([[0.0, 0.0, a[1]], [0.0, 0.0, -a[0]], [-a[1], a[0], 0.0]])
    return np.array([[0.0, 0.0, -a[1]], [0.0, 0.0, a[0]], [a[1], -a[0], 0.0]])
