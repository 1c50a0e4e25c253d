"""Shared pieces of the velocity tracking controllers: gains, saturation, kernel packing."""

from __future__ import annotations

import dataclasses
import numbers
from dataclasses import dataclass, field

import numpy as np

from ..engine import layout
from ..errors import GainError
from ..model.vehicle import Vehicle

__all__ = ["LawController", "EqualByValue", "positive_gain", "real_numbers", "ControlSignal", "pack_law",
           "robust_gains", "robust_term", "sat"]


def real_numbers(value, name: str) -> np.ndarray:
    """``value`` as a new float array, if it holds real numbers only.

    NumPy would turn ``"10"`` into 10.0, ``True`` into 1.0 and drop the imaginary part of a
    complex array; a gain is none of these.

    Parameters
    ----------
    value : float or array_like
        A number, a sequence or nested sequences of numbers, or a real (integer or float) array.
    name : str
        The gain's name, for the message.

    Raises
    ------
    GainError
        Naming the gain and the offending entry: a string, a bool, a complex number, None,
        or a ragged nesting.
    """
    if isinstance(value, np.ndarray) and value.dtype.kind in "iuf":
        return value.astype(float)
    if isinstance(value, np.ndarray) and value.dtype.kind != "O":
        raise GainError(f"gain {name} must be real numbers, got an array of {value.dtype.name}")
    obj = np.array(value, dtype=object)
    for idx, e in np.ndenumerate(obj):
        if isinstance(e, (bool, np.bool_)) or not isinstance(e, numbers.Real):
            at = f" at {name}[{', '.join(map(str, idx))}]" if obj.ndim else ""
            raise GainError(f"gain {name} must be real numbers, got {e!r} ({type(e).__name__}){at}")
    return obj.astype(float)


#: The largest entry of a gain: far above any vehicle's (the paper's are 1e0-1e3), and low enough that a
#: gain times a velocity or an integral stays a finite force (one check for every path: the scenario
#: loader, RealTimeLaw, codegen and the FMU generator all build the controller through this function).
MAX_GAIN = 1e12


def positive_gain(value, n: int, name: str, why: str | None = None, *, allow_zero: bool = False) -> np.ndarray:
    """A diagonal positive gain as a read-only vector of n entries (a scalar is broadcast).

    Parameters
    ----------
    value : float or array_like, shape (n,) or (n, n)
        A number, n numbers, or a diagonal n x n matrix of real numbers (:func:`real_numbers`).
    n : int
        Degrees of freedom.
    name : str
        The gain's name, for the messages.
    why : str, optional
        Why the entries must be positive, for the message (default: Theorem 1).
    allow_zero : bool
        Accept entries equal to 0 (e.g. a PID's derivative gain).

    Raises
    ------
    GainError
        Naming the gain if it is not real numbers, has the wrong size or an entry that is
        not finite and > 0 (>= 0 with ``allow_zero``).
    """
    g = real_numbers(value, name)
    if g.ndim == 2:
        if g.shape != (n, n) or np.any(g != np.diag(np.diag(g))):
            raise GainError(f"gain {name} must be diagonal ({n} entries), got a {g.shape} matrix")
        g = np.diag(g).copy()
    elif g.ndim == 0:
        g = np.full(n, float(g))
    if g.shape != (n,):
        raise GainError(f"gain {name} must have {n} entries, got {g.size}")
    bad = np.flatnonzero(~(np.isfinite(g) & ((g >= 0) if allow_zero else (g > 0))))
    if bad.size:
        i = int(bad[0])
        sign = ">= 0" if allow_zero else "> 0"
        why = f"Theorem 1 needs {name} > 0" if why is None else why
        raise GainError(f"gain {name}[{i}] = {g[i]:g} must be finite and {sign} ({why})")
    big = np.flatnonzero(g > MAX_GAIN)
    if big.size:
        i = int(big[0])
        raise GainError(f"gain {name}[{i}] = {g[i]:g} is larger than any physical gain (at most {MAX_GAIN:g}): "
                        "the force it asks for overflows")
    g.setflags(write=False)
    return g


def robust_gains(beta, boundary_layer, n: int):
    """Validated ``beta`` and ``boundary_layer`` of the robust term of (37) (read-only vectors or None).

    Parameters
    ----------
    beta : float or array_like, shape (n,), or None
        Bound on the model-error terms per axis, each finite and >= 0 (None: no robust term).
    boundary_layer : float or array_like, shape (n,), or None
        Width phi of the boundary layer per axis, each finite and >= 0; None or 0: the pure
        sign function (sgn(0) = 0).
    n : int
        Degrees of freedom.

    Raises
    ------
    GainError
        Naming the gain and the offending entry.
    """
    why_b = "beta of (37) bounds |delta_i| from above"
    why_phi = "the boundary layer phi is a width; 0 means the sign function"
    b = None if beta is None else positive_gain(beta, n, "beta", why_b, allow_zero=True)
    phi = None if boundary_layer is None else positive_gain(boundary_layer, n, "boundary_layer", why_phi,
                                                            allow_zero=True)
    return b, phi


def sat(v: np.ndarray, phi: np.ndarray | None) -> np.ndarray:
    """``sat(v_i / phi_i)`` per axis, clipped to [-1, 1]; ``sgn(v_i)`` where phi is None or 0 (sgn(0) = 0).

    Parameters
    ----------
    v : ndarray, shape (n,)
        E.g. s_xi.
    phi : ndarray, shape (n,), or None
        Boundary layer widths.
    """
    if phi is None:
        return np.sign(v)
    layer = phi > 0
    return np.where(layer, np.clip(v / np.where(layer, phi, 1.0), -1.0, 1.0), np.sign(v))


def robust_term(beta, boundary_layer, s_xi) -> np.ndarray | None:
    """``beta o sat(s_xi / phi)``, the robust term of (37) added to pi; None without beta (or beta = 0).

    Parameters
    ----------
    beta, boundary_layer : ndarray, shape (n,), or None
        As validated by :func:`robust_gains`.
    s_xi : ndarray, shape (n,)
        Sliding variable in quasi-velocities.
    """
    if beta is None or not np.any(beta > 0):
        return None
    return beta * sat(s_xi, boundary_layer)


class EqualByValue:
    """Equality and hash of a frozen controller dataclass by its type and field values.

    The generated ``__eq__`` of a dataclass compares its ndarray fields with ``==`` and
    raises; its ``__hash__`` fails on them. Here arrays compare by shape and values, the model
    as the :class:`Vehicle` compares, and the hash agrees with the equality. Subclasses are
    declared ``@dataclass(frozen=True, eq=False)`` so that these methods are kept.
    """

    def _identity(self) -> tuple:
        key = [type(self)]
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(v, np.ndarray):
                v = (v.shape, (v + 0.0).tobytes())  # + 0.0: -0.0 and 0.0 are the same gain
            key.append(v)
        return tuple(key)

    def __eq__(self, other):
        if type(other) is not type(self):
            return NotImplemented
        return self._identity() == other._identity()

    def __hash__(self):
        return hash(self._identity())


@dataclass(frozen=True, eq=False)
class ControlSignal:
    """One evaluation of a control law, with the quantities the paper names.

    Attributes
    ----------
    tau_cmd, tau : ndarray, shape (n,)
        Commanded and applied (saturated) generalized forces (N, N m).
    lyapunov : float
        L of (20)/(30) (J).
    terms : dict
        Law-specific intermediate quantities (e.g. ``xi``, ``xi_r``, ``s_xi``, ``pi``).
    """

    tau_cmd: np.ndarray
    tau: np.ndarray
    lyapunov: float
    terms: dict = field(default_factory=dict)


@dataclass(frozen=True, eq=False)
class LawController(EqualByValue):
    """A law of the family (28): ``tau = M nu_r_dot + C nu_r + D nu_r + g + K_D s + k_I z``.

    Subclasses choose the velocity gain matrix ``K_D``. ``model`` is the
    controller's own vehicle model (the hats of (34)); it may differ from the plant.
    With ``beta`` the robust term of (37), ``Upsilon^-T (beta o sat(s_xi / phi))`` with
    ``phi = boundary_layer`` (:func:`robust_term`), is added (Upsilon = I for (38)).
    Two controllers are equal when their type, model and gains are (:class:`EqualByValue`).
    """

    model: Vehicle
    k_D: np.ndarray
    k_I: np.ndarray
    Lambda: np.ndarray
    tau_max: np.ndarray | None = None
    beta: np.ndarray | None = None
    boundary_layer: np.ndarray | None = None

    name = "law"

    def __post_init__(self):
        n = self.model.dof
        for g in ("k_D", "k_I", "Lambda"):
            object.__setattr__(self, g, positive_gain(getattr(self, g), n, g))
        if self.tau_max is not None:
            object.__setattr__(self, "tau_max", positive_gain(self.tau_max, n, "tau_max", "actuator limits"))
        beta, phi = robust_gains(self.beta, self.boundary_layer, n)
        object.__setattr__(self, "beta", beta)
        object.__setattr__(self, "boundary_layer", phi)

    @property
    def Upsilon_inv(self) -> np.ndarray:
        """``Upsilon^-1`` of the law's quasi-velocities (3) (I for (38)); ``s_xi = Upsilon^-1 s``."""
        return np.eye(self.model.dof)

    @property
    def K_D(self) -> np.ndarray:
        """Velocity gain matrix of the nu-form (28)."""
        raise NotImplementedError

    @property
    def gains(self) -> dict:
        """The gains as plain lists, for metadata."""
        out = {"k_D": self.k_D.tolist(), "k_I": self.k_I.tolist(), "Lambda": self.Lambda.tolist()}
        for g in ("beta", "boundary_layer"):
            if getattr(self, g) is not None:
                out[g] = getattr(self, g).tolist()
        return out

    def saturate(self, tau_cmd: np.ndarray) -> np.ndarray:
        """Clip each axis to ``+-tau_max`` (a copy, unchanged without limits).

        Parameters
        ----------
        tau_cmd : ndarray, shape (n,)
            Commanded generalized forces (N, N m).
        """
        if self.tau_max is None:
            return tau_cmd.copy()
        return np.clip(tau_cmd, -self.tau_max, self.tau_max)

    def lyapunov(self, s: np.ndarray, z: np.ndarray) -> float:
        """L of (30): ``1/2 s^T M s + 1/2 z^T k_I z`` with the controller's model M.

        Parameters
        ----------
        s : ndarray, shape (n,)
            Sliding variable ``nu~ + Lambda z`` (m/s, rad/s).
        z : ndarray, shape (n,)
            Integral (14) of the velocity error (m, rad).
        """
        return 0.5 * float(s @ self.model.M @ s) + 0.5 * float(z @ (self.k_I * z))

    def kernel_arrays(self) -> np.ndarray:
        """The law's constants as the flat array of :mod:`quasivel.engine._kernel` (``law_size(n)`` entries)."""
        return pack_law(self.model, self.K_D, self.k_I, self.Lambda, self.tau_max, layout.LAW28,
                        g3=self.k_I, beta=self.beta, boundary_layer=self.boundary_layer,
                        Upsilon_inv=self.Upsilon_inv)


def pack_law(model, K_D, k_I, Lambda, tau_max, kind, g1=None, g2=None, g3=None, model_terms=True,
             beta=None, boundary_layer=None, Upsilon_inv=None) -> np.ndarray:
    """Pack a law for the kernel: the model (or zeros), ``K_D`` (n x n), ``k_I``, ``Lambda``, limits, kind,
    gains, the robust term of (37) and ``Upsilon^-1``.

    Parameters
    ----------
    model : Vehicle
        The controller's own model (the hats of (34)).
    K_D : array_like, shape (n, n)
        Velocity gain matrix of (27)/(28).
    k_I, Lambda : array_like, shape (n,)
        Integral gain and the gain of ``nu_r = nu_d + Lambda z`` (15).
    tau_max : array_like, shape (n,) or None
        Actuator limits (N, N m); None for none.
    kind : int
        The law's kind, a constant of :mod:`quasivel.engine._kernel` (``LAW28``, ``PID``, ...).
    g1, g2, g3 : array_like, shape (n,), optional
        The kind's extra gains (see :func:`quasivel.engine._kernel.law_n`); default zeros.
    model_terms : bool
        Pack the model's M, D and g (False for a model-free law: zeros).
    beta, boundary_layer : array_like, shape (n,), optional
        The robust term of (37); its switch is on only if some ``beta_i > 0`` (else the
        kernel skips it and the law is unchanged to the bit). ``boundary_layer`` None or 0:
        the sign function.
    Upsilon_inv : array_like, shape (n, n), optional
        ``Upsilon^-1`` of the law (default I): ``s_xi = Upsilon^-1 s`` in the robust term
        and in the metric ``max_abs_s_xi_last_10s``.

    Returns
    -------
    ndarray, shape (law_size(n),)
    """
    n = model.dof
    z = np.zeros(n)
    tau_max = np.full(n, np.inf) if tau_max is None else np.asarray(tau_max, dtype=float)
    if model_terms:
        M, Dl, Dq = model.M.ravel(), model.linear_damping.ravel(), model.quadratic_damping.ravel()
        hydro = np.concatenate([[model.weight, model.buoyancy], model.r_g, model.r_b])
    else:
        M = Dl = Dq = np.zeros(n * n)
        hydro = np.zeros(8)
    robust = beta is not None and bool(np.any(np.asarray(beta) > 0))
    Ui = np.eye(n) if Upsilon_inv is None else np.asarray(Upsilon_inv, dtype=float)
    return np.concatenate([M, Dl, Dq, np.asarray(K_D, dtype=float).ravel(), hydro, k_I, Lambda, tau_max, [kind],
                           z if g1 is None else g1, z if g2 is None else g2, z if g3 is None else g3,
                           [1.0 if robust else 0.0], z if beta is None else beta,
                           z if boundary_layer is None else boundary_layer, Ui.ravel()])
