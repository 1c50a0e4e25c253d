"""Parametric uncertainty of a vehicle: ranges, the box they span, and random plants.

An :class:`UncertaintySpec` says how far each physical parameter of a
:class:`~quasivel.model.vehicle.Vehicle` may be from its nominal value, and
:meth:`UncertaintySpec.sample` draws one perturbed plant from it. It is the
input of a Monte Carlo robustness study of law (34) of Herman & Adamski (2017):
the controller keeps its model (the hats of (34)) while the plant varies, and of
the bound on the error terms of (37) (:func:`quasivel.studies.robust.robust_bound`).
Its text forms (the SPEC grammar of the command line and the ``[uncertainty]``
TOML table) are read by :mod:`quasivel.model.uncertainty`, which also re-exports
everything public here.

Every range is a :class:`Range` ``a`` with a distribution, or an :class:`Interval`:

* ``uniform`` (the default): factor ``1 + a u`` with ``u ~ U(-1, 1)``, i.e. ``+-a``;
* ``normal``: factor ``1 + a z`` with ``z ~ N(0, 1)``, i.e. ``a`` is the sigma;
* an interval ``[lo, hi]``: factor uniform in ``[lo, hi]`` (``mass=0.4..1.1``: 40 % to 110 %).

Factors are relative and multiply the nominal value, except for the centres of
gravity and buoyancy ``r_g``, ``r_b``, which get an absolute offset ``a u`` (m)
on each of x, y, z (a relative change of a zero coordinate would be no change);
their interval is one of offsets (m).

=====================  =========================================================
key                    what it changes
=====================  =========================================================
``mass``               m and the weight W = m g together (one factor); a buoyancy
                       derived as B = W (a neutrally buoyant vehicle whose file
                       omits B) follows W, as in :meth:`Vehicle.scaled`
``inertia``            each entry of I_g (3-DOF: I_z)
``r_g``, ``r_b``       each coordinate, absolute offset (m)
``added_mass``         each entry of M_A
``linear_damping``     each entry of D_lin
``quadratic_damping``  each entry of D_quad
``damping``            shorthand: both damping keys with the same range
``buoyancy``           B (one factor)
``current_speed``      the current of ``[environment]``: its velocity vector
                       (one factor; Gauss-Markov seed drawn per sample)
``noise_eta``,         the standard deviations of ``[sensors]`` on eta / nu (one
``noise_nu``           factor, >= 0; the noise seed drawn per sample)
=====================  =========================================================

The last three (:data:`CONDITIONS`) vary the conditions of a run, not the plant:
:meth:`UncertaintySpec.sample_conditions` draws them, the scenario must have the
table they vary, and they take no part in the box of :meth:`UncertaintySpec.vertices`.

Matrix entries get independent factors, the same for ``[i, j]`` and ``[j, i]``
so that the matrix stays symmetric; zero entries stay zero. A draw can therefore
make M indefinite or the damping non-dissipative, or (with a wide or normal
range) a mass negative: :meth:`UncertaintySpec.sample` then returns the status
``"invalid"`` and the reason, not an exception.

The box is around the scenario's plant, or (``around = "model"``) around the
controller's model, the hats of (34): :meth:`UncertaintySpec.nominal`.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, replace

import numpy as np

from .._config import _short
from ..errors import ConfigError
from .vehicle import Vehicle

__all__ = ["Range", "Interval", "UncertaintySpec", "DEFAULT_SPEC", "DISTRIBUTIONS", "PARAMETERS", "CONDITIONS",
           "AROUND", "MAX_VERTICES"]

#: Distributions of a :class:`Range`.
DISTRIBUTIONS = ("uniform", "normal")

#: Parameter keys in canonical order (the order of the random streams, see :meth:`UncertaintySpec.sample`).
PARAMETERS = ("mass", "inertia", "r_g", "r_b", "added_mass", "linear_damping", "quadratic_damping", "buoyancy")

#: Keys that vary a run's conditions (the scenario's current and sensor noise), drawn after the plant's streams.
CONDITIONS = ("current_speed", "noise_eta", "noise_nu")

#: Keys that stand for several parameters.
ALIASES = {"damping": ("linear_damping", "quadratic_damping")}

#: Keys whose range is an absolute offset (m) rather than a relative factor.
ABSOLUTE = frozenset({"r_g", "r_b"})

#: What the box is around: the scenario's plant, or the controller's model (the hats of (34)).
AROUND = ("plant", "model")

#: Largest width of a range: 10 = +-1000 % (relative) or 10 m (r_g, r_b); wider draws are no plant at all.
MAX_WIDTH = 10.0

#: Most vertices :meth:`UncertaintySpec.vertices` enumerates: 2^8, one lower/upper choice per parameter key.
MAX_VERTICES = 2 ** len(PARAMETERS)


@dataclass(frozen=True)
class Range:
    """One uncertain parameter: half-width (``uniform``) or sigma (``normal``).

    Parameters
    ----------
    width : float
        ``a >= 0``: relative (0.2 is 20 %), or metres for ``r_g`` and ``r_b``.
    distribution : {"uniform", "normal"}
        Factor ``1 + a u``, ``u ~ U(-1, 1)``, or ``1 + a z``, ``z ~ N(0, 1)``.
    """

    width: float
    distribution: str = "uniform"

    def __post_init__(self):
        w = self.width
        if isinstance(w, bool) or not isinstance(w, (int, float)) or w != w or w < 0:  # w != w: nan
            raise ConfigError(f"range must be a finite number >= 0, got {w!r}")
        if w > MAX_WIDTH:
            raise ConfigError(f"range must be <= {MAX_WIDTH:g} (1000 %, or {MAX_WIDTH:g} m for r_g, r_b), got {w!r}")
        object.__setattr__(self, "width", float(w))
        if self.distribution not in DISTRIBUTIONS:
            raise ConfigError(f"unknown distribution {self.distribution!r} (known: {', '.join(DISTRIBUTIONS)})")

    def variates(self, rng: np.random.Generator, shape) -> np.ndarray:
        """``a u`` or ``a z``: the relative change (or the offset in m).

        Parameters
        ----------
        rng : numpy.random.Generator
        shape : int, tuple or None
            None for a single float.
        """
        if self.distribution == "uniform":
            return self.width * rng.uniform(-1.0, 1.0, size=shape)
        return self.width * rng.standard_normal(size=shape)

    def draw(self, rng: np.random.Generator, shape, absolute: bool = False):
        """Factors ``1 + a u`` (or offsets ``a u`` in m when ``absolute``).

        Parameters
        ----------
        rng : numpy.random.Generator
        shape : int, tuple or None
            None for a single float.
        absolute : bool
            True for ``r_g``, ``r_b``.
        """
        v = self.variates(rng, shape)
        return v if absolute else 1.0 + v

    def bounds(self, absolute: bool = False) -> tuple[float, float]:
        """The lower and upper factor ``1 -+ a`` (offsets ``-+a`` when ``absolute``); uniform ranges only.

        Parameters
        ----------
        absolute : bool
            True for ``r_g``, ``r_b``.

        Raises
        ------
        ConfigError
            A normal range: it has no bounds.
        """
        if self.distribution != "uniform":
            raise ConfigError("a normal range has no bounds; a box needs uniform ranges or intervals lo..hi")
        return (-self.width, self.width) if absolute else (1.0 - self.width, 1.0 + self.width)

    def canonical(self) -> str:
        """``"a:dist"`` with ``a`` written exactly (``repr`` of the float)."""
        return f"{self.width!r}:{self.distribution}"

    def describe(self, absolute: bool = False) -> str:
        """``+-20 %``, ``sigma 0.05 m``.

        Parameters
        ----------
        absolute : bool
            True for ``r_g``, ``r_b`` (metres).
        """
        amount = f"{self.width:g} m" if absolute else f"{100 * self.width:g} %"
        return f"{'+-' if self.distribution == 'uniform' else 'sigma '}{amount}"


@dataclass(frozen=True)
class Interval:
    """One uncertain parameter with factors uniform in ``[low, high]`` (offsets in m for ``r_g``, ``r_b``).

    ``Interval(0.4, 1.1)`` for ``mass`` draws masses from 40 % to 110 % of the
    nominal one. Key-dependent limits (a factor >= 0, an offset within
    ``+-MAX_WIDTH`` m) are checked by :class:`UncertaintySpec`.

    Parameters
    ----------
    low, high : float
        Finite, ``low <= high``.
    """

    low: float
    high: float

    #: Intervals are always uniform.
    distribution = "uniform"

    def __post_init__(self):
        for k in ("low", "high"):
            v = getattr(self, k)
            try:
                x = float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else math.nan
            except OverflowError:  # an integer beyond the range of a float
                x = math.inf
            if not math.isfinite(x):
                raise ConfigError(f"interval ends must be finite numbers, got {_short(v, 40)}")
            object.__setattr__(self, k, x)
        if self.low > self.high:
            raise ConfigError(f"interval must be low..high with low <= high, got {self.low!r}..{self.high!r}")

    def draw(self, rng: np.random.Generator, shape, absolute: bool = False):
        """Factors (or offsets, m) uniform in ``[low, high]``; one uniform variate each, as :class:`Range`.

        Parameters
        ----------
        rng : numpy.random.Generator
        shape : int, tuple or None
            None for a single float.
        absolute : bool
            Unused (an interval says its ends).
        """
        return rng.uniform(self.low, self.high, size=shape)

    def bounds(self, absolute: bool = False) -> tuple[float, float]:
        """``(low, high)``.

        Parameters
        ----------
        absolute : bool
            Unused.
        """
        return self.low, self.high

    def canonical(self) -> str:
        """``"lo..hi"`` with the ends written exactly."""
        return f"{self.low!r}..{self.high!r}"

    def describe(self, absolute: bool = False) -> str:
        """``x0.4..1.1`` (``-0.05..0.05 m`` when ``absolute``).

        Parameters
        ----------
        absolute : bool
            True for ``r_g``, ``r_b`` (metres).
        """
        return f"{self.low:g}..{self.high:g} m" if absolute else f"x{self.low:g}..{self.high:g}"


def _check_for_key(key: str, r) -> None:
    """Limits of an interval that depend on the key: factors in [0, 1 + MAX_WIDTH], offsets within +-MAX_WIDTH m."""
    if not isinstance(r, Interval):
        return
    if key in ABSOLUTE:
        if max(abs(r.low), abs(r.high)) > MAX_WIDTH:
            raise ConfigError(f"offsets must be within +-{MAX_WIDTH:g} m, got {r.canonical()}", key=key)
    elif r.low < 0 or r.high > 1 + MAX_WIDTH:
        raise ConfigError(f"factors must be in [0, {1 + MAX_WIDTH:g}], got {r.canonical()}", key=key)


@dataclass(frozen=True)
class UncertaintySpec:
    """Ranges of the uncertain parameters of a vehicle; ``None`` means exactly nominal.

    See the module docstring for the meaning of each key. Build one directly,
    ``UncertaintySpec(mass=Range(0.2), added_mass=Range(0.3, "normal"))``, or
    from text with :func:`parse_spec` / :func:`load_spec`.

    ``around`` says what the ranges are around: ``"plant"`` (the scenario's
    plant), ``"model"`` (the controller's model, the hats of (34)), or None (not
    said: ``quasivel sweep`` takes the plant, ``quasivel robust-bound`` the model).
    """

    mass: Range | Interval | None = None
    inertia: Range | Interval | None = None
    r_g: Range | Interval | None = None
    r_b: Range | Interval | None = None
    added_mass: Range | Interval | None = None
    linear_damping: Range | Interval | None = None
    quadratic_damping: Range | Interval | None = None
    buoyancy: Range | Interval | None = None
    current_speed: Range | Interval | None = None
    noise_eta: Range | Interval | None = None
    noise_nu: Range | Interval | None = None
    around: str | None = None

    def __post_init__(self):
        for key in (*PARAMETERS, *CONDITIONS):
            r = getattr(self, key)
            if r is not None and not isinstance(r, (Range, Interval)):
                raise ConfigError(f"must be a Range, an Interval or None, got {r!r}", key=key)
            _check_for_key(key, r)
        if self.around is not None and self.around not in AROUND:
            raise ConfigError(f"must be one of {', '.join(AROUND)}, got {self.around!r}", key="around")

    # ----------------------------------------------------------------- text forms
    @property
    def ranges(self) -> dict[str, Range | Interval]:
        """The uncertain parameters of the plant, in canonical order."""
        return {k: getattr(self, k) for k in PARAMETERS if getattr(self, k) is not None}

    @property
    def conditions(self) -> dict[str, Range | Interval]:
        """The uncertain conditions of a run (:data:`CONDITIONS`), in canonical order."""
        return {k: getattr(self, k) for k in CONDITIONS if getattr(self, k) is not None}

    def canonical(self) -> str:
        """The SPEC as a string that :func:`parse_spec` reads back to an equal spec (``none`` if empty)."""
        items = [f"{k}={r.canonical()}" for k, r in {**self.ranges, **self.conditions}.items()]
        if self.around is not None:
            items.append(f"around={self.around}")
        return ",".join(items) if items else "none"

    def table(self) -> dict:
        """The SPEC as an ``[uncertainty]`` TOML table that :func:`spec_from_mapping` reads back to an equal spec.

        ``a`` for a uniform range, ``{ normal = a }``, ``[lo, hi]`` for an interval,
        both damping keys by name, and ``around`` when it is set.
        """
        out: dict = {}
        for k, r in {**self.ranges, **self.conditions}.items():
            if isinstance(r, Interval):
                out[k] = [r.low, r.high]
            else:
                out[k] = r.width if r.distribution == "uniform" else {r.distribution: r.width}
        if self.around is not None:
            out["around"] = self.around
        return out

    def describe(self) -> str:
        """Human-readable ranges, e.g. ``mass +-20 %, r_g sigma 0.05 m``."""
        out = [f"{k} {r.describe(k in ABSOLUTE)}" for k, r in {**self.ranges, **self.conditions}.items()]
        text = ", ".join(out) if out else "none (nominal plant)"
        if self.around == "model":
            text += " (around the controller's model)"
        return text

    # ----------------------------------------------------------------- the nominal vehicle
    def with_around(self, around: str | None) -> "UncertaintySpec":
        """This SPEC with ``around`` set (None: keep it).

        Parameters
        ----------
        around : {"plant", "model"} or None
        """
        return self if around is None else replace(self, around=around)

    def nominal(self, scenario, default: str = "plant") -> Vehicle:
        """The vehicle the ranges are around: the scenario's plant or its controller's model.

        Parameters
        ----------
        scenario : Scenario
            Supplies ``plant`` and ``controller.model``.
        default : {"plant", "model"}
            Used when :attr:`around` is None.
        """
        return scenario.controller.model if (self.around or default) == "model" else scenario.plant

    # ----------------------------------------------------------------- the box
    def bounds(self) -> dict[str, tuple[float, float]]:
        """Lower and upper factor (offset, m, for ``r_g``, ``r_b``) of every uncertain key.

        Raises
        ------
        ConfigError
            A normal range (no bounds), naming its key.
        """
        out = {}
        for k, r in self.ranges.items():
            try:
                out[k] = r.bounds(k in ABSOLUTE)
            except ConfigError as exc:
                raise ConfigError(exc.problem, key=k) from None
        return out

    def vertices(self) -> list[dict[str, float]]:
        """The vertices of the box: every combination of each key's lower/upper bound.

        Each vertex gives one value per key, applied to all the key's entries (every
        entry of M_A by the same factor; the same offset on x, y and z of ``r_g``):
        ``2^k`` vertices for ``k`` keys of non-zero width (at most :data:`MAX_VERTICES`);
        a key of zero width is at its one value in all of them.

        Raises
        ------
        ConfigError
            A normal range (no bounds), naming its key.
        """
        b = self.bounds()
        choices = [(k, (lo,) if lo == hi else (lo, hi)) for k, (lo, hi) in b.items()]
        return [dict(zip([k for k, _ in choices], combo)) for combo in itertools.product(*[c for _, c in choices])]

    def at(self, nominal: Vehicle, values: dict[str, float]) -> tuple[Vehicle | None, dict, str]:
        """The plant with each key's entries at one value (a vertex of :meth:`vertices`).

        Parameters
        ----------
        nominal : Vehicle
            The vehicle the box is around.
        values : dict
            ``{key: factor}`` (offset in m for ``r_g``, ``r_b``; applied to x, y and z).

        Returns
        -------
        vehicle, params, status
            As :meth:`sample`; ``params`` is ``values``.
        """
        unknown = sorted(set(values) - set(PARAMETERS))
        if unknown:
            raise ConfigError(f"unknown uncertain parameter (known: {', '.join(PARAMETERS)})", key=unknown[0])
        factors = {}
        for key, v in values.items():
            if key in ABSOLUTE:
                factors[key] = np.full(3, float(v))
            elif key in ("mass", "buoyancy") or (key == "inertia" and nominal.dof == 3):
                factors[key] = float(v)
            else:
                A = np.asarray(getattr(nominal, key), dtype=float)
                if A.any():
                    factors[key] = np.full(A.shape, float(v))
        return _perturbed(nominal, factors, {k: float(v) for k, v in values.items()})

    # ----------------------------------------------------------------- sampling
    def sample(self, nominal: Vehicle, rng: np.random.Generator) -> tuple[Vehicle | None, dict, str]:
        """Draw one perturbed plant.

        Parameters
        ----------
        nominal : Vehicle
            The plant around which the parameters vary (:meth:`nominal`).
        rng : numpy.random.Generator
            Consumed in a fixed way: one child stream per key of :data:`PARAMETERS`
            (``rng.spawn``), whether or not the key is uncertain. The draws of a
            key therefore do not depend on the other keys of the SPEC, and
            changing only a width rescales the same draws (common random numbers).

        Returns
        -------
        vehicle : Vehicle or None
            The perturbed plant; ``None`` if the draw is not a valid vehicle.
        params : dict
            The draws, as plain floats / lists: a factor for ``mass`` and
            ``buoyancy``; offsets (m) ``[dx, dy, dz]`` for ``r_g``, ``r_b``;
            for a matrix, its diagonal factors (list of n) when the nominal
            matrix is diagonal, else the symmetric matrix of factors, with
            ``None`` for entries that are zero (and so stay zero); a matrix that
            is all zero is left out. For an invalid draw also ``"reason"``: the
            validation message.
        status : {"ok", "invalid"}
        """
        streams = rng.spawn(len(PARAMETERS))
        n = nominal.dof
        factors, params = {}, {}
        for key, sub in zip(PARAMETERS, streams):
            r = getattr(self, key)
            if r is None:
                continue
            if key in ("mass", "buoyancy") or (key == "inertia" and n == 3):
                f = float(r.draw(sub, None))
                factors[key] = params[key] = f
            elif key in ABSOLUTE:
                d = r.draw(sub, 3, absolute=True)
                factors[key] = d
                params[key] = d.tolist()
            else:
                A = np.asarray(getattr(nominal, key), dtype=float)
                if not A.any():
                    continue  # all zero: nothing to perturb
                F = r.draw(sub, (A.shape[0], A.shape[0]))
                F = np.triu(F) + np.triu(F, 1).T  # the same factor for [i, j] and [j, i]
                factors[key] = F
                shown = np.diag(F) if _is_diagonal(A) else F
                nonzero = np.diag(A) != 0 if _is_diagonal(A) else A != 0
                params[key] = _nan_to_none(np.where(nonzero, shown, np.nan).tolist())
        return _perturbed(nominal, factors, params)

    # ----------------------------------------------------------------- the conditions of a run
    def check_conditions(self, scenario) -> None:
        """Refuse a condition key whose table the scenario lacks (``current_speed`` needs ``[environment]``).

        Parameters
        ----------
        scenario : Scenario
            Its ``options["environment"]`` and ``options["sensors"]``.
        """
        for key in self.conditions:
            table = "environment" if key == "current_speed" else "sensors"
            if scenario.options.get(table) is None:
                raise ConfigError(f"scenario '{scenario.name}' has no [{table}] table to vary", key=key)

    def sample_conditions(self, scenario, rng: np.random.Generator) -> tuple[object, object, dict]:
        """The current and the sensors of one run: the scenario's, scaled by the draws of :data:`CONDITIONS`.

        Parameters
        ----------
        scenario : Scenario
            Supplies ``options["environment"]`` (a Current) and ``options["sensors"]`` (Sensors).
        rng : numpy.random.Generator
            A fresh generator of the sample, as given to :meth:`sample`: its streams
            ``len(PARAMETERS) ..`` (one per key of :data:`CONDITIONS`, after the plant's) are used,
            so the plant's draws do not change when a condition key is added.

        Returns
        -------
        environment, sensors, params
            The Current (or None), the Sensors (or None) and the draws (a factor per key;
            a negative noise factor of a normal range becomes 0).
        """
        self.check_conditions(scenario)
        env, sens = scenario.options.get("environment"), scenario.options.get("sensors")
        params = {}
        streams = rng.spawn(len(PARAMETERS) + len(CONDITIONS))[len(PARAMETERS):]
        for key, sub in zip(CONDITIONS, streams):
            r = getattr(self, key)
            if r is None:
                continue
            f = float(r.draw(sub, None))
            seed = int(sub.integers(2**63))  # the noise (Gauss-Markov) realisation varies with the sample too
            if key == "current_speed":
                try:
                    env = replace(env, velocity=np.asarray(env.velocity, dtype=float) * f, seed=seed)
                except ConfigError as exc:  # e.g. a speed beyond the Gauss-Markov speed_max
                    raise ConfigError(f"factor {f:.4g} makes no valid current: {exc.problem}", key=key) from None
            else:
                f = max(f, 0.0)
                sens = replace(sens, **{key: np.asarray(getattr(sens, key), dtype=float) * f}, seed=seed)
            params[key] = f
        return env, sens, params


def _perturbed(nominal: Vehicle, factors: dict, params: dict) -> tuple[Vehicle | None, dict, str]:
    """``nominal`` with the factors (offsets for r_g, r_b) applied; W and B follow the mass as in Vehicle.scaled."""
    new = {}
    for key, f in factors.items():
        if key == "mass":
            new["mass"], new["weight"] = nominal.mass * f, nominal.weight * f
        elif key == "buoyancy":
            new["buoyancy"] = nominal.buoyancy * f
        elif key in ABSOLUTE:
            new[key] = getattr(nominal, key) + f
        elif key == "inertia" and nominal.dof == 3:
            new[key] = nominal.inertia * f  # I_z, a float
        else:
            new[key] = np.asarray(getattr(nominal, key), dtype=float) * f
    if not new:
        return nominal, params, "ok"
    if "mass" in new and "buoyancy" not in new:
        # a buoyancy derived as B = W (neutrally buoyant, B omitted from the file) follows W, as in
        # Vehicle.scaled; a given B = rho g V is a property of the displaced volume and is kept
        new["buoyancy"] = new["weight"] if nominal.buoyancy_derived else nominal.buoyancy
    try:
        return nominal.replace(**new), params, "ok"
    except ConfigError as exc:
        return None, {**params, "reason": str(exc)}, "invalid"


def _nan_to_none(x):
    if isinstance(x, list):
        return [_nan_to_none(v) for v in x]
    return None if math.isnan(x) else x


def _is_diagonal(A: np.ndarray) -> bool:
    return not np.any(A - np.diag(np.diag(A)))


#: The SPEC used when none is given: +-10 % mass (and weight), +-20 % inertia,
#: +-30 % added mass, +-50 % damping, +-2 % buoyancy, all uniform. The centre of
#: gravity is left out: its range is a length (m) that depends on the vehicle.
DEFAULT_SPEC = UncertaintySpec(
    mass=Range(0.1), inertia=Range(0.2), added_mass=Range(0.3),
    linear_damping=Range(0.5), quadratic_damping=Range(0.5), buoyancy=Range(0.02),
)
