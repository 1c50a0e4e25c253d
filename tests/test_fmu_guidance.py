"""The FMUs of a pose reference (the guidance cascade) against ``quasivel run``.

The controller FMU and the closed-loop FMU tick the guidance ``quasivel codegen`` writes
(``qv_guidance.c``: the reference model and the kinematic outer loop ``nu_d = J(eta)^-1 (eta_d_dot -
K_p (eta - eta_d))`` with its exact derivative, tests/test_codegen_guidance.py) at each control tick
before the law; the plant FMU is the plant alone. Simulated in FMPy (the closed loop with
``simulate_fmu``; the plant and the controller co-simulated with tests/test_fmu_features.cosimulate),
each is compared with ``quasivel run`` of the same scenario over its whole ``t_final`` (the same seeds):
eta, nu, tau, the thrust commands f, the desired pose eta_d and nu_d at every control tick, relative to
their scale, tolerance 1e-9. The scenarios: ``bluerov2_station_keeping`` (a setpoint, the current, QP
allocation, DVL-like noise, 10 Hz), ``bluerov2_lawnmower`` (waypoints: a table of breakpoints),
``rexrov_square`` (the thrusters' lag, 20 Hz, no sensors), a 3-DOF Cybership II on waypoints where the
reference model's v_max and a_max are reached, the vertical plane and the quaternion outer loop
(G1q)-(G2q). The oracle is ``qv.simulate`` (the compiled kernel, its reference model tabulated in
Python); the FMUs share no code with it.
"""

from __future__ import annotations

import dataclasses
import shutil
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest

import quasivel as qv
from quasivel.codegen.fmu import build_fmu
from quasivel.sim.scenarios import scenario_from_dict
from test_codegen_guidance import _horizontal, _raw, _vertical
from test_fmu import Slave
from test_fmu_features import _hold, _rel, assert_variables, cosimulate

import fmpy  # noqa: E402
from fmpy import read_model_description, simulate_fmu  # noqa: E402
from fmpy.fmi1 import FMICallException  # noqa: E402
from fmpy.validation import validate_fmu  # noqa: E402

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None,
                                reason="gcc not found on PATH: the FMUs are compiled here (apt-get install gcc)")

PARTS = ("plant", "controller", "closed-loop")
TOL = 1e-9


def _quaternion() -> qv.Scenario:
    """bluerov2_station_keeping with [simulation] attitude = "quaternion" (the outer loop (G1q)-(G2q)), 30 s."""
    return scenario_from_dict({**_raw("bluerov2_station_keeping"), "t_final": 30.0,
                               "simulation": {"attitude": "quaternion"}}, name="sk_quaternion")


def _short(sc, t_final):
    return dataclasses.replace(sc, options={**sc.options, "t_final": t_final})


CASES = {
    "bluerov2_station_keeping": lambda: qv.load_scenario("bluerov2_station_keeping"),  # 120 s, a setpoint
    "bluerov2_lawnmower": lambda: qv.load_scenario("bluerov2_lawnmower"),  # 300 s, waypoints
    "rexrov_square": lambda: qv.load_scenario("rexrov_square"),  # 120 s, the thrusters' lag
    "horizontal_waypoints": lambda: _short(_horizontal(), 90.0),  # 3 DOF, v_max and a_max reached
    "vertical_setpoint": lambda: _short(_vertical(), 20.0),  # the vertical plane, dt = 1 ms
    "quaternion": _quaternion,
}


@pytest.fixture(scope="module")
def scenarios():
    return {key: make() for key, make in CASES.items()}


@pytest.fixture(scope="module")
def fmus(scenarios, tmp_path_factory):
    d = tmp_path_factory.mktemp("fmu_guidance")
    return {(key, part): build_fmu(sc, part, d / f"{key}_{part}.fmu") for key, sc in scenarios.items()
            for part in PARTS}


def _t_final(sc) -> float:
    return float(sc.options["t_final"])


def _run(sc):
    """``quasivel run`` of the scenario, logged at every RK4 step, and the control ticks' rows."""
    return sc.simulate(log_every=1), slice(None, None, _hold(sc))


def _diffs(got, r, ticks) -> dict:
    out = {"eta": _rel(got["eta"], r.eta[ticks]), "nu": _rel(got["nu"], r.nu[ticks]),
           "tau": _rel(got["tau"], r.tau_cmd[ticks]), "eta_d": _rel(got["eta_d"], r.eta_d[ticks]),
           "nu_d": _rel(got["nu_d"], r.nu_d[ticks])}
    if got["f"].shape[1]:
        out["f"] = _rel(got["f"], r.thrust_cmd[ticks])
    return out


def _closed_loop(fmu, sc) -> dict:
    n, k = sc.plant.dof, len(sc.plant.thrusters) if "f_1" in {v.name for v in fmu.variables} else 0
    blocks = (("eta", n), ("nu", n), ("tau", n), ("eta_d", n), ("nu_d", n), ("f", k))
    names = [f"{b}_{i + 1}" for b, m in blocks for i in range(m)]
    out = simulate_fmu(str(fmu.path), stop_time=_t_final(sc), output_interval=sc.control_period, output=names)
    return {b: np.column_stack([out[f"{b}_{i + 1}"] for i in range(m)]) if m else np.empty((len(out), 0))
            for b, m in blocks}


@pytest.mark.parametrize("key", list(CASES))
def test_closed_loop_fmu_of_a_pose_reference_is_quasivel_run(fmus, scenarios, key):
    sc = scenarios[key]
    r, ticks = _run(sc)
    diffs = _diffs(_closed_loop(fmus[(key, "closed-loop")], sc), r, ticks)
    print(f"\n{key} closed-loop FMU against quasivel run over {_t_final(sc):g} s, relative to the scale: "
          + ", ".join(f"{b} {v:.1e}" for b, v in diffs.items()))
    assert max(diffs.values()) <= TOL, diffs


@pytest.mark.parametrize("key", list(CASES))
def test_plant_and_controller_fmus_of_a_pose_reference_are_quasivel_run(fmus, scenarios, key, tmp_path):
    sc = scenarios[key]
    r, ticks = _run(sc)
    got = cosimulate(fmus[(key, "plant")], fmus[(key, "controller")], sc, tmp_path, _t_final(sc))
    diffs = _diffs(got, r, ticks)
    print(f"\n{key} plant + controller FMUs against quasivel run over {_t_final(sc):g} s, relative to the scale: "
          + ", ".join(f"{b} {v:.1e}" for b, v in diffs.items()))
    assert max(diffs.values()) <= TOL, diffs


def test_the_comparison_can_fail(scenarios, tmp_path):
    """Another setpoint, or another K_p, moves the loop by far more than the tolerance: the guidance matters."""
    sc = scenarios["bluerov2_station_keeping"]
    r, ticks = _run(sc)
    ref = sc.reference
    for name, other in (("setpoint", dataclasses.replace(ref, poses=ref.poses + np.r_[0.5, 0, 0, 0, 0, 0])),
                        ("K_p", dataclasses.replace(ref, K_p=np.asarray(ref.K_p) * 1.5))):
        f = build_fmu(dataclasses.replace(sc, reference=other), "closed-loop", tmp_path / f"{name}.fmu")
        assert _rel(_closed_loop(f, sc)["nu"], r.nu[ticks]) > 1e-4, name


def test_the_variables_and_the_model_structure(fmus, scenarios):
    """The controller takes eta, nu alone and outputs tau, f, eta_d, nu_d, nu_d_dot, each depending on the whole
    measurement (eta_d on eta); the closed loop outputs eta_d before nu_d; the plant is the plant alone."""
    key = "bluerov2_station_keeping"
    n, k = 6, len(scenarios[key].plant.thrusters)
    expect = {"plant": {"input": [("f", k)], "output": [("eta", n), ("nu", n), ("eta_m", n), ("nu_m", n),
                                                        ("thrust", k)]},
              "controller": {"input": [("eta", n), ("nu", n)],
                             "output": [("tau", n), ("f", k), ("eta_d", n), ("nu_d", n), ("nu_d_dot", n)]},
              "closed-loop": {"input": [], "output": [("eta", n), ("nu", n), ("eta_d", n), ("nu_d", n), ("tau", n),
                                                      ("f", k), ("thrust", k)]}}
    for part in PARTS:
        fmu = fmus[(key, part)]
        assert validate_fmu(str(fmu.path)) == [], part
        md = assert_variables(fmu, expect[part], part)
        eta_d = [v for v in md.modelVariables if v.name.startswith("eta_d_")]
        assert [v.unit for v in eta_d] == ([] if part == "plant" else ["m"] * 3 + ["rad"] * 3)
    md = read_model_description(str(fmus[(key, "controller")].path))
    inputs = {v.name for v in md.modelVariables if v.causality == "input"}
    for u in md.outputs:
        deps = {d.name for d in u.dependencies}
        want = {f"eta_{i + 1}" for i in range(n)} | (set() if u.variable.name.startswith("eta_d")
                                                     else {f"nu_{i + 1}" for i in range(n)})
        assert deps == want and deps <= inputs, u.variable.name
    plant = fmus[(key, "plant")]
    velocity = build_fmu(dataclasses.replace(scenarios[key], reference=qv.load_scenario("bluerov2_current").reference),
                         "plant", plant.path.with_name("velocity_plant.fmu"))
    assert velocity.variables == plant.variables  # the plant FMU does not depend on the reference


def test_sources_compile_pedantic(fmus, tmp_path):
    """The controller and the closed loop carry qv_guidance.c (no qv_reference.c); -std=c99 -pedantic -Werror."""
    headers = Path(fmpy.__file__).parent / "c-code"
    for key in ("bluerov2_station_keeping", "horizontal_waypoints", "quaternion"):
        for part in PARTS:
            d = tmp_path / f"{key}_{part}"
            with zipfile.ZipFile(fmus[(key, part)].path) as zf:
                zf.extractall(d)
            names = {p.name for p in (d / "sources").glob("*.c")}
            assert ("qv_guidance.c" in names) == (part != "plant") and "qv_reference.c" not in names, (key, part)
            srcs = sorted(str(p) for p in (d / "sources").glob("*.c"))
            for extra in (["-DQV_FMI2_STANDARD_HEADERS", "-I", str(headers)], []):
                res = subprocess.run(["gcc", "-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror", "-O2", "-shared",
                                      "-fPIC", "-fvisibility=hidden", *extra, *srcs, "-o", str(d / "x.so"), "-lm"],
                                     capture_output=True, text=True)
                assert res.returncode == 0, f"{key} {part} {extra}: {res.stderr}"


def test_reading_the_outputs_does_not_advance_the_guidance(fmus, scenarios, tmp_path):
    """The controller's outputs are the guidance and the law on copies of their state: read any number of times
    they do not move; the FMU state saved and restored gives the same step again."""
    key = "bluerov2_lawnmower"
    s = Slave(fmus[(key, "controller")], tmp_path, "c").start()
    eta, nu = np.array([0.1, -0.2, 2.1, 0.02, -0.03, 0.1]), np.array([0.1, 0.0, 0.05, 0.0, 0.01, -0.02])
    s.set("eta", eta)
    s.set("nu", nu)
    first = [s.get(b, 6) for b in ("tau", "eta_d", "nu_d", "nu_d_dot")]
    assert np.array_equal(first[1], eta)  # the reference model starts at rest at the first measured pose
    for _ in range(3):
        assert all(np.array_equal(a, s.get(b, 6)) for a, b in zip(first, ("tau", "eta_d", "nu_d", "nu_d_dot")))
    h = scenarios[key].control_period
    s.s.doStep(currentCommunicationPoint=0.0, communicationStepSize=h)
    state = s.s.getFMUstate()
    s.s.doStep(currentCommunicationPoint=h, communicationStepSize=h)
    after = [s.get(b, 6) for b in ("tau", "eta_d", "nu_d")]
    s.s.setFMUstate(state)
    s.s.doStep(currentCommunicationPoint=h, communicationStepSize=h)
    assert all(np.array_equal(a, s.get(b, 6)) for a, b in zip(after, ("tau", "eta_d", "nu_d")))
    assert not np.array_equal(after[1], eta)  # the reference model moved on towards the path
    s.s.freeFMUstate(state)
    s.close()


def test_a_nonfinite_measurement_and_the_pitch_singularity_are_refused(fmus, tmp_path):
    s = Slave(fmus[("bluerov2_station_keeping", "controller")], tmp_path, "c").start()
    s.set("eta", [0.0, 0.0, 0.0, 0.0, 0.0, np.pi])
    s.set("nu", [0.0, np.nan, 0.0, 0.0, 0.0, 0.0])
    with pytest.raises(FMICallException):
        s.get("tau", 6)
    assert any("input nu_2 is not finite at t = 0 s" in m for m in s.log), s.log
    s.s.freeInstance()
    s = Slave(fmus[("bluerov2_station_keeping", "controller")], tmp_path, "c2").start()
    s.set("eta", [0.0, 0.0, 0.0, 0.0, np.pi / 2, np.pi])
    with pytest.raises(FMICallException):
        s.s.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.1)
    assert any("Euler-angle singularity of J(eta)" in m for m in s.log), s.log
    s.s.freeInstance()


def test_quasivel_fmu_builds_a_pose_scenario(tmp_path):
    from click.testing import CliRunner

    from quasivel.cli import main

    out = tmp_path / "sk.fmu"
    r = CliRunner().invoke(main, ["fmu", "bluerov2_station_keeping", "--part", "controller", "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert validate_fmu(str(out)) == []
    with zipfile.ZipFile(out) as zf:
        assert "#define QV_POSE 1" in zf.read("sources/qv_fmu_config.h").decode()
