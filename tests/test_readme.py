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
    vehicle_toml, scenario_toml, _ = _blocks("toml")
    (tmp_path / "my_rov.toml").write_text(vehicle_toml)
    (tmp_path / "my_test.toml").write_text(scenario_toml)
    v = qv.load_vehicle(tmp_path / "my_rov.toml")
    assert v.dof == 6 and v.name == "my_rov"
    sc = qv.load_scenario(tmp_path / "my_test.toml")
    assert sc.plant.mass == 0.8 * v.mass and sc.controller.model.mass == v.mass
    r = sc.simulate(t_final=5.0)
    assert len(r.t) == 5.0 / 0.001 / 10 + 1
    assert np.all(np.abs(r.tau) <= v.tau_max)


def test_the_guidance_example_runs(tmp_path):
    """The pose-reference block of "Above velocity", as the [reference] and [guidance] of bluerov2_current."""
    import tomllib

    from quasivel import _config
    from quasivel.sim.scenarios import scenario_from_dict

    _, _, guidance_toml = _blocks("toml")
    path = _config.builtin_path("scenarios", "bluerov2_current")
    data = {**_config.read_toml(path), **tomllib.loads(guidance_toml)}
    sc = scenario_from_dict(data, source=str(path))
    assert sc.reference.kind == "waypoints" and sc.reference.K_p.tolist() == [0.3, 0.3, 0.3, 0.8, 0.8, 0.8]
    r = sc.simulate(t_final=30.0)
    assert r.eta_d is not None and np.max(np.abs(r.eta[:, :3] - r.eta_d[:, :3])) < 0.5
