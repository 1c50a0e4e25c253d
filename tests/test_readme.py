"""The README's examples run as written."""

import re
from pathlib import Path

import numpy as np

import quasivel as qv

README = (Path(__file__).parents[1] / "README.md").read_text()


def _blocks(lang):
    return re.findall(rf"```{lang}\n(.*?)```", README, flags=re.S)


def test_python_example_runs(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    first, batch = _blocks("python")
    ns = {}
    exec(compile(first, "README.md", "exec"), ns)
    assert (tmp_path / "trajectory.csv").exists()
    assert np.max(np.abs(ns["res"].error[-1])) < 1e-3
    assert ns["case2"].metadata["scenario"] == "case2"
    exec(compile(batch, "README.md", "exec"), ns)
    assert list(ns["batch"].status) == ["ok"] * 5


def test_vehicle_and_scenario_examples_load_and_run(tmp_path):
    vehicle_toml, scenario_toml = _blocks("toml")
    (tmp_path / "my_rov.toml").write_text(vehicle_toml)
    (tmp_path / "my_test.toml").write_text(scenario_toml)
    v = qv.load_vehicle(tmp_path / "my_rov.toml")
    assert v.dof == 6 and v.name == "my_rov"
    sc = qv.load_scenario(tmp_path / "my_test.toml")
    assert sc.plant.mass == 0.8 * v.mass and sc.controller.model.mass == v.mass
    r = sc.simulate(t_final=5.0)
    assert len(r.t) == 5.0 / 0.001 / 10 + 1
    assert np.all(np.abs(r.tau) <= v.tau_max)
