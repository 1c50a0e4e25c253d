"""User errors through the Python API: each raises one readable, located exception.

The project rule: a malformed vehicle or scenario file, a non-symmetric or
indefinite inertia matrix, non-positive gains, a diverging simulation each end
with one readable message that names the file, the key and the problem.

Every malformed file is written into pytest's ``tmp_path`` from the text of a
built-in file with one key changed; each test checks the exception type and
that ``str(exc)`` contains the file path, the dotted key and a word of the
problem.
"""

from __future__ import annotations

import dataclasses
import math
import re
import shutil
import tomllib
from pathlib import Path

import numpy as np
import pytest

import quasivel
from helpers import DATA, builtin_dict, builtin_text, diverging_scenario, dump_toml, write
from quasivel import ConfigError, DecompositionError, GainError, SimulationError



# --------------------------------------------------------------------------- helpers








def check_message(exc, path, key, *words):
    """``str(exc)`` names the file, the key and the problem."""
    msg = str(exc)
    assert "\n" not in msg, f"message is not one line: {msg!r}"
    assert str(path) in msg, f"file {path} not named in: {msg!r}"
    if key is not None:
        assert key in msg, f"key {key!r} not named in: {msg!r}"
        assert exc.key == key, f"exc.key = {exc.key!r}, expected {key!r} ({msg!r})"
    for w in words:
        assert w.lower() in msg.lower(), f"{w!r} not in: {msg!r}"


def test_dump_toml_round_trips_every_builtin_file():
    """The writer used below reproduces each built-in file exactly (so a case fails only by its change)."""
    for kind in ("vehicles", "scenarios"):
        for p in sorted((DATA / kind).glob("*.toml")):
            d = tomllib.loads(p.read_text())
            assert tomllib.loads(dump_toml(d)) == d


# --------------------------------------------------------------------------- vehicle files
def _set(key, value, base="underwater_250"):
    def make():
        d = builtin_dict("vehicles", base)
        d[key] = value
        return d

    return make


def _drop(key, base="underwater_250"):
    def make():
        d = builtin_dict("vehicles", base)
        del d[key]
        return d

    return make


def _edit(fn, base="underwater_250"):
    def make():
        d = builtin_dict("vehicles", base)
        fn(d)
        return d

    return make


def _am_nonsymmetric(d):
    d["added_mass"][0][1] = 50.0  # [1][0] stays 0.922944


def _am_indefinite(d):
    d["added_mass"][2][2] = -5000.0  # M[2,2] = 250 - 5000 < 0


def _damping_negative(d):
    d["linear_damping"][2] = -20.0


def _nan_in_matrix(d):
    d["added_mass"][1][1] = math.nan


def _syntax_error():
    return builtin_text("vehicles", "underwater_250").replace("mass = 250.0", "mass = = 250.0")


VEHICLE_CASES = {
    # id: (make, key, words)
    "toml-syntax": (_syntax_error, None, ("not valid TOML", "line")),
    "unknown-key": (_set("mas", 1), "mas", ("unknown key",)),
    "missing-mass": (_drop("mass"), "mass", ("missing",)),
    "missing-added-mass": (_drop("added_mass"), "added_mass", ("missing",)),
    "mass-zero": (_set("mass", 0.0), "mass", ("> 0",)),
    "mass-negative": (_set("mass", -5.0), "mass", ("> 0",)),
    "mass-nan": (_set("mass", math.nan), "mass", ("finite",)),
    "buoyancy-inf": (_set("buoyancy", math.inf), "buoyancy", ("finite",)),
    "added-mass-nan-entry": (_edit(_nan_in_matrix), "added_mass", ("non-finite",)),
    "added-mass-5x5": (_set("added_mass", np.eye(5).tolist()), "added_mass", ("6x6", "(5, 5)")),
    "r_g-two-entries": (_set("r_g", [0.0, 0.0]), "r_g", ("3 entries",)),
    "added-mass-not-symmetric": (_edit(_am_nonsymmetric), "added_mass", ("not symmetric", "Remark 1")),
    "M-indefinite": (_edit(_am_indefinite), "added_mass", ("not positive definite",)),
    "damping-not-psd": (_edit(_damping_negative), "linear_damping", ("positive semi-definite",)),
    "tau_max-zero": (_set("tau_max", [10.0, 10.0, 0.0, 10.0, 10.0, 10.0]), "tau_max", ("> 0",)),
    "tau_max-negative": (_set("tau_max", [-1.0] * 6), "tau_max", ("> 0",)),
    "dof-4": (_set("dof", 4), "dof", ("3 or 6",)),
    "dof-float": (_set("dof", 6.0), "dof", ("integer",)),
    "mass-word": (_set("mass", "heavy"), "mass", ("number",)),
    "inertia-indefinite": (_edit(lambda d: d["inertia"][0].__setitem__(0, -18.0)), "inertia",
                           ("positive definite",)),
    "3dof-inertia-zero": (_set("inertia", 0.0, base="cybership2"), "inertia", ("> 0",)),
    "3dof-added-mass-6": (_set("added_mass", [1.0] * 6, base="cybership2"), "added_mass", ("3x3",)),
}


@pytest.mark.parametrize("case", list(VEHICLE_CASES), ids=list(VEHICLE_CASES))
def test_malformed_vehicle_file(tmp_path, case):
    make, key, words = VEHICLE_CASES[case]
    path = write(tmp_path / "boat.toml", make())
    with pytest.raises(ConfigError) as info:
        quasivel.load_vehicle(path)
    assert isinstance(info.value, ValueError)
    check_message(info.value, path, key, *words)


@pytest.mark.parametrize("text", ['"250"', "true"], ids=["numeric-string", "boolean"])
def test_vehicle_number_given_as_string_or_boolean_is_rejected(tmp_path, text):
    """``_config.Closed`` promises "values are not coerced from strings"; a boolean is no mass either."""
    src = builtin_text("vehicles", "underwater_250")
    path = write(tmp_path / "boat.toml", re.sub(r"^mass = .*$", f"mass = {text}", src, flags=re.M))
    with pytest.raises(ConfigError) as info:
        quasivel.load_vehicle(path)
    check_message(info.value, path, "mass", "number")


def test_missing_vehicle_file(tmp_path):
    path = tmp_path / "nowhere.toml"
    with pytest.raises(ConfigError) as info:
        quasivel.load_vehicle(path)
    check_message(info.value, path, None, "not found")


def test_vehicle_path_is_a_directory(tmp_path):
    path = tmp_path / "dir.toml"
    path.mkdir()
    with pytest.raises(ConfigError) as info:
        quasivel.load_vehicle(path)
    check_message(info.value, path, None, "directory")


def test_unknown_vehicle_name_lists_the_builtins():
    with pytest.raises(ConfigError) as info:
        quasivel.load_vehicle("submarine")
    msg = str(info.value)
    assert "submarine" in msg
    for name in quasivel.builtin_vehicles():
        assert name in msg


def test_every_builtin_vehicle_is_valid():
    """The reference against which the malformed cases are one change away."""
    assert quasivel.builtin_vehicles() == ["airship_as500", "bluerov2_heavy", "cybership2", "cybership2_published",
                                           "hovercraft", "rexrov", "underwater_250"]
    for name in quasivel.builtin_vehicles():
        quasivel.load_vehicle(name)


# --------------------------------------------------------------------------- decompose
@pytest.mark.parametrize(
    "M, words",
    [
        (np.ones((2, 3)), ("square", "(2, 3)")),
        (np.ones(3), ("square",)),
        (np.array([[1.0, np.nan], [np.nan, 1.0]]), ("non-finite",)),
        (np.array([[1.0, 0.0], [0.0, np.inf]]), ("non-finite",)),
        (np.array([[2.0, 1.0], [0.0, 2.0]]), ("not symmetric", "Remark 1")),
        (np.array([[1.0, 2.0], [2.0, 1.0]]), ("not positive definite", "-1")),
        (np.diag([1.0, 0.0, 1.0]), ("not positive definite",)),
    ],
    ids=["non-square", "vector", "nan", "inf", "non-symmetric", "indefinite", "singular"],
)
def test_decompose_rejects(M, words):
    with pytest.raises(DecompositionError) as info:
        quasivel.decompose(M)
    assert isinstance(info.value, ValueError)
    msg = str(info.value)
    for w in words:
        assert w in msg, f"{w!r} not in {msg!r}"


def test_decompose_accepts_spd():
    M = quasivel.load_vehicle("underwater_250").M
    U, N = quasivel.decompose(M)
    np.testing.assert_allclose(U.T @ M @ U, np.diag(N), atol=1e-9 * np.abs(M).max())


# --------------------------------------------------------------------------- gains
@pytest.fixture(scope="module")
def uw():
    return quasivel.load_vehicle("underwater_250")


GOOD = [1.0] * 6


@pytest.mark.parametrize("cls", [quasivel.GVCController, quasivel.SlotineLiController], ids=["gvc", "slotine_li"])
@pytest.mark.parametrize(
    "gain, value, words",
    [
        ("k_D", [1, 1, 0, 1, 1, 1], ("k_D[2]", "> 0")),
        ("k_D", [-1.0] * 6, ("k_D[0]", "> 0")),
        ("k_D", 0.0, ("k_D", "> 0")),
        ("k_D", [1.0] * 5, ("k_D", "6 entries", "5")),
        ("k_D", [1, 1, 1, np.nan, 1, 1], ("k_D[3]", "nan", "finite")),
        ("k_D", "ten", ("k_D", "numbers")),
        ("k_D", np.ones((6, 6)), ("k_D", "diagonal")),
        ("k_I", [1, 1, 1, 1, 1, -2], ("k_I[5]", "> 0")),
        ("Lambda", [1, 1, 1, 1, 1, np.inf], ("Lambda[5]", "finite")),
        ("Lambda", [1.0] * 7, ("Lambda", "6 entries")),
    ],
    ids=["kD-zero-entry", "kD-negative", "kD-scalar-zero", "kD-wrong-length", "kD-nan", "kD-text",
         "kD-full-matrix", "kI-negative", "Lambda-inf", "Lambda-wrong-length"],
)
def test_bad_gain_raises_gain_error_naming_it(uw, cls, gain, value, words):
    gains = {"k_D": GOOD, "k_I": GOOD, "Lambda": GOOD, gain: value}
    with pytest.raises(GainError) as info:
        cls(uw, gains["k_D"], gains["k_I"], gains["Lambda"])
    assert isinstance(info.value, ValueError)
    msg = str(info.value)
    for w in words:
        assert w in msg, f"{w!r} not in {msg!r}"


def test_good_gains_accepted(uw):
    c = quasivel.GVCController(uw, 10.0, [10] * 6, np.diag([1.5] * 6))
    np.testing.assert_array_equal(c.k_D, [10.0] * 6)
    np.testing.assert_array_equal(c.Lambda, [1.5] * 6)


# --------------------------------------------------------------------------- scenario files
def _scn(edit, base="case3"):
    def make():
        d = builtin_dict("scenarios", base)
        edit(d)
        return d

    return make


def _prepend(text, base="case3"):
    return lambda: text + builtin_text("scenarios", base)


def _ctrl(key, value, base="case3"):
    return _scn(lambda d: d["controller"].__setitem__(key, value), base)


def _top(key, value, base="case3"):
    return _scn(lambda d: d.__setitem__(key, value), base)


def _ref(**kw):
    return _scn(lambda d: d.__setitem__("reference", kw))


SCENARIO_CASES = {
    # id: (make, key, words)
    "unknown-top-level-key": (_prepend("t_finale = 3.0\n"), "t_finale", ("unknown key",)),
    "unknown-controller-key": (_ctrl("kd", 3.0), "controller.kd", ("unknown key",)),
    "unknown-reference-key": (_scn(lambda d: d["reference"].__setitem__("amp", 1.0)), "reference.amp",
                              ("unknown key",)),
    "missing-controller": (_scn(lambda d: d.pop("controller")), "controller", ("missing",)),
    "gain-k_D-zero": (_ctrl("k_D", [10, 10, 0, 10, 10, 10]), "controller.k_D", ("k_D[2]", "> 0")),
    "gain-k_D-negative": (_ctrl("k_D", -1.0), "controller.k_D", ("> 0",)),
    "gain-k_I-negative": (_ctrl("k_I", [10, 10, 10, 10, -10, 10]), "controller.k_I", ("k_I[4]", "> 0")),
    "gain-Lambda-wrong-length": (_ctrl("Lambda", [1.5, 1.5]), "controller.Lambda", ("6 entries",)),
    "controller-type": (_ctrl("type", "lqr"), "controller.type", ("gvc", "slotine_li")),
    "saturate-without-tau_max": (_ctrl("saturate", True), "controller.saturate", ("tau_max",)),
    "controller-tau_max-negative": (_ctrl("tau_max", [1, 1, 1, 1, 1, -1]), "controller.tau_max", ("> 0",)),
    "bad-vehicle-name": (_top("vehicle", "submarine"), "vehicle", ("submarine", "no built-in")),
    "bad-controller-model-name": (_ctrl("model", "submarine"), "controller.model", ("submarine",)),
    "t_final-not-multiple-of-dt": (_top("t_final", 1.0005), "t_final", ("whole number", "dt")),
    "t_final-negative": (_top("t_final", -1.0), "t_final", ("> 0",)),
    "dt-zero": (_top("dt", 0.0), "dt", ("> 0",)),
    "dt-negative": (_top("dt", -0.01), "dt", ("> 0",)),
    "dt-nan": (_top("dt", math.nan), "dt", ("finite",)),
    "control_period-not-multiple": (_top("control_period", 0.0015), "control_period", ("multiple",)),
    "log_every-zero": (_top("log_every", 0), "log_every", (">= 1",)),
    "plant-scale-bad-factor": (_scn(lambda d: d["plant"]["scale"].__setitem__("mass", -0.5), "case2"),
                               "plant.scale.mass", ("> 0",)),
    "plant-unknown-key": (_scn(lambda d: d["plant"].__setitem__("mas", 1.0), "case2"), "plant.mas",
                          ("unknown key",)),
    "plant-override-invalid": (_scn(lambda d: d.__setitem__("plant", {"linear_damping": [-1.0] * 6})),
                               "plant.linear_damping", ("positive semi-definite",)),
    "eta0-wrong-length": (_top("eta0", [0.0, 0.0, 0.0]), "eta0", ("6",)),
    "nu0-nan": (_top("nu0", [0.0, 0.0, math.nan, 0.0, 0.0, 0.0]), "nu0", ("finite",)),
    "eta0-at-pitch-singularity": (_top("eta0", [0, 0, 0, 0, math.pi / 2, 0]), "eta0", ("singularity",)),
    "reference-type": (_ref(type="sine"), "reference.type", ("paper39",)),
    "reference-constant-without-values": (_ref(type="constant"), "reference.values", ("values",)),
    "reference-constant-wrong-length": (_ref(type="constant", values=[1.0, 0.0, 0.0]), "reference.values",
                                        ("6 entries", "got 3")),
    # issue 7: a sinusoid row of 3 numbers was a reshape traceback
    "reference-sinusoid-row-of-3": (_ref(type="sinusoids", terms=[[0, 0.3, 0.2]]), "reference.terms",
                                    ("4 numbers", "rows of 3")),
    # issue 7: an offset of 3 numbers on a 6-DOF vehicle was blamed on reference.terms
    "reference-offset-3-on-6dof": (_ref(type="sinusoids", offset=[2.0, 0.0, 0.0],
                                        terms=[[5, 0.1, 0.2, 0.0]]), "reference.offset", ("6 entries", "got 3")),
    "reference-sinusoid-axis-out-of-range": (_ref(type="sinusoids", terms=[[6, 0.1, 0.2, 0.0]]), "reference.terms",
                                             ("axis", "0..5")),
    "reference-sinusoid-huge-omega": (_ref(type="sinusoids", terms=[[0, 0.1, 1e300, 0.0]]), "reference.terms",
                                      ("omega",)),
    "reference-pwl-row-length": (_ref(type="piecewise_linear", times=[0.0, 1.0], values=[[0.0] * 6, [1.0] * 5]),
                                 "reference.values", ("6 entries", "got 5")),
    "reference-pwl-rows-vs-times": (_ref(type="piecewise_linear", times=[0.0, 1.0, 2.0], values=[[0.0] * 6] * 2),
                                    "reference.values", ("one row", "3 times")),
    "reference-pwl-not-increasing": (_ref(type="piecewise_linear", times=[0.0, 2.0, 1.0], values=[[0.0] * 6] * 3),
                                     "reference.times", ("increasing",)),
    "reference-constant-huge": (_ref(type="constant", values=[1e300] + [0.0] * 5), "reference.values",
                                ("within",)),
    "reference-constant-with-terms": (_ref(type="constant", values=[1.0] * 6, terms=[[0, 1, 1, 0]]),
                                      "reference.terms", ("takes only values",)),
    "reference-paper39-with-values": (_ref(type="paper39", values=[1.0] * 6), "reference.values",
                                      ("no parameters",)),
}


@pytest.mark.parametrize("case", list(SCENARIO_CASES), ids=list(SCENARIO_CASES))
def test_malformed_scenario_file(tmp_path, case):
    make, key, words = SCENARIO_CASES[case]
    path = write(tmp_path / "scenario.toml", make())
    with pytest.raises(ConfigError) as info:
        quasivel.load_scenario(path)
    assert isinstance(info.value, ValueError)
    check_message(info.value, path, key, *words)


def test_scenario_toml_syntax_error(tmp_path):
    path = write(tmp_path / "scenario.toml", builtin_text("scenarios", "case3").replace("t_final = 60.0", "t_final ="))
    with pytest.raises(ConfigError) as info:
        quasivel.load_scenario(path)
    check_message(info.value, path, None, "not valid TOML", "line")


def test_scenario_bad_plant_scale_key_is_named(tmp_path):
    """A typo inside [plant.scale] is reported at its dotted key ``plant.scale.mas``."""
    d = builtin_dict("scenarios", "case2")
    d["plant"]["scale"] = {"mas": 0.5, "weight": 0.5, "buoyancy": 0.5, "inertia": 0.5}
    path = write(tmp_path / "scenario.toml", d)
    with pytest.raises(ConfigError) as info:
        quasivel.load_scenario(path)
    check_message(info.value, path, "plant.scale.mas", "cannot scale")


def test_scenario_plant_override_error_is_not_blamed_on_scale(tmp_path):
    """case2 scales the mass; an invalid ``[plant] mass`` override must be reported at ``plant.mass``."""
    d = builtin_dict("scenarios", "case2")
    d["plant"]["mass"] = -1.0
    path = write(tmp_path / "scenario.toml", d)
    with pytest.raises(ConfigError) as info:
        quasivel.load_scenario(path)
    check_message(info.value, path, "plant.mass", "> 0")


def test_scenario_vehicle_path_that_does_not_exist(tmp_path):
    """The message names the scenario file, its key ``vehicle`` and the missing file."""
    d = builtin_dict("scenarios", "case3")
    d["vehicle"] = "nowhere/boat.toml"
    path = write(tmp_path / "scenario.toml", d)
    with pytest.raises(ConfigError) as info:
        quasivel.load_scenario(path)
    check_message(info.value, path, "vehicle", "not found", "boat.toml")


def test_scenario_naming_a_malformed_vehicle_file_names_the_vehicle_file(tmp_path):
    d = builtin_dict("vehicles", "underwater_250")
    d["mass"] = -250.0
    vpath = write(tmp_path / "myboat.toml", d)
    s = builtin_dict("scenarios", "case3")
    s["vehicle"] = "myboat.toml"
    write(tmp_path / "scenario.toml", s)
    with pytest.raises(ConfigError) as info:
        quasivel.load_scenario(tmp_path / "scenario.toml")
    check_message(info.value, vpath, "mass", "> 0")


def test_unknown_scenario_name():
    with pytest.raises(ConfigError) as info:
        quasivel.load_scenario("case9")
    assert "case9" in str(info.value) and "case3" in str(info.value)


# --------------------------------------------------------------------------- files that move
def test_builtin_scenario_copied_elsewhere_still_runs(tmp_path, monkeypatch):
    dst = tmp_path / "copy" / "case3.toml"
    dst.parent.mkdir()
    shutil.copy(DATA / "scenarios" / "case3.toml", dst)
    monkeypatch.chdir(tmp_path)
    sc = quasivel.load_scenario(dst)
    assert sc.source == str(dst)
    r = sc.simulate(dt=0.05, t_final=1.0)
    assert len(r.t) == 21 and r.t[-1] == pytest.approx(1.0)
    assert np.all(np.isfinite(r.nu))
    assert r.metadata["vehicle"] == "underwater_250"


def _myboat(tmp_dir: Path, name: str, mass: float) -> Path:
    d = builtin_dict("vehicles", "cybership2")
    d["name"] = name
    d["mass"] = mass
    return write(tmp_dir / "myboat.toml", d)


def _three_dof_scenario(vehicle: str) -> dict:
    return {
        "name": "mine", "vehicle": vehicle, "t_final": 1.0, "dt": 0.01,
        "controller": {"type": "gvc", "k_D": [5.0, 5.0, 5.0], "k_I": [2.0, 2.0, 2.0], "Lambda": [1.0, 1.0, 1.0]},
        "reference": {"type": "paper39"},
    }


@pytest.mark.parametrize("how", ["absolute", "relative-to-cwd"])
def test_relative_vehicle_path_resolves_next_to_the_scenario(tmp_path, monkeypatch, how):
    proj = tmp_path / "proj"
    _myboat(proj, "myboat_next_to_scenario", 30.0)
    scen = write(proj / "scenario.toml", _three_dof_scenario("myboat.toml"))
    # the cwd holds a different, invalid myboat.toml: resolving against the cwd would fail
    elsewhere = tmp_path / "elsewhere"
    _myboat(elsewhere, "wrong_boat", -1.0)
    monkeypatch.chdir(elsewhere)
    arg = scen if how == "absolute" else Path("..") / "proj" / "scenario.toml"
    sc = quasivel.load_scenario(arg)
    assert sc.plant.name == "myboat_next_to_scenario"
    assert sc.plant.mass == 30.0
    r = sc.simulate()
    assert r.t[-1] == pytest.approx(1.0) and r.dof == 3


def test_relative_vehicle_path_in_subfolder(tmp_path, monkeypatch):
    proj = tmp_path / "proj"
    _myboat(proj / "boats", "sub_boat", 25.0)
    scen = write(proj / "scenario.toml", _three_dof_scenario("boats/myboat.toml"))
    monkeypatch.chdir(tmp_path)
    assert quasivel.load_scenario(scen).plant.name == "sub_boat"


# --------------------------------------------------------------------------- runs that fail


def test_diverging_simulation_raises_with_time_quantity_and_partial(tmp_path):
    sc = quasivel.load_scenario(diverging_scenario(tmp_path))
    with pytest.raises(SimulationError) as info:
        sc.simulate()
    exc = info.value
    assert isinstance(exc, quasivel.QuasivelError)
    msg = str(exc)
    assert "\n" not in msg
    assert "diverged" in msg and ("not finite" in msg or "divergence bound" in msg)  # NaN, or by size (issue 7)
    assert 0.0 < exc.time < 20.0
    assert f"t = {exc.time:.6g} s" in msg
    assert re.fullmatch(r"(eta|nu|z)\[\d\] \(.+\)", exc.quantity), exc.quantity
    assert exc.quantity in msg
    p = exc.partial
    assert isinstance(p, quasivel.Result)
    assert 1 <= len(p.t) and p.t[-1] < exc.time
    np.testing.assert_allclose(p.t, 0.5 * np.arange(len(p.t)))
    for a in (p.eta, p.nu, p.z, p.tau, p.lyapunov):
        assert np.all(np.isfinite(a))
    assert p.nu.shape == (len(p.t), 6)


def test_pitch_reaching_90_degrees_raises_the_singularity(tmp_path):
    """A constant pitch rate q_d = 1 rad/s drives theta to 90 deg after about 1.6 s."""
    d = builtin_dict("scenarios", "case3")
    d.update(t_final=3.0, dt=0.01)
    d["reference"] = {"type": "constant", "values": [0.0, 0.0, 0.0, 0.0, 1.0, 0.0]}
    sc = quasivel.load_scenario(write(tmp_path / "pitch.toml", d))
    with pytest.raises(SimulationError) as info:
        sc.simulate()
    exc = info.value
    assert "singularity" in str(exc)
    assert "theta" in exc.quantity
    assert 1.3 < exc.time < 3.0
    assert f"t = {exc.time:.6g} s" in str(exc)
    theta = exc.partial.eta[:, 4]
    assert np.degrees(theta.max()) > 80.0  # it was on its way to 90 deg
    assert np.all(np.abs(np.cos(theta)) > 0)


# --------------------------------------------------------------------------- immutability, API
def test_vehicle_is_frozen(uw):
    with pytest.raises(dataclasses.FrozenInstanceError):
        uw.mass = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        uw.M = np.eye(6)
    assert uw.mass == 250.0


@pytest.mark.parametrize("attr", ["M", "M_inv", "M_RB", "Upsilon", "N", "added_mass", "linear_damping",
                                  "quadratic_damping", "inertia", "r_g", "r_b"])
def test_vehicle_arrays_are_read_only(uw, attr):
    a = getattr(uw, attr)
    before = a.copy()
    with pytest.raises(ValueError, match="read-only"):
        a.flat[0] = 123.0
    np.testing.assert_array_equal(getattr(uw, attr), before)


def test_vehicle_tau_max_is_read_only():
    v = quasivel.load_vehicle("airship_as500")
    assert v.tau_max is not None
    with pytest.raises(ValueError, match="read-only"):
        v.tau_max[0] = 1e9
    assert v.tau_max[0] == 107.0


def test_vehicle_arrays_do_not_alias_the_input():
    M_A = np.eye(6)
    v = quasivel.Vehicle(dof=6, mass=1.0, inertia=np.eye(3), added_mass=M_A, linear_damping=np.eye(6),
                         quadratic_damping=np.zeros((6, 6)))
    M_A[0, 0] = 1e6
    assert v.added_mass[0, 0] == 1.0 and v.M[0, 0] == 2.0


def test_scenario_simulate_unknown_keyword():
    sc = quasivel.load_scenario("case3")
    with pytest.raises(TypeError, match="bogus"):
        sc.simulate(bogus=1)
    with pytest.raises(TypeError, match="bogus"):
        quasivel.simulate(sc, bogus=1, dt=0.05)


def test_scenario_simulate_bad_override_names_the_key():
    sc = quasivel.load_scenario("case3")
    with pytest.raises(ConfigError) as info:
        sc.simulate(dt=-0.5, t_final=1.0)
    assert info.value.key == "dt" and "> 0" in str(info.value)


def test_every_vehicle_key_can_be_overridden_in_a_scenario():
    """[plant] accepts each parameter of a vehicle file, so a scenario can change any of them."""
    from quasivel.sim.scenarios import _PlantFile
    from quasivel.model.vehicle_file import _VehicleFile

    assert set(_VehicleFile.model_fields) - {"name", "dof"} <= set(_PlantFile.model_fields)


# --------------------------------------------------------------------------- issue 7: the table rows of the config layer
def _cli(*args):
    from click.testing import CliRunner

    from quasivel.cli import main

    return CliRunner().invoke(main, [str(a) for a in args])


def _one_line_cli_error(r, *words):
    assert r.exit_code == 2, (r.exit_code, r.output)
    assert "Traceback" not in r.output
    lines = r.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("quasivel: error: "), r.output
    for w in words:
        assert str(w) in lines[0], (w, lines[0])


def test_binary_file_as_vehicle_scenario_or_uncertainty_is_one_config_error(tmp_path):
    """Row: a binary or non-UTF-8 file was a UnicodeDecodeError traceback."""
    from quasivel.model.uncertainty import load_spec

    path = tmp_path / "blob.toml"
    path.write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00\xff\xfe" + "mass = 1 # caf\u00e9".encode("latin-1"))
    for load in (quasivel.load_vehicle, quasivel.load_scenario, load_spec):
        with pytest.raises(ConfigError) as info:
            load(path)
        check_message(info.value, path, None, "not a UTF-8 text file", "0x89")
    # a scenario that names the binary file as its vehicle names the binary file
    s = builtin_dict("scenarios", "case3")
    s["vehicle"] = "blob.toml"
    scen = write(tmp_path / "scenario.toml", s)
    with pytest.raises(ConfigError) as info:
        quasivel.load_scenario(scen)
    assert str(path) in str(info.value) and "UTF-8" in str(info.value)
    # and the command line
    _one_line_cli_error(_cli("show", path), path, "not a UTF-8 text file")
    _one_line_cli_error(_cli("run", path, "--out", tmp_path / "o"), path, "not a UTF-8 text file")
    _one_line_cli_error(_cli("run", scen, "--out", tmp_path / "o"), path, "UTF-8")
    _one_line_cli_error(_cli("sweep", "case3", "--uncertainty", path, "--samples", 1, "--seed", 0,
                             "--out", tmp_path / "s.db"), path, "not a UTF-8 text file")


def test_sinusoid_row_of_three_numbers(tmp_path):
    """Row: terms = [[0, 0.3, 0.2]] was a reshape traceback from references.py."""
    with pytest.raises(ConfigError) as info:
        quasivel.sinusoids([1.0, 0, 0], [[0, 0.3, 0.2]])
    assert info.value.key == "reference.terms" and "4 numbers" in str(info.value)
    path = write(tmp_path / "s.toml", SCENARIO_CASES["reference-sinusoid-row-of-3"][0]())
    _one_line_cli_error(_cli("run", path, "--out", tmp_path / "o"), path, "'reference.terms'", "rows of 3")


def test_reference_offset_of_three_numbers_on_a_six_dof_vehicle(tmp_path):
    """Row: the error blamed reference.terms instead of offset."""
    path = write(tmp_path / "s.toml", SCENARIO_CASES["reference-offset-3-on-6dof"][0]())
    with pytest.raises(ConfigError) as info:
        quasivel.load_scenario(path)
    check_message(info.value, path, "reference.offset", "6 entries")
    _one_line_cli_error(_cli("run", path, "--out", tmp_path / "o"), path, "'reference.offset'", "got 3")


HUGE_OR_TINY = {
    # id: (key, value, key blamed, words)
    "mass-1e308": ("mass", 1e308, "mass", ("between", "kg")),
    "mass-1e-300": ("mass", 1e-300, "mass", ("between",)),
    "mass-huge-integer": ("mass", 10**400, "mass", ("integer out of range",)),
    "inertia-1e300": ("inertia", [[1e300, 0, 0], [0, 1, 0], [0, 0, 1]], "inertia", ("<= 1e+15",)),
    "inertia-tiny": ("inertia", [1e-300] * 3, "inertia", ("numerically singular", "condition number")),  # M_A = 0
    "added-mass-1e308": ("added_mass", [1e308] * 6, "added_mass", ("<= 1e+15",)),
    "damping-1e300": ("quadratic_damping", [1e300] * 6, "quadratic_damping", ("<= 1e+15",)),
    "r_g-1e300": ("r_g", [0.0, 0.0, 1e300], "r_g", ("<= 10000 m",)),
    "weight-1e308": ("weight", 1e308, "weight", ("<= 1e+13 N",)),
    "tau_max-1e308": ("tau_max", [1e308] * 6, "tau_max", ("<= 1e+13",)),
}


@pytest.mark.parametrize("case", list(HUGE_OR_TINY), ids=list(HUGE_OR_TINY))
def test_numbers_beyond_physical_ranges_are_rejected_without_warnings(tmp_path, case):
    """Row: mass = 1e308 gave overflow warnings and a ValueError traceback."""
    import warnings

    key, value, blamed, words = HUGE_OR_TINY[case]
    d = _set(key, value)()
    if case == "inertia-tiny":
        d["added_mass"] = [0.0] * 6  # else the added inertia keeps M well conditioned
    path = write(tmp_path / "boat.toml", d)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # an overflow warning on the way is a failure too
        with pytest.raises(ConfigError) as info:
            quasivel.load_vehicle(path)
    check_message(info.value, path, blamed, *words)
    _one_line_cli_error(_cli("show", path), path, f"'{blamed}'")


def test_vehicle_api_rejects_huge_mass_with_the_key():
    import warnings

    v = quasivel.load_vehicle("underwater_250")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for bad in (1e308, 10**400):
            with pytest.raises(ConfigError) as info:
                v.replace(mass=bad)
            assert info.value.key == "mass"
        with pytest.raises(ConfigError) as info:
            v.scaled(mass=1e300)
        assert info.value.key == "mass"


def test_scenario_without_reference_uses_39_and_says_so(tmp_path):
    """Row: a scenario with no [reference] table silently used (39); it is the documented default."""
    d = builtin_dict("scenarios", "case3")
    del d["reference"]
    path = write(tmp_path / "noref.toml", d)
    sc = quasivel.load_scenario(path)
    assert sc.default_reference
    t = np.linspace(0, 60, 601)
    np.testing.assert_array_equal(sc.reference(t), quasivel.paper39(6)(t))
    assert "(39)" in sc.describe_reference() and "default" in sc.describe_reference()
    given = quasivel.load_scenario("case3")
    assert not given.default_reference and "default" not in given.describe_reference()
    r = _cli("run", path, "--out", tmp_path / "o", "--t-final", "0.1", "--dt", "0.01", "--no-plots")
    assert r.exit_code == 0, r.output
    first = r.stdout.splitlines()[0]
    assert "reference: paper39" in first and "(39)" in first and "no [reference] table" in first
    r = _cli("run", "case3", "--out", tmp_path / "o3", "--t-final", "0.1", "--dt", "0.01", "--no-plots")
    assert r.exit_code == 0 and "reference: paper39" in r.stdout and "default" not in r.stdout


def test_readme_documents_the_default_reference():
    readme = (Path(quasivel.__file__).parents[2] / "README.md").read_text()
    section = readme.split("## Your own scenario", 1)[1].split("\n## ", 1)[0]
    assert "[reference]" in section and "paper39" in section and "default" in section


@pytest.mark.parametrize("value", [math.nan, math.inf, "0.01"])
def test_non_finite_control_period_override_is_a_config_error(value):
    """Found by the fuzz's neighbour: round(nan / dt) was a ValueError from simulate._steps."""
    with pytest.raises(ConfigError) as info:
        quasivel.load_scenario("case3").simulate(t_final=0.1, control_period=value)
    assert info.value.key == "control_period" and "finite" in str(info.value)
