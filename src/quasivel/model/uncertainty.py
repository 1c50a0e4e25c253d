"""Parametric uncertainty of a vehicle: the SPEC grammar, and the public entry point.

The model (:class:`Range`, :class:`Interval`, :class:`UncertaintySpec`, what each key
changes and how a plant is drawn) lives in :mod:`quasivel.model.uncertainty_spec` and is
re-exported here; this module reads its text forms.

On the command line a SPEC is ``key=a[:dist],key=lo..hi,...``, for example
``mass=0.2,added_mass=0.3:normal,damping=50%`` or ``mass=0.4..1.1,around=model``;
``none`` is the empty SPEC and ``default`` is :data:`DEFAULT_SPEC`. In TOML it is a table::

    [uncertainty]
    mass = 0.2                       # uniform +-20 %
    added_mass = { normal = 0.3 }    # sigma 30 %
    inertia = [0.4, 1.1]             # uniform factor in [0.4, 1.1]; also { uniform = [0.4, 1.1] }
    damping = "0.5:uniform"          # the command-line form also works
    around = "model"                 # the box is around the controller's model (default: the plant)
    current_speed = [0.0, 2.0]       # the [environment] current times a factor uniform in [0, 2]
    noise_nu = 0.5                   # the [sensors] noise on nu times 1 +- 0.5
"""

from __future__ import annotations

import re
from pathlib import Path

from .. import _config
from ..errors import ConfigError
# the model, re-exported: `from quasivel.model.uncertainty import ...` is its public path (ABSOLUTE, MAX_WIDTH too)
from .uncertainty_spec import (ABSOLUTE, ALIASES, AROUND, CONDITIONS, DEFAULT_SPEC, DISTRIBUTIONS, MAX_VERTICES,
                               MAX_WIDTH, PARAMETERS, Interval, Range, UncertaintySpec)

__all__ = ["Range", "Interval", "UncertaintySpec", "DEFAULT_SPEC", "DISTRIBUTIONS", "PARAMETERS", "CONDITIONS", "AROUND",
           "MAX_VERTICES", "parse_spec", "load_spec", "spec_from_mapping", "spec_from_toml_data"]

_NUMBER = re.compile(r"^[+-]?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?%?$")


def _number(text: str, key: str, source: str, what: str) -> float:
    text = text.strip()
    if not _NUMBER.match(text):
        raise ConfigError(f"{what} must be a number such as 0.2 or 20%, got {text!r}", source=source, key=key)
    return float(text.rstrip("%")) / (100.0 if text.endswith("%") else 1.0)


def _range_from_text(text: str, key: str, source: str) -> Range | Interval:
    """``"0.2"``, ``"20%"``, ``"0.3:normal"``, ``"0.4..1.1"`` (``"0.4..1.1:uniform"``)."""
    value, _, dist = text.strip().partition(":")
    value, dist = value.strip(), dist.strip() or "uniform"
    try:
        if ".." in value:
            lo, _, hi = value.partition("..")
            if dist != "uniform":
                raise ConfigError(f"an interval lo..hi is uniform, got distribution {dist!r}", key=key)
            return Interval(_number(lo, key, source, "interval end"), _number(hi, key, source, "interval end"))
        return Range(_number(value, key, source, "range"), dist)
    except ConfigError as exc:
        raise ConfigError(exc.problem, source=source, key=key) from None


def _build(entries: list[tuple[str, object]], source: str, around: str | None = None) -> UncertaintySpec:
    fields: dict[str, Range | Interval] = {}
    given: dict[str, str] = {}  # parameter -> the key that set it
    for key, r in entries:
        if key not in PARAMETERS and key not in ALIASES and key not in CONDITIONS:
            known = ", ".join((*PARAMETERS, *ALIASES, *CONDITIONS, "around"))
            raise ConfigError(f"unknown uncertain parameter (known: {known})", source=source, key=key)
        for p in ALIASES.get(key, (key,)):
            if p in given:
                what = "given twice" if given[p] == key else f"also set by '{given[p]}'"
                raise ConfigError(f"{p} is {what}", source=source, key=key)
            given[p] = key
            fields[p] = r
    try:
        return UncertaintySpec(**fields, around=around)
    except ConfigError as exc:
        key = exc.key if exc.key == "around" else given.get(exc.key, exc.key)
        raise ConfigError(exc.problem, source=source, key=key) from None


def _around(value, source: str) -> str:
    if value not in AROUND:
        raise ConfigError(f"must be \"plant\" or \"model\", got {value!r}", source=source, key="around")
    return value


def parse_spec(text: str, *, source: str = "uncertainty SPEC") -> UncertaintySpec:
    """Read a SPEC string: ``none``, ``default``, or ``key=a[:uniform|normal],key=lo..hi,...[,around=model]``.

    Parameters
    ----------
    text : str
        E.g. ``"mass=0.2,added_mass=0.3:normal,damping=50%"`` or ``"mass=0.4..1.1,around=model"``.
    source : str
        Where the text came from, for the error messages.

    Raises
    ------
    ConfigError
        Naming the key and the problem (unknown key, bad number, negative
        range, unknown distribution, a key given twice, an interval with low > high).
    """
    text = text.strip()
    if text in ("none", ""):
        return UncertaintySpec()
    if text == "default":
        return DEFAULT_SPEC
    entries, around = [], None
    for item in text.split(","):
        key, eq, value = item.partition("=")
        key = key.strip()
        if not eq or not key:
            raise ConfigError(f"each item must be key=range[:uniform|normal] or key=lo..hi, got {item.strip()!r}",
                              source=source)
        if key == "around":
            if around is not None:
                raise ConfigError("around is given twice", source=source, key=key)
            around = _around(value.strip(), source)
            continue
        entries.append((key, _range_from_text(value, key, source)))
    return _build(entries, source, around)


def spec_from_mapping(table: dict, *, source: str = "[uncertainty]", prefix: str | None = None) -> UncertaintySpec:
    """A SPEC from a TOML table: ``key = a``, ``key = [lo, hi]``, ``{ uniform = a }``, ``{ uniform = [lo, hi] }``,
    ``{ normal = s }`` or the command-line text (``"a:dist"``, ``"lo..hi"``); ``around = "plant" | "model"``.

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


def _interval_from_list(v: list, key: str, source: str) -> Interval:
    if len(v) != 2:
        raise ConfigError(f"an interval must be [lo, hi], got {len(v)} entries", source=source, key=key)
    try:
        return Interval(*v)
    except ConfigError as exc:
        raise ConfigError(exc.problem, source=source, key=key) from None


def _spec_from_mapping(table: dict, source: str) -> UncertaintySpec:
    entries, around = [], None
    for key, v in table.items():
        if key == "around":
            around = _around(v, source)
        elif isinstance(v, str):
            entries.append((key, _range_from_text(v, key, source)))
        elif isinstance(v, list):
            entries.append((key, _interval_from_list(v, key, source)))
        elif isinstance(v, dict):
            if len(v) != 1 or next(iter(v)) not in DISTRIBUTIONS:
                raise ConfigError("a table range must be { uniform = a }, { uniform = [lo, hi] } or "
                                  "{ normal = sigma }", source=source, key=key)
            dist, w = next(iter(v.items()))
            if isinstance(w, list):
                if dist != "uniform":
                    raise ConfigError("an interval [lo, hi] is uniform: { uniform = [lo, hi] }", source=source,
                                      key=f"{key}.{dist}")
                entries.append((key, _interval_from_list(w, f"{key}.{dist}", source)))
                continue
            try:
                entries.append((key, Range(w, dist)))
            except ConfigError as exc:
                raise ConfigError(exc.problem, source=source, key=f"{key}.{dist}") from None
        else:
            try:
                entries.append((key, Range(v)))
            except ConfigError as exc:
                raise ConfigError(exc.problem, source=source, key=key) from None
    return _build(entries, source, around)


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
