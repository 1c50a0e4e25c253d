"""The FMUs of the vertical plane and of a model with extra damping terms, in a current, against ``quasivel run``.

tests/test_features.py runs each feature's own short scenario down the three FMU paths (still water,
no sensors); here each comes with a current (the vertical plane's body current ``R_v(theta)^T [v_N,
v_D]`` and its rate, the damping terms in the relative velocity) and sensors (noise, bias, delay),
over 10 s, every quantity relative to its scale, tolerance 1e-9. The oracle is ``qv.simulate`` (the
compiled kernel); the FMUs share no code with it.
"""

from __future__ import annotations

import shutil
import subprocess
import zipfile

import numpy as np
import pytest

from helpers import builtin_dict
from quasivel.codegen.fmu import build_fmu
from quasivel.sim.scenarios import scenario_from_dict
from test_fmu import Slave

from fmpy import read_model_description, simulate_fmu  # noqa: E402

pytestmark = [pytest.mark.skipif(shutil.which("gcc") is None,
                                 reason="gcc not found on PATH: the FMUs are compiled here (apt-get install gcc)"),
              pytest.mark.filterwarnings("ignore::quasivel.model.dissipativity.DampingWarning")]

PARTS = ("plant", "controller", "closed-loop")
T_FINAL = 10.0
TOL = 1e-9


def _vertical():
    """case3_vertical (u, w, q) in a current of 0.2 m/s north and 0.05 m/s down, noisy, biased, delayed sensors."""
    d = builtin_dict("scenarios", "case3_vertical")
    d.update(name="vert_real", t_final=T_FINAL, control_period=0.01)
    d["environment"] = {"current": [0.2, 0.05]}
    d["sensors"] = {"noise_nu": [0.002, 0.002, 0.001], "bias_eta": [0.0, 0.01, 0.002], "delay": 0.02, "seed": 4}
    return scenario_from_dict(d, name="vert_real")


def _cybership():
    """Cybership II with its published cubic and |v| damping terms in a current, sensors, 20 Hz."""
    d = {"name": "cyber_real", "vehicle": "cybership2_published", "dt": 0.01, "t_final": T_FINAL,
         "control_period": 0.05,
         "controller": {"type": "gvc", "k_D": [5.0] * 3, "k_I": [5.0] * 3, "Lambda": [1.5] * 3},
         "reference": {"type": "sinusoids", "offset": [0.3, 0.0, 0.0],
                       "terms": [[0, 0.1, 0.5, 0.0], [1, 0.05, 0.8, 1.0], [2, 0.05, 0.6, 0.0]]},
         "environment": {"current": [0.05, -0.03]},
         "sensors": {"noise_nu": [0.002, 0.002, 0.001], "delay": 0.1, "seed": 9}}
    return scenario_from_dict(d, name="cyber_real")


@pytest.fixture(scope="module")
def scenarios():
    return {"vert": _vertical(), "cyber": _cybership()}


@pytest.fixture(scope="module")
def fmus(scenarios, tmp_path_factory):
    d = tmp_path_factory.mktemp("fmu_planes")
    return {(s, part): build_fmu(sc, part, d / f"{s}_{part}.fmu") for s, sc in scenarios.items() for part in PARTS}


@pytest.fixture(scope="module")
def runs(scenarios):
    return {s: sc.simulate(t_final=T_FINAL, log_every=round(sc.control_period / sc.options["dt"]))
            for s, sc in scenarios.items()}


def _rel(a, b) -> float:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    assert a.shape == b.shape, (a.shape, b.shape)
    return float(np.max(np.abs(a - b)) / max(1.0, float(np.max(np.abs(b)))))


def test_each_scenario_has_its_features_on(scenarios):
    from quasivel.features import active

    assert {"vertical_plane", "current", "sensor_noise", "sensor_delay"} <= set(active(scenarios["vert"]))
    assert {"damping_terms", "current", "sensor_noise", "sensor_delay"} <= set(active(scenarios["cyber"]))


@pytest.mark.parametrize("key", ["vert", "cyber"])
def test_closed_loop_fmu_is_quasivel_run(fmus, scenarios, runs, key):
    sc, r, n = scenarios[key], runs[key], 3
    names = [f"{b}_{i + 1}" for b in ("eta", "nu", "tau") for i in range(n)]
    out = simulate_fmu(str(fmus[(key, "closed-loop")].path), stop_time=T_FINAL, output_interval=sc.control_period,
                       output=names)
    got = {b: np.column_stack([out[f"{b}_{i + 1}"] for i in range(n)]) for b in ("eta", "nu", "tau")}
    diffs = {"eta": _rel(got["eta"], r.eta), "nu": _rel(got["nu"], r.nu), "tau": _rel(got["tau"], r.tau_cmd)}
    print(f"{key} closed-loop FMU against quasivel run over {T_FINAL:g} s, relative to the scale: "
          + ", ".join(f"{b} {v:.1e}" for b, v in diffs.items()))
    assert max(diffs.values()) <= TOL, diffs
    assert np.max(np.abs(r.nu[-1])) > 0.05  # the loop moves


@pytest.mark.parametrize("key", ["vert", "cyber"])
def test_plant_and_controller_fmus_cosimulated_are_quasivel_run(fmus, scenarios, runs, key, tmp_path):
    sc, r, n, h = scenarios[key], runs[key], 3, scenarios[key].control_period
    plant = Slave(fmus[(key, "plant")], tmp_path, "plant").start()
    ctrl = Slave(fmus[(key, "controller")], tmp_path, "ctrl").start()
    steps = round(T_FINAL / h)
    got = {b: np.empty((steps + 1, n)) for b in ("eta", "nu", "tau")}
    for i in range(steps + 1):
        t = i * h
        got["eta"][i], got["nu"][i] = plant.get("eta", n), plant.get("nu", n)
        nu_d, nu_d_dot = sc.reference.evaluate(t)
        for block, v in (("eta", plant.get("eta_m", n)), ("nu", plant.get("nu_m", n)), ("nu_d", nu_d),
                         ("nu_d_dot", nu_d_dot)):
            ctrl.set(block, v)
        got["tau"][i] = ctrl.get("tau", n)
        if i == steps:
            break
        plant.set("tau", got["tau"][i])
        ctrl.s.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        plant.s.doStep(currentCommunicationPoint=t, communicationStepSize=h)
    assert plant.log == [] and ctrl.log == []
    plant.close()
    ctrl.close()
    diffs = {"eta": _rel(got["eta"], r.eta), "nu": _rel(got["nu"], r.nu), "tau": _rel(got["tau"], r.tau_cmd)}
    print(f"{key} plant + controller FMUs against quasivel run over {T_FINAL:g} s, relative to the scale: "
          + ", ".join(f"{b} {v:.1e}" for b, v in diffs.items()))
    assert max(diffs.values()) <= TOL, diffs


def test_the_vertical_planes_variables(fmus):
    """Named x, z, theta / u, w, q / X, Z, M; the controller's tau depends on theta (g(eta))."""
    md = read_model_description(str(fmus[("vert", "plant")].path))
    v = {sv.name: sv for sv in md.modelVariables}
    assert [v[f"eta_{i}"].unit for i in (1, 2, 3)] == ["m", "m", "rad"]
    assert "z" in v["eta_2"].description and "theta" in v["eta_3"].description
    assert "w" in v["nu_2"].description and "q" in v["nu_3"].description
    assert "Z" in v["tau_2"].description and v["tau_3"].unit == "N.m" and "pitch" in v["tau_3"].description
    md = read_model_description(str(fmus[("vert", "controller")].path))
    names = [sv.name for sv in md.modelVariables]
    for out in md.outputs:
        deps = {d.name for d in out.dependencies}
        assert "eta_3" in deps and "eta_1" not in deps and "eta_2" not in deps, (out.variable.name, deps)
    md = read_model_description(str(fmus[("cyber", "controller")].path))
    assert all(not any(d.name.startswith("eta_") for d in out.dependencies) for out in md.outputs), names


def test_sources_compile_pedantic(fmus, tmp_path):
    for (key, part), fmu in fmus.items():
        d = tmp_path / f"{key}_{part}"
        with zipfile.ZipFile(fmu.path) as zf:
            zf.extractall(d)
        srcs = sorted(str(p) for p in (d / "sources").glob("*.c"))
        if part != "controller":
            text = (d / "sources" / "qv_plant.c").read_text()
            assert ("vertical plane" in text) == (key == "vert")
            assert ("extra damping terms" in text) == (key == "cyber")
        res = subprocess.run(["gcc", "-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror", "-O2", "-shared",
                              "-fPIC", "-fvisibility=hidden", *srcs, "-o", str(d / "x.so"), "-lm"],
                             capture_output=True, text=True)
        assert res.returncode == 0, f"{key} {part}: {res.stderr}"
