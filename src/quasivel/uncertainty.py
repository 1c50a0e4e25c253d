"""Parametric uncertainty of a vehicle: ranges, the SPEC grammar, and random plants.

An :class:`UncertaintySpec` says how far each physical parameter of a
:class:`~quasivel.vehicle.Vehicle` may be from its nominal value, and
:meth:`UncertaintySpec.sample` draws one perturbed plant from it. It is the
input of a Monte Carlo robustness study of law (34) of Herman & Adamski (2017):
the controller keeps its model (the hats of (34)) while the plant varies.

Every range is a :class:`Range` ``a`` with a distribution:

* ``uniform`` (the default): factor ``1 + a u`` with ``u ~ U(-1, 1)``, i.e. ``+-a``;
* ``normal``: factor ``1 + a z`` with ``z ~ N(0, 1)``, i.e. ``a`` is the sigma.

Factors are relative and multiply the nominal value, except for the centres of
gravity and buoyancy ``r_g``, ``r_b``, which get an absolute offset ``a u`` (m)
on each of x, y, z (a relative change of a zero coordinate would be no change).

=====================  =========================================================
key                    what it changes
=====================  =========================================================
``mass``               m and the weight W = m g together (one factor)
``inertia``            each entry of I_g (3-DOF: I_z)
``r_g``, ``r_b``       each coordinate, absolute offset (m)
``added_mass``         each entry of M_A
``linear_damping``     each entry of D_lin
``quadratic_damping``  each entry of D_quad
``damping``            shorthand: both damping keys with the same range
``buoyancy``           B (one factor)
=====================  =========================================================

Matrix entries get independent factors, the same for ``[i, j]`` and ``[j, i]``
so that the matrix stays symmetric; zero entries stay zero. A draw can therefore
make M indefinite or the damping non-dissipative, or (with a wide or normal
range) a mass negative: :meth:`UncertaintySpec.sample` then returns the status
``"invalid"`` and the reason, not an exception.

On the command line a SPEC is ``key=a[:dist],key=a[:dist],...``, for example
``mass=0.2,added_mass=0.3:normal,damping=50%``; ``none`` is the empty SPEC and
``default`` is :data:`DEFAULT_SPEC`. In TOML it is a table::

    [uncertainty]
    mass = 0.2                       # uniform +-20 %
    added_mass = { normal = 0.3 }    # sigma 30 %
    damping = "0.5:uniform"          # the command-line form also works
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import _config
from .errors import ConfigError
from .vehicle import Vehicle

__all__ = ["Range", "UncertaintySpec", "DEFAULT_SPEC", "DISTRIBUTIONS", "PARAMETERS", "parse_spec", "load_spec",
           "spec_from_mapping", "spec_from_toml_data"]

#: Distributions of a :class:`Range`.
DISTRIBUTIONS = ("uniform", "normal")

#: Parameter keys in canonical order (the order of the random streams, see :meth:`UncertaintySpec.sample`).
PARAMETERS = ("mass", "inertia", "r_g", "r_b", "added_mass", "linear_damping", "quadratic_damping", "buoyancy")

#: Keys that stand for several parameters.
ALIASES = {"damping": ("linear_damping", "quadratic_damping")}

#: Keys whose range is an absolute offset (m) rather than a relative factor.
ABSOLUTE = frozenset({"r_g", "r_b"})


#: Largest width of a range: 10 = +-1000 % (relative) or 10 m (r_g, r_b); wider draws are no plant at all.
MAX_WIDTH = 10.0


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

    def canonical(self) -> str:
        """``"a:dist"`` with ``a`` written exactly (``repr`` of the float)."""
        return f"{self.width!r}:{self.distribution}"


@dataclass(frozen=True)
class UncertaintySpec:
    """Ranges of the uncertain parameters of a vehicle; ``None`` means exactly nominal.

    See the module docstring for the meaning of each key. Build one directly,
    ``UncertaintySpec(mass=Range(0.2), added_mass=Range(0.3, "normal"))``, or
    from text with :func:`parse_spec` / :func:`load_spec`.
    """

    mass: Range | None = None
    inertia: Range | None = None
    r_g: Range | None = None
    r_b: Range | None = None
    added_mass: Range | None = None
    linear_damping: Range | None = None
    quadratic_damping: Range | None = None
    buoyancy: Range | None = None

    def __post_init__(self):
        for key in PARAMETERS:
            r = getattr(self, key)
            if r is not None and not isinstance(r, Range):
                raise ConfigError(f"must be a Range or None, got {r!r}", key=key)

    # ----------------------------------------------------------------- text forms
    @property
    def ranges(self) -> dict[str, Range]:
        """The uncertain parameters, in canonical order."""
        return {k: getattr(self, k) for k in PARAMETERS if getattr(self, k) is not None}

    def canonical(self) -> str:
        """The SPEC as a string that :func:`parse_spec` reads back to an equal spec (``none`` if empty)."""
        items = [f"{k}={r.canonical()}" for k, r in self.ranges.items()]
        return ",".join(items) if items else "none"

    def describe(self) -> str:
        """Human-readable ranges, e.g. ``mass +-20 %, r_g sigma 0.05 m``."""
        out = []
        for k, r in self.ranges.items():
            amount = f"{r.width:g} m" if k in ABSOLUTE else f"{100 * r.width:g} %"
            out.append(f"{k} {'+-' if r.distribution == 'uniform' else 'sigma '}{amount}")
        return ", ".join(out) if out else "none (nominal plant)"

    # ----------------------------------------------------------------- sampling
    def sample(self, nominal: Vehicle, rng: np.random.Generator) -> tuple[Vehicle | None, dict, str]:
        """Draw one perturbed plant.

        Parameters
        ----------
        nominal : Vehicle
            The plant around which the parameters vary.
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
        new, params = {}, {}
        for key, sub in zip(PARAMETERS, streams):
            r = getattr(self, key)
            if r is None:
                continue
            if key == "mass":
                f = 1.0 + float(r.variates(sub, None))
                new["mass"], new["weight"] = nominal.mass * f, nominal.weight * f
                params[key] = f
            elif key == "buoyancy":
                f = 1.0 + float(r.variates(sub, None))
                new["buoyancy"] = nominal.buoyancy * f
                params[key] = f
            elif key in ABSOLUTE:
                d = r.variates(sub, 3)
                new[key] = getattr(nominal, key) + d
                params[key] = d.tolist()
            elif key == "inertia" and n == 3:
                f = 1.0 + float(r.variates(sub, None))
                new[key] = nominal.inertia * f
                params[key] = f
            else:
                A = np.asarray(getattr(nominal, key), dtype=float)
                if not A.any():
                    continue  # all zero: nothing to perturb
                F = _symmetric_factors(r, sub, A.shape[0])
                new[key] = A * F
                shown = np.diag(F) if _is_diagonal(A) else F
                nonzero = np.diag(A) != 0 if _is_diagonal(A) else A != 0
                params[key] = _nan_to_none(np.where(nonzero, shown, np.nan).tolist())
        if not new:
            return nominal, params, "ok"
        if "mass" in new and "buoyancy" not in new:
            new["buoyancy"] = nominal.buoyancy  # B = rho g V does not follow the mass, even where B = W
        try:
            return nominal.replace(**new), params, "ok"
        except ConfigError as exc:
            return None, {**params, "reason": str(exc)}, "invalid"


def _symmetric_factors(r: Range, rng: np.random.Generator, k: int) -> np.ndarray:
    """k x k factors ``1 + a u_ij`` with ``u_ij = u_ji`` (the upper triangle of k*k draws)."""
    U = r.variates(rng, (k, k))
    U = np.triu(U) + np.triu(U, 1).T
    return 1.0 + U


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

_NUMBER = re.compile(r"^[+-]?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?%?$")


def _range_from_text(text: str, key: str, source: str) -> Range:
    """``"0.2"``, ``"20%"``, ``"0.3:normal"``."""
    value, _, dist = text.strip().partition(":")
    value, dist = value.strip(), dist.strip() or "uniform"
    if not _NUMBER.match(value):
        raise ConfigError(f"range must be a number such as 0.2 or 20%, got {value!r}", source=source, key=key)
    width = float(value.rstrip("%")) / (100.0 if value.endswith("%") else 1.0)
    try:
        return Range(width, dist)
    except ConfigError as exc:
        raise ConfigError(exc.problem, source=source, key=key) from None


def _build(entries: list[tuple[str, Range]], source: str) -> UncertaintySpec:
    fields: dict[str, Range] = {}
    given: dict[str, str] = {}  # parameter -> the key that set it
    for key, r in entries:
        if key not in PARAMETERS and key not in ALIASES:
            known = ", ".join((*PARAMETERS, *ALIASES))
            raise ConfigError(f"unknown uncertain parameter (known: {known})", source=source, key=key)
        for p in ALIASES.get(key, (key,)):
            if p in given:
                what = "given twice" if given[p] == key else f"also set by '{given[p]}'"
                raise ConfigError(f"{p} is {what}", source=source, key=key)
            given[p] = key
            fields[p] = r
    return UncertaintySpec(**fields)


def parse_spec(text: str, *, source: str = "uncertainty SPEC") -> UncertaintySpec:
    """Read a SPEC string: ``none``, ``default``, or ``key=a[:uniform|normal],...``.

    Parameters
    ----------
    text : str
        E.g. ``"mass=0.2,added_mass=0.3:normal,damping=50%"``.
    source : str
        Where the text came from, for the error messages.

    Raises
    ------
    ConfigError
        Naming the key and the problem (unknown key, bad number, negative
        range, unknown distribution, a key given twice).
    """
    text = text.strip()
    if text in ("none", ""):
        return UncertaintySpec()
    if text == "default":
        return DEFAULT_SPEC
    entries = []
    for item in text.split(","):
        key, eq, value = item.partition("=")
        key = key.strip()
        if not eq or not key:
            raise ConfigError(f"each item must be key=range[:uniform|normal], got {item.strip()!r}", source=source)
        entries.append((key, _range_from_text(value, key, source)))
    return _build(entries, source)


def spec_from_mapping(table: dict, *, source: str = "[uncertainty]", prefix: str | None = None) -> UncertaintySpec:
    """A SPEC from a TOML table: ``key = a``, ``key = { uniform = a }``, ``{ normal = s }`` or ``"a:dist"``.

    Parameters
    ----------
    table : dict
        The parsed ``[uncertainty]`` table.
    source : str
        Where it came from, for the error messages.
    prefix : str, optional
        Dotted key of the table in its file (``"uncertainty"``), prefixed to the keys of the errors.
    """
    if not isinstance(table, dict):
        raise ConfigError("must be a table, e.g. [uncertainty] mass = 0.2", source=source, key=prefix)
    try:
        return _spec_from_mapping(table, source)
    except ConfigError as exc:
        if not prefix:
            raise
        raise ConfigError(exc.problem, source=exc.source, key=f"{prefix}.{exc.key}" if exc.key else prefix) from None


def _spec_from_mapping(table: dict, source: str) -> UncertaintySpec:
    entries = []
    for key, v in table.items():
        if isinstance(v, str):
            r = _range_from_text(v, key, source)
        elif isinstance(v, dict):
            if len(v) != 1 or next(iter(v)) not in DISTRIBUTIONS:
                raise ConfigError("a table range must be { uniform = a } or { normal = sigma }", source=source,
                                  key=key)
            dist, w = next(iter(v.items()))
            try:
                r = Range(w, dist)
            except ConfigError as exc:
                raise ConfigError(exc.problem, source=source, key=f"{key}.{dist}") from None
        else:
            try:
                r = Range(v)
            except ConfigError as exc:
                raise ConfigError(exc.problem, source=source, key=key) from None
        entries.append((key, r))
    return _build(entries, source)


def spec_from_toml_data(data: dict, *, source: str) -> UncertaintySpec | None:
    """The SPEC of the ``[uncertainty]`` table of a parsed TOML file, or None if it has none.

    Parameters
    ----------
    data : dict
        The parsed file.
    source : str
        Its path, for the error messages.
    """
    table = data.get("uncertainty")
    if table is None:
        return None
    return spec_from_mapping(table, source=source, prefix="uncertainty")


def load_spec(spec: str | Path | UncertaintySpec | None) -> UncertaintySpec:
    """A SPEC from a SPEC string, a TOML file (``*.toml`` or an existing path), or None (the default).

    A SPEC file holds an ``[uncertainty]`` table and nothing else, unless it is a
    scenario file (it has ``vehicle``): then its other keys are the scenario's.

    Parameters
    ----------
    spec : str, Path, UncertaintySpec or None
        A SPEC string, a ``*.toml`` file (or any existing file path without ``=``),
        a spec (returned as is), or None for :data:`DEFAULT_SPEC`.
    """
    if spec is None:
        return DEFAULT_SPEC
    if isinstance(spec, UncertaintySpec):
        return spec
    text = str(spec)
    path = Path(text)
    if text.endswith(".toml") or ("=" not in text and path.is_file()):
        data = _config.read_toml(path)
        found = spec_from_toml_data(data, source=str(path))
        if found is None:
            raise ConfigError("has no [uncertainty] table", source=str(path))
        extra = sorted(set(data) - {"uncertainty"})
        if extra and "vehicle" not in data:
            raise ConfigError("unknown key (a SPEC file holds only an [uncertainty] table)", source=str(path),
                              key=extra[0])
        return found
    return parse_spec(text, source="--uncertainty")
