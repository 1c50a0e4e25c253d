"""Fuzz test of the config layer (issue 7, point 7).

Hypothesis mutates every built-in vehicle and scenario file (``src/quasivel/data``):
wrong types, deleted keys, changed shapes, NaN, huge and tiny numbers, strings,
nested tables, unknown keys, non-UTF-8 bytes and truncated text. Loading a mutant
either succeeds or raises the package's own :class:`~quasivel.ConfigError`, on one
line, naming the file and the mutated key; never another exception, and never a
RuntimeWarning (an overflow on the way to a result is a bug too). The command line
is checked the same way on a sample: ``quasivel show FILE`` and ``quasivel run
SCENARIO`` exit with 0, 2 or 3 and print no traceback.

The example counts are bounded and ``derandomize=True`` makes every run (and CI)
draw the same examples.
"""

from __future__ import annotations

import math
import tomllib
import re
import warnings
from pathlib import Path

import pytest
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import quasivel
from helpers import DATA, builtin_dict, dump_toml
from quasivel.cli import main
from quasivel.model.uncertainty import load_spec

VEHICLES = sorted(p.stem for p in (DATA / "vehicles").glob("*.toml"))
SCENARIOS = sorted(p.stem for p in (DATA / "scenarios").glob("*.toml"))
LOADERS = {"vehicles": quasivel.load_vehicle, "scenarios": quasivel.load_scenario}

#: a deadline per example (a load takes milliseconds); the module fixture compiles the kernel first
FUZZ = settings(max_examples=250, deadline=20_000, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
FUZZ_CLI = settings(FUZZ, max_examples=12)

#: Mutating one of these keys legitimately moves the error to another key: the number of DOF
#: sets the shape of every matrix; another vehicle or controller type asks for other keys; the
#: breakpoints of a piecewise-linear reference set the number of rows of its values.
CHANGES_OTHER_KEYS = {("dof",), ("plane",), ("vehicle",), ("controller", "model"), ("controller", "type"),
                      ("reference", "type"), ("reference", "times")}


# --------------------------------------------------------------------------- strategies
EDGE_NUMBERS = [math.nan, math.inf, -math.inf, 1e308, -1e308, 1e-308, 5e-324, -5e-324, 0.0, -0.0, -1.0, 1e15,
                1e20, 1e-12, 2**63 - 1, -(2**63), 0, 3, 6]

scalars = st.one_of(
    st.sampled_from(EDGE_NUMBERS),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(2**63), max_value=2**63 - 1),
    st.booleans(),
    st.text(max_size=8),
    st.sampled_from(["airship_as500", "cybership2", "underwater_250", "case1", "gvc", "pid", "smc", "sinusoids",
                     "constant", "piecewise_linear", "paper39", "none.toml", "../x/y.toml", "/", "a\x00b"]),
)
values = st.one_of(
    scalars,
    st.lists(scalars, max_size=7),
    st.lists(st.lists(st.one_of(st.sampled_from(EDGE_NUMBERS), st.floats()), max_size=7), max_size=7),
    st.dictionaries(st.text(max_size=6), scalars, max_size=3),
    st.just({"a": {"b": {"c": [1, {"d": 2}]}}}),
    st.just([]),
    st.just([[]]),
)
#: a number of any magnitude: the built-in value times 10^k, or an edge value
def _pow10(e: int) -> float:
    return float(f"1e{e}")  # inf beyond 1e308, 0 below 5e-324 (10.0**e would raise)


def magnitudes(x):
    k = st.integers(-330, 330)
    scaled = k.map(lambda e: float(x) * _pow10(e) if x not in (0, 0.0) else _pow10(e))
    return st.one_of(scaled, st.sampled_from(EDGE_NUMBERS), k.map(lambda e: -_pow10(e)))


numbers_list = st.lists(st.one_of(st.sampled_from(EDGE_NUMBERS), st.floats(-10, 10)), max_size=7)
#: a [reference] table of any type with parts of any shape (the built-in files only use paper39)
reference_tables = st.fixed_dictionaries(
    {"type": st.sampled_from(["paper39", "constant", "sinusoids", "piecewise_linear", "sine"])},
    optional={"offset": numbers_list, "values": st.one_of(numbers_list, st.lists(numbers_list, max_size=5)),
              "terms": st.one_of(st.lists(numbers_list, max_size=4), numbers_list),
              "times": st.one_of(numbers_list, st.lists(numbers_list, max_size=3))},
)

#: top-level keys a mutant may add to a scenario, with values of any kind
SCENARIO_EXTRAS = ["controllers", "uncertainty", "eta0", "nu0", "control_period", "log_every", "plant",
                   "reference", "zzz"]


def _paths(d, prefix=()):
    """Every key path of a parsed TOML document: tables, values and list elements (int steps)."""
    items = d.items() if isinstance(d, dict) else enumerate(d) if isinstance(d, list) else ()
    for k, v in items:
        p = (*prefix, k)
        yield p
        yield from _paths(v, p)


def _get(d, path):
    for k in path:
        d = d[k]
    return d


def dotted(path) -> str:
    """The dotted key of a path, as errors name it: list indices dropped."""
    return ".".join(str(k) for k in path if not isinstance(k, int))


@st.composite
def mutants(draw, kind, names):
    """``(name, dict, path)``: a built-in file with one mutation at ``path``."""
    name = draw(st.sampled_from(names))
    data = builtin_dict(kind, name)
    paths = list(_paths(data))
    op = draw(st.sampled_from(["replace", "replace", "number", "number", "delete", "shape", "add"]
                              + (["reference"] if kind == "scenarios" else [])))
    if op == "reference":
        data["reference"] = draw(reference_tables)
        return name, data, ("reference",)
    if op == "number":  # a number (or every number of a list) at another magnitude
        numeric = [p for p in paths if isinstance(_get(data, p), (int, float)) and not isinstance(_get(data, p), bool)]
        path = draw(st.sampled_from(numeric))
        parent, key = _get(data, path[:-1]), path[-1]
        if isinstance(key, int) and draw(st.booleans()):
            e = draw(st.integers(-330, 330))
            parent[:] = [x * _pow10(e) if isinstance(x, (int, float)) else x for x in parent]
        else:
            parent[key] = draw(magnitudes(parent[key]))
        return name, data, path
    if op == "add":
        if kind == "scenarios" and draw(st.booleans()):
            key = draw(st.sampled_from(SCENARIO_EXTRAS))
            data[key] = draw(values if key != "uncertainty" else st.dictionaries(
                st.sampled_from(["mass", "inertia", "r_g", "damping", "buoyancy", "mas"]), values, max_size=3))
            return name, data, (key,)
        tables = [()] + [p for p in paths if isinstance(_get(data, p), dict)]
        table = draw(st.sampled_from(tables))
        key = draw(st.sampled_from(["zzz", "mas", "k_d", "type", "values", "scale"]))
        _get(data, table)[key] = draw(values)
        return name, data, (*table, key)
    path = draw(st.sampled_from(paths))
    parent, key = _get(data, path[:-1]), path[-1]
    if op == "delete":
        del parent[key]
    elif op == "shape" and isinstance(parent[key], list) and parent[key]:
        v = parent[key]
        parent[key] = draw(st.sampled_from([v[:-1], v + v[-1:], [v], v[0], [x for r in v for x in
                                            (r if isinstance(r, list) else [r])], [v] * len(v)]))
    else:
        parent[key] = draw(values)
    return name, data, path


def _check_error(exc: Exception, path: Path, mutated=None):
    """The error is ours, one line, names the file and (for a key mutation) the mutated key."""
    assert isinstance(exc, quasivel.ConfigError), f"{type(exc).__name__}: {exc}"
    msg = str(exc)
    assert "\n" not in msg, f"not one line: {msg!r}"
    if mutated is None:
        assert str(path) in msg, f"file not named: {msg!r}"
        return
    key = dotted(mutated)
    plain = re.sub(r"\[\d+\]", "", msg)  # 'thrusters[0].zzz' names the mutated 'thrusters.zzz'
    if key in plain or (exc.key is not None and key.startswith(re.sub(r"\[\d+\]", "", exc.key) + ".")):
        return  # the mutated key, or the table holding it
    for dep in CHANGES_OTHER_KEYS:
        if tuple(mutated[: len(dep)]) == dep and (exc.key is not None or exc.source not in (None, str(path))):
            return
    raise AssertionError(f"mutation of '{key}' reported as: {msg!r}")


def _load(kind: str, path: Path):
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        return LOADERS[kind](path)


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    d = tmp_path_factory.mktemp("fuzz")
    # compile (or load from the cache) the kernel now, so that no example pays for it against the deadline
    for name in SCENARIOS:  # every variant of the kernel the built-in scenarios use
        r = _cli("run", name, "--out", d / "warm", "--t-final", "0.2", "--no-plots")
        assert r.exit_code == 0, r.output
    return d


# --------------------------------------------------------------------------- API
@pytest.mark.parametrize("kind, names", [("vehicles", VEHICLES), ("scenarios", SCENARIOS)])
def test_every_builtin_file_is_fuzzed(kind, names):
    """The fuzz below covers each file in data/ (a new file is picked up without editing this test)."""
    listing = {"vehicles": quasivel.builtin_vehicles, "scenarios": quasivel.builtin_scenarios}[kind]
    assert names == listing()
    for n in names:
        LOADERS[kind](n)  # and each loads as shipped


@pytest.mark.parametrize("kind, names", [("vehicles", VEHICLES), ("scenarios", SCENARIOS)])
def test_mutated_file_loads_or_raises_config_error_naming_the_key(kind, names, workdir):
    @FUZZ
    @given(mutants(kind, names))
    def check(mutant):
        name, data, mutated = mutant
        path = workdir / f"{name}.toml"
        path.write_text(dump_toml(data))
        try:
            _load(kind, path)
        except Exception as exc:  # noqa: BLE001 - the point is to catch any other exception
            _check_error(exc, path, mutated)

    check()


@st.composite
def byte_mutants(draw, names_by_kind):
    kind = draw(st.sampled_from(sorted(names_by_kind)))
    name = draw(st.sampled_from(names_by_kind[kind]))
    raw = (DATA / kind / f"{name}.toml").read_bytes()
    at = draw(st.integers(0, len(raw)))
    junk = draw(st.one_of(st.binary(min_size=1, max_size=12), st.sampled_from(
        [b"\xff", b"\x80", b"\xc3", b"\xe9", b"\x00", b"\xef\xbb\xbf", b"\xed\xa0\x80", b"\r", b"\x1b[0m"])))
    op = draw(st.sampled_from(["insert", "overwrite", "truncate", "latin-1", "utf-16"]))
    if op == "insert":
        raw = raw[:at] + junk + raw[at:]
    elif op == "overwrite":
        raw = raw[:at] + junk + raw[at + len(junk):]
    elif op == "truncate":
        raw = raw[:at]
    elif op == "latin-1":
        raw = raw.decode().replace("kg", "kg \u00b7 \u00e9", 1).encode("latin-1", errors="replace")
    else:
        raw = raw.decode().encode("utf-16")
    return kind, name, raw


def test_mutated_bytes_load_or_raise_config_error_naming_the_file(workdir):
    @settings(FUZZ, max_examples=150)
    @given(byte_mutants({"vehicles": VEHICLES, "scenarios": SCENARIOS}))
    def check(mutant):
        kind, name, raw = mutant
        path = workdir / f"bytes_{name}.toml"
        path.write_bytes(raw)
        try:
            _load(kind, path)
        except Exception as exc:  # noqa: BLE001
            _check_error(exc, path)

    check()


def test_non_utf8_file_error_names_the_file(workdir):
    """Not left to chance: a binary file in every role is one ConfigError naming the file."""
    path = workdir / "binary.toml"
    path.write_bytes(b"\xff\xfe\x00\x01 mass = 1")
    for loader in (quasivel.load_vehicle, quasivel.load_scenario, load_spec):
        with pytest.raises(quasivel.ConfigError, match="not a UTF-8 text file") as info:
            loader(path)
        assert str(path) in str(info.value)


# --------------------------------------------------------------------------- CLI
def _cli(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def _check_cli(r, path):
    out = r.output
    assert "Traceback" not in out, out
    assert r.exit_code in (0, 2, 3), f"exit {r.exit_code}: {r.exception!r} {out}"
    if r.exit_code:
        lines = [line for line in out.splitlines() if line.startswith("quasivel: error:")]
        assert len(lines) == 1, out


def test_cli_show_on_mutated_vehicles(workdir):
    @FUZZ_CLI
    @given(mutants("vehicles", VEHICLES))
    def check(mutant):
        name, data, _ = mutant
        path = workdir / f"cli_{name}.toml"
        path.write_text(dump_toml(data))
        _check_cli(_cli("show", path), path)

    check()


def test_cli_run_on_mutated_scenarios(workdir):
    @FUZZ_CLI
    @given(mutants("scenarios", SCENARIOS))
    def check(mutant):
        name, data, _ = mutant
        path = workdir / f"cli_{name}.toml"
        path.write_text(dump_toml(data))
        _check_cli(_cli("run", path, "--out", workdir / "out", "--t-final", "0.1", "--dt", "0.01", "--no-plots"),
                   path)

    check()


def test_dotted_and_paths_helpers():
    """The helpers the assertions rely on."""
    d = tomllib.loads('a = 1\n[b]\nc = [[1, 2], [3, 4]]\n')
    ps = list(_paths(d))
    assert ("b", "c", 1, 0) in ps and ("a",) in ps
    assert dotted(("b", "c", 1, 0)) == "b.c"
