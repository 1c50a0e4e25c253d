"""Typed, closed configuration files: TOML in, pydantic models, one readable error out.

Shared by vehicle files (:mod:`quasivel.model.vehicle`) and scenario files
(:mod:`quasivel.sim.scenarios`). Unknown keys are rejected; every error becomes a
:class:`~quasivel.errors.ConfigError` naming the file and the dotted key.
"""

from __future__ import annotations

import tomllib
from importlib import resources
from pathlib import Path
from typing import Any, TypeVar

import pydantic

from .errors import ConfigError

__all__ = ["Closed", "read_toml", "parse", "builtin_path", "builtin_names"]

T = TypeVar("T", bound=pydantic.BaseModel)


class Closed(pydantic.BaseModel):
    """Base of every file schema: unknown keys are errors, values are not coerced from strings."""

    model_config = pydantic.ConfigDict(extra="forbid", frozen=True, strict=True)


def read_toml(path: Path) -> dict[str, Any]:
    """Read a TOML file; a missing file or a syntax error becomes a ConfigError."""
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except FileNotFoundError:
        raise ConfigError("file not found", source=str(path)) from None
    except IsADirectoryError:
        raise ConfigError("is a directory, expected a TOML file", source=str(path)) from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"not valid TOML: {exc}", source=str(path)) from None
    except RecursionError:  # tomllib parses nested arrays recursively
        raise ConfigError(f"arrays or tables nested more than {MAX_DEPTH} deep: no key of a quasivel file is",
                          source=str(path)) from None
    except UnicodeDecodeError as exc:  # tomllib decodes the bytes as UTF-8 before parsing
        raise ConfigError(f"not a UTF-8 text file (byte 0x{exc.object[exc.start]:02x} at offset {exc.start}); "
                          "a TOML file must be UTF-8 text", source=str(path)) from None
    except ValueError as exc:  # e.g. a NUL character in the path
        raise ConfigError(f"not a usable file path: {exc}", source=repr(str(path))) from None
    except OSError as exc:
        raise ConfigError(f"cannot be read: {exc.strerror or exc}", source=str(path)) from None


#: The deepest nesting of arrays and tables a file may have (a vehicle's matrices are 3 deep).
MAX_DEPTH = 16


def nesting_depth(data: Any) -> int:
    """How deeply arrays and tables nest in a parsed document (iteratively: any depth is safe)."""
    deepest, stack = 0, [(data, 0)]
    while stack:
        item, depth = stack.pop()
        deepest = max(deepest, depth)
        if depth > MAX_DEPTH:
            return depth
        if isinstance(item, dict):
            stack.extend((v, depth + 1) for v in item.values())
        elif isinstance(item, list):
            stack.extend((v, depth + 1) for v in item)
    return deepest


#: TOML integers are 64-bit (TOML 1.0); Python's tomllib reads any size, which no float can hold.
_INT64 = (-(2**63), 2**63 - 1)


def _integer_out_of_range(data: Any, path: tuple = ()) -> str | None:
    """The dotted key of the first integer outside 64 bits in a parsed document, or None."""
    if isinstance(data, dict):
        items = data.items()
    elif isinstance(data, list):
        items = enumerate(data)
    else:
        return None if isinstance(data, bool) or not isinstance(data, int) or _INT64[0] <= data <= _INT64[1] else \
            _dotted(path)
    for k, v in items:
        found = _integer_out_of_range(v, (*path, k))
        if found is not None:
            return found
    return None


def _dotted(loc) -> str:
    """``("plant", "added_mass", 2, 0)`` -> ``"plant.added_mass[2][0]"``."""
    out = ""
    for p in loc:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out


def _short(x, width: int = 60) -> str:
    r = repr(x)
    return r if len(r) <= width else r[: width - 3] + "..."


def _is_branch_label(part) -> bool:
    """Pydantic names the member of a union it tried (``float``, ``list[float]``, ``function-...``)."""
    return isinstance(part, str) and (part in ("float", "int", "str", "bool", "none", "dict") or "[" in part
                                      or part.startswith("function-"))


def _describe(err: dict) -> tuple[str, str]:
    key = _dotted([p for p in err["loc"] if not _is_branch_label(p)])
    kind = err["type"]
    if kind == "extra_forbidden":
        return key, "unknown key"
    if kind == "missing":
        return key, "required key is missing"
    msg = err["msg"]
    if msg.startswith("Value error, "):
        msg = msg[len("Value error, ") :]
    return key, f"{msg} (got {_short(err.get('input'))})" if kind.endswith("_type") else msg


def _most_specific(errors: list[dict]) -> dict:
    """Of the errors of the first failing key, the deepest: for a union (a number, a list or a list of
    rows) it is the member that matches the shape of the value, not the first one tried."""
    first = errors[0]["loc"][:1]
    same = [e for e in errors if e["loc"][:1] == first]
    return max(same, key=lambda e: len(e["loc"]))


def parse(model: type[T], data: dict[str, Any], *, source: str | None, prefix: str | None = None) -> T:
    """Validate ``data`` against ``model``; the first problem becomes a ConfigError."""
    if nesting_depth(data) > MAX_DEPTH:
        raise ConfigError(f"arrays or tables nested more than {MAX_DEPTH} deep: no key of a quasivel file is",
                          source=source, key=prefix)
    big = _integer_out_of_range(data)
    if big is not None:
        key = f"{prefix}.{big}" if prefix else big
        raise ConfigError("integer out of range (TOML integers are 64-bit; write a float such as 1e30)",
                          source=source, key=key)
    try:
        return model.model_validate(data)
    except pydantic.ValidationError as exc:
        key, problem = _describe(_most_specific(exc.errors()))
        if prefix:
            key = f"{prefix}.{key}" if key else prefix
        raise ConfigError(problem, source=source, key=key or None) from None


def builtin_path(kind: str, name: str) -> Path | None:
    """Path of the built-in ``data/<kind>/<name>.toml``, or None."""
    p = resources.files("quasivel") / "data" / kind / f"{name}.toml"
    return Path(str(p)) if p.is_file() else None


def builtin_names(kind: str) -> list[str]:
    """Names of the built-in files of one kind (``vehicles`` or ``scenarios``)."""
    d = resources.files("quasivel") / "data" / kind
    return sorted(Path(str(p)).stem for p in d.iterdir() if str(p).endswith(".toml"))


def resolve(kind: str, name_or_path: str | Path, *, relative_to: Path | None = None) -> Path:
    """A built-in name or a file path (relative paths first against ``relative_to``)."""
    s = str(name_or_path)
    p = Path(s)
    if p.suffix == ".toml" or p.parent != Path("."):
        if not p.is_absolute() and relative_to is not None:
            candidate = relative_to / p
            if candidate.exists() or not p.exists():
                return candidate
        return p
    builtin = builtin_path(kind, s)
    if builtin is not None:
        return builtin
    if p.exists():
        return p
    names = ", ".join(builtin_names(kind))
    raise ConfigError(f"no built-in {kind[:-1]} named '{s}' (built-in: {names}) and no such file")
