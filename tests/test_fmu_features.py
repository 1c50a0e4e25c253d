"""The FMUs of a real vehicle: thrusters and allocation, a current, sensors, against ``quasivel run``.

Issue 18's criterion: the closed-loop FMU of ``bluerov2_current`` (eight thrusters with their lag,
QP allocation, a 0.3 m/s current, DVL-like noise, a 10 Hz controller), simulated in FMPy, is
``quasivel run bluerov2_current`` with the same seed to 1e-9 of the scale over 20 s; the plant and
controller FMUs co-simulated in FMPy likewise (the plant's measured outputs ``eta_m``, ``nu_m`` into the
controller, its thrust commands ``f`` into the plant). The same on a Gauss-Markov current with
biased, delayed sensors and the pseudo-inverse allocation (6 DOF), and on the hovercraft (3 DOF,
push-only fans) in a current with noisy sensors. The oracle is ``qv.simulate`` (the compiled kernel,
itself checked against the NumPy loop in tests/test_features.py); the FMUs share no code with it:
generated C, the tables (the current's samples, the noise) drawn by the package in Python, as the
run draws them.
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
from helpers import builtin_dict
from quasivel.codegen.fmu import build_fmu
from quasivel.sim.scenarios import scenario_from_dict
from test_fmu import Slave

import fmpy  # noqa: E402
from fmpy import read_model_description, simulate_fmu  # noqa: E402
from fmpy.fmi1 import FMICallException  # noqa: E402
from fmpy.validation import validate_fmu  # noqa: E402

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None,
                                reason="gcc not found on PATH: the FMUs are compiled here (apt-get install gcc)")

PARTS = ("plant", "controller", "closed-loop")
T_FINAL = 20.0
TOL = 1e-9


def _gauss_markov() -> qv.Scenario:
    """bluerov2_current with a Gauss-Markov current, biased and delayed sensors, pinv allocation, 20 s."""
    d = builtin_dict("scenarios", "bluerov2_current")
    d.update(name="rov_gm", t_final=T_FINAL)
    d["environment"] = {"current": [0.25, 0.05, 0.0], "seed": 7,
                        "gauss_markov": {"mu": 0.2, "sigma": 0.05, "mu_direction": 0.1, "sigma_direction": 0.05,
                                         "period": 0.5}}
    d["sensors"] = {**d["sensors"], "bias_nu": [0.005, 0.0, 0.0, 0.0, 0.0, 0.001], "delay": 0.05, "seed": 11}
    d["actuators"]["method"] = "pinv"
    return scenario_from_dict(d, name="rov_gm")


def _hovercraft() -> qv.Scenario:
    """The hovercraft (3 DOF, two push-only fans and a lateral thruster) in a current, noisy sensors, 10 Hz."""
    d = builtin_dict("scenarios", "hovercraft")
    d.update(name="hover_real", t_final=T_FINAL, control_period=0.1)
    d["environment"] = {"current": [0.05, -0.03]}
    d["sensors"] = {"noise_nu": [0.005, 0.005, 0.002], "bias_eta": [0.0, 0.0, 0.01], "delay": 0.02, "seed": 5}
    return scenario_from_dict(d, name="hover_real")


@pytest.fixture(scope="module")
def scenarios():
    return {"rov": qv.load_scenario("bluerov2_current"), "gm": _gauss_markov(), "hover": _hovercraft()}


@pytest.fixture(scope="module")
def fmus(scenarios, tmp_path_factory):
    d = tmp_path_factory.mktemp("fmu_features")
    return {(s, part): build_fmu(sc, part, d / f"{s}_{part}.fmu") for s, sc in scenarios.items() for part in PARTS}


@pytest.fixture(scope="module")
def runs(scenarios):
    """``quasivel run`` of each scenario over 20 s, logged at every RK4 step."""
    return {s: sc.simulate(t_final=T_FINAL, log_every=1) for s, sc in scenarios.items()}


def assert_variables(fmu, expect: dict, part: str):
    """The FMU's variables of each causality are exactly ``expect``'s blocks, ``{causality: [(name, size)]}``,
    in order (``name_1 ... name_size``); returns the model description."""
    md = read_model_description(str(fmu.path))
    for causality, blocks in expect.items():
        got = [v.name for v in md.modelVariables if v.causality == causality]
        assert got == [f"{b}_{i + 1}" for b, m in blocks for i in range(m)], (part, causality)
    return md


def _rel(a, b) -> float:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    assert a.shape == b.shape, (a.shape, b.shape)
    return float(np.max(np.abs(a - b)) / max(1.0, float(np.max(np.abs(b)))))


def _hold(sc) -> int:
    return round(sc.control_period / sc.options["dt"])


def _closed_loop(fmu, sc) -> dict:
    n, k = sc.plant.dof, len(sc.plant.thrusters)
    names = [f"{b}_{i + 1}" for b in ("eta", "nu", "tau") for i in range(n)]
    names += [f"{b}_{j + 1}" for b in ("f", "thrust") for j in range(k)]
    out = simulate_fmu(str(fmu.path), stop_time=T_FINAL, output_interval=sc.control_period, output=names)
    cols = lambda b, m: np.column_stack([out[f"{b}_{i + 1}"] for i in range(m)])  # noqa: E731
    return {"t": out["time"], "eta": cols("eta", n), "nu": cols("nu", n), "tau": cols("tau", n), "f": cols("f", k),
            "thrust": cols("thrust", k)}


def cosimulate(plant_fmu, controller_fmu, sc, tmp, t_final: float = T_FINAL) -> dict:
    """Plant FMU + controller FMU in FMPy at h = the control period: the measurement (``eta_m``, ``nu_m``;
    the state without sensors) into the law, f (tau without thrusters) into the plant. With a pose reference
    the controller's guidance makes nu_d from the measurement; its outputs ``eta_d``, ``nu_d`` are recorded."""
    n, k, h = sc.plant.dof, len(sc.plant.thrusters), sc.control_period
    plant = Slave(plant_fmu, tmp, "plant").start()
    ctrl = Slave(controller_fmu, tmp, "ctrl").start()
    y = "_m" if "eta_m_1" in plant.vr else ""
    u, m = ("f", k) if "f_1" in plant.vr else ("tau", n)
    pose = "eta_d_1" in ctrl.vr
    steps = round(t_final / h)
    blocks = (("eta", n), ("nu", n), ("f", k), ("tau", n)) + ((("eta_d", n), ("nu_d", n)) if pose else ())
    got = {b: np.empty((steps + 1, w)) for b, w in blocks}
    for i in range(steps + 1):
        t = i * h
        got["eta"][i], got["nu"][i] = plant.get("eta", n), plant.get("nu", n)
        ctrl.set("eta", plant.get("eta" + y, n))
        ctrl.set("nu", plant.get("nu" + y, n))
        if not pose:
            nu_d, nu_d_dot = sc.reference.evaluate(t)
            ctrl.set("nu_d", nu_d)
            ctrl.set("nu_d_dot", nu_d_dot)
        for b, w in blocks[2:]:
            if w:
                got[b][i] = ctrl.get(b, w)
        if i == steps:
            break
        plant.set(u, got[u][i])
        ctrl.s.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        plant.s.doStep(currentCommunicationPoint=t, communicationStepSize=h)
    assert plant.log == [] and ctrl.log == []
    plant.close()
    ctrl.close()
    return got


@pytest.mark.parametrize("key", ["rov", "gm", "hover"])
def test_closed_loop_fmu_is_quasivel_run(fmus, scenarios, runs, key):
    sc, r = scenarios[key], runs[key]
    got = _closed_loop(fmus[(key, "closed-loop")], sc)
    ticks = slice(None, None, _hold(sc))
    diffs = {"eta": _rel(got["eta"], r.eta[ticks]), "nu": _rel(got["nu"], r.nu[ticks]),
             "tau": _rel(got["tau"], r.tau_cmd[ticks]), "f": _rel(got["f"], r.thrust_cmd[ticks]),
             # thrust_j: delivered over the last RK4 step; the run logs the one over the step that starts there
             "thrust": _rel(got["thrust"][1:], r.thrust[_hold(sc) - 1::_hold(sc)])}
    print(f"{key} closed-loop FMU against quasivel run over {T_FINAL:g} s, relative to the scale: "
          + ", ".join(f"{b} {v:.1e}" for b, v in diffs.items()))
    assert max(diffs.values()) <= TOL, diffs
    assert np.array_equal(got["thrust"][0], np.zeros(len(sc.plant.thrusters)))


@pytest.mark.parametrize("key", ["rov", "gm", "hover"])
def test_plant_and_controller_fmus_cosimulated_are_quasivel_run(fmus, scenarios, runs, key, tmp_path):
    sc, r = scenarios[key], runs[key]
    got = cosimulate(fmus[(key, "plant")], fmus[(key, "controller")], sc, tmp_path)
    ticks = slice(None, None, _hold(sc))
    diffs = {"eta": _rel(got["eta"], r.eta[ticks]), "nu": _rel(got["nu"], r.nu[ticks]),
             "tau": _rel(got["tau"], r.tau_cmd[ticks]), "f": _rel(got["f"], r.thrust_cmd[ticks])}
    print(f"{key} plant + controller FMUs against quasivel run over {T_FINAL:g} s, relative to the scale: "
          + ", ".join(f"{b} {v:.1e}" for b, v in diffs.items()))
    assert max(diffs.values()) <= TOL, diffs


def test_the_comparison_can_fail(scenarios, runs, tmp_path):
    """Another noise seed, or still water, moves the loop by far more than the tolerance: the features matter."""
    sc, r = scenarios["rov"], runs["rov"]
    ticks = slice(None, None, _hold(sc))
    other = dataclasses.replace(sc.options["sensors"], seed=2)
    for name, options in (("seed", {**sc.options, "sensors": other}), ("still", {**sc.options, "environment": None})):
        f = build_fmu(dataclasses.replace(sc, options=options), "closed-loop", tmp_path / f"{name}.fmu")
        got = _closed_loop(f, sc)
        assert _rel(got["nu"], r.nu[ticks]) > 1e-4, name


@pytest.mark.parametrize("key", ["rov", "hover"])
def test_the_variables_of_each_part(fmus, scenarios, key):
    sc = scenarios[key]
    n, k = sc.plant.dof, len(sc.plant.thrusters)
    expect = {"plant": {"input": [("f", k)], "output": [("eta", n), ("nu", n), ("eta_m", n), ("nu_m", n),
                                                        ("thrust", k)]},
              "controller": {"input": [("eta", n), ("nu", n), ("nu_d", n), ("nu_d_dot", n)],
                             "output": [("tau", n), ("f", k)]},
              "closed-loop": {"input": [], "output": [("eta", n), ("nu", n), ("nu_d", n), ("tau", n), ("f", k),
                                                      ("thrust", k)]}}
    for part in PARTS:
        fmu = fmus[(key, part)]
        assert validate_fmu(str(fmu.path)) == [], part
        md = assert_variables(fmu, expect[part], part)
        f_vars = [v for v in md.modelVariables if v.name.startswith(("f_", "thrust_"))]
        assert all(v.unit == "N" for v in f_vars)
        names = [th.name for th in sc.plant.thrusters]
        assert all(names[int(v.name.rsplit("_", 1)[1]) - 1] in v.description for v in f_vars)


def test_sources_compile_pedantic(fmus, tmp_path):
    """The thrusters', the current's and the sensors' C with -std=c99 -pedantic -Wall -Wextra -Werror."""
    headers = Path(fmpy.__file__).parent / "c-code"
    for (key, part), fmu in fmus.items():
        d = tmp_path / f"{key}_{part}"
        with zipfile.ZipFile(fmu.path) as zf:
            zf.extractall(d)
        srcs = sorted(str(p) for p in (d / "sources").glob("*.c"))
        want = {"plant": {"qv_plant.c", "qv_thrusters.c", "qv_current.c", "qv_sensors.c"},
                "controller": {"qv_law.c"}, "closed-loop": {"qv_thrusters.c", "qv_current.c", "qv_sensors.c"}}
        assert want[part] <= {Path(s).name for s in srcs}
        for extra in (["-DQV_FMI2_STANDARD_HEADERS", "-I", str(headers)], []):
            res = subprocess.run(["gcc", "-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror", "-O2", "-shared",
                                  "-fPIC", "-fvisibility=hidden", *extra, *srcs, "-o", str(d / "x.so"), "-lm"],
                                 capture_output=True, text=True)
            assert res.returncode == 0, f"{key} {part} {extra}: {res.stderr}"


def test_a_nonfinite_thrust_command_is_refused(fmus, tmp_path):
    s = Slave(fmus[("rov", "plant")], tmp_path, "p").start()
    f = np.zeros(8)
    f[2] = np.nan
    s.set("f", f)
    with pytest.raises(FMICallException):
        s.s.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.1)
    assert any("input f_3 is not finite" in m for m in s.log), s.log
    s.s.freeInstance()


def test_past_the_noise_table_the_fmu_stops_with_a_message(scenarios, tmp_path):
    sc = scenarios["hover"]
    short = dataclasses.replace(sc, options={**sc.options, "t_final": 1.0})
    s = Slave(build_fmu(short, "closed-loop", tmp_path / "short.fmu"), tmp_path, "cl").start()
    s.s.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.9)
    with pytest.raises(FMICallException):
        s.s.doStep(currentCommunicationPoint=0.9, communicationStepSize=0.2)
    assert any("noise table of this FMU ends at t = 1 s" in m for m in s.log), s.log
    s.s.freeInstance()


def test_what_the_fmus_do_not_carry_is_refused_in_one_line(scenarios, tmp_path):
    ff = dataclasses.replace(scenarios["rov"], options={**scenarios["rov"].options, "current_feedforward": True})
    with pytest.raises(qv.QuasivelError, match="current feed-forward"):
        build_fmu(ff, "closed-loop", tmp_path / "ff.fmu")
