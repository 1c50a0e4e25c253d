"""Scenario tables of a real vehicle (issue 8): [environment], [actuators], [sensors], [simulation],
[controller] integrator / current_feedforward, the top-level ``plane``, their errors, their path to
simulate_closed_loop, the built-in scenarios that use them, and the SPEC keys that vary them.
"""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import quasivel as qv
from quasivel.cli import main
from quasivel.errors import ConfigError
from quasivel.sim import scenario_tables, scenarios
from quasivel.model.uncertainty import PARAMETERS, parse_spec, spec_from_mapping

ROOT = Path(__file__).parents[1]
CASE3 = {"vehicle": "underwater_250", "t_final": 1.0, "dt": 0.01,
         "controller": {"type": "gvc", "k_D": 10, "k_I": 10, "Lambda": 1.5}}
NEW_OPTIONS = ("environment", "actuators", "sensors", "integrator", "current_feedforward", "attitude")


def case3(**tables) -> dict:
    d = {**CASE3, "controller": dict(CASE3["controller"])}
    for k, v in tables.items():
        if k == "controller":
            d["controller"].update(v)
        else:
            d[k] = v
    return d


def error_of(data: dict, source="s.toml") -> str:
    with pytest.raises(ConfigError) as err:
        scenarios.scenario_from_dict(data, source=source)
    return str(err.value)


# --------------------------------------------------------------------------- a plain scenario is unchanged
def test_a_scenario_without_the_tables_has_none_of_their_options():
    for name in ("case1", "case2", "case3"):
        sc = qv.load_scenario(name)
        assert not set(NEW_OPTIONS) & set(sc.options), name


# --------------------------------------------------------------------------- [controller] and [simulation]
def test_integrator_and_feedforward_reach_the_options():
    sc = scenarios.scenario_from_dict(case3(controller={"integrator": "discrete"}))
    assert sc.options["integrator"] == "discrete" and "current_feedforward" not in sc.options
    sc = scenarios.scenario_from_dict(case3(controller={"integrator": "continuous", "current_feedforward": False}))
    assert sc.options["integrator"] == "continuous" and sc.options["current_feedforward"] is False
    # the integrator key is not taken for a gain of the law
    assert "integrator" not in sc.controller.gains


def test_integrator_errors():
    msg = error_of(case3(controller={"integrator": "sampled"}))
    assert msg.startswith("s.toml: key 'controller.integrator': ") and "\n" not in msg
    msg = error_of(case3(controller={"current_feedforward": True}))
    assert msg == "s.toml: key 'controller.current_feedforward': true needs a current: the scenario has no " \
                  "[environment] table"
    msg = error_of(case3(controller={"current_feedforward": 1}))
    assert "key 'controller.current_feedforward'" in msg


def test_continuous_with_sensors_names_both_keys():
    msg = error_of(case3(controller={"integrator": "continuous"}, sensors={"noise_nu": 0.01}))
    assert msg.startswith("s.toml: key 'controller.integrator': ") and "'sensors'" in msg and "\n" not in msg


def test_attitude():
    sc = scenarios.scenario_from_dict(case3(simulation={"attitude": "quaternion"}))
    assert sc.options["attitude"] == "quaternion"
    assert scenarios.scenario_from_dict(case3(simulation={}))  .options["attitude"] == "euler"
    msg = error_of({"vehicle": "cybership2", "controller": {"k_D": 1, "k_I": 1, "Lambda": 1},
                    "simulation": {"attitude": "quaternion"}})
    assert msg.startswith("s.toml: key 'simulation.attitude': \"quaternion\" is for 6-DOF vehicles")
    assert error_of(case3(simulation={"attitude": "rodrigues"})).startswith("s.toml: key 'simulation.attitude': ")
    assert error_of(case3(simulation={"attitud": "euler"})) == "s.toml: key 'simulation.attitud': unknown key"
    assert error_of(case3(simulation="euler")).startswith("s.toml: key 'simulation': ")


# --------------------------------------------------------------------------- [actuators]
def test_actuators_need_thrusters():
    msg = error_of(case3(actuators={"allocation": True}))
    assert msg == "s.toml: key 'actuators.allocation': vehicle 'underwater_250' has no [[thrusters]]"
    assert error_of(case3(actuators={})) == msg  # allocation defaults to true


def test_actuators_table_errors():
    assert error_of(case3(actuators={"alocation": True})) == "s.toml: key 'actuators.alocation': unknown key"
    assert error_of(case3(actuators={"method": "lsq"})).startswith("s.toml: key 'actuators.method': ")
    assert error_of(case3(actuators={"allocation": "yes"})).startswith("s.toml: key 'actuators.allocation': ")


def test_actuators_with_thrusters():
    vehicles = [v for v in qv.builtin_vehicles() if qv.load_vehicle(v).thrusters]
    v = qv.load_vehicle(vehicles[0])
    k = len(v.thrusters)
    n = v.dof
    base = {"vehicle": vehicles[0], "t_final": 1.0, "dt": 0.01,
            "controller": {"k_D": 1, "k_I": 1, "Lambda": 1}, "reference": {"type": "constant", "values": [0.0] * n}}
    sc = scenarios.scenario_from_dict({**base, "actuators": {"method": "pinv", "weights": [2.0] * k}})
    act = sc.options["actuators"]
    assert act.allocation and act.method == "pinv" and np.array_equal(act.weights, [2.0] * k)
    msg = error_of({**base, "actuators": {"weights": [1.0] * (k + 1)}})
    assert msg.startswith(f"s.toml: key 'actuators.weights': must have {k} entries, one per thruster")
    assert error_of({**base, "actuators": {"weights": [0.0] * k}}).startswith("s.toml: key 'actuators.weights': ")


# --------------------------------------------------------------------------- [sensors]
def test_sensors_table_errors_before_the_model():
    assert error_of(case3(sensors={"noise": 0.1})) == "s.toml: key 'sensors.noise': unknown key"
    assert error_of(case3(sensors={"seed": 1.5})).startswith("s.toml: key 'sensors.seed': ")


def test_sensors_delay_errors():
    msg = error_of(case3(sensors={"delay": 0.015}))
    assert msg == "s.toml: key 'sensors.delay': must be a whole multiple of dt = 0.01 s, got 0.015"
    msg = error_of(case3(sensors={"delay": -0.01}))
    assert msg.startswith("s.toml: key 'sensors.delay': ") and "\n" not in msg


def test_sensors_imply_the_discrete_controller():
    sc = scenarios.scenario_from_dict(case3(sensors={"noise_nu": [0.01, 0.01, 0.01, 0.005, 0.005, 0.005],
                                                     "delay": 0.02, "seed": 3}))
    s = sc.options["sensors"]
    assert sc.options["integrator"] == "discrete"
    assert np.allclose(s.noise_nu, [0.01, 0.01, 0.01, 0.005, 0.005, 0.005]) and s.delay == 0.02 and s.seed == 3
    assert np.array_equal(s.noise_eta, np.zeros(6)) and np.array_equal(s.bias_nu, np.zeros(6))
    msg = error_of(case3(sensors={"noise_nu": [0.01, 0.01]}))
    assert msg.startswith("s.toml: key 'sensors.noise_nu': ") and "\n" not in msg


# --------------------------------------------------------------------------- [environment]
def test_environment_table_errors_before_the_model():
    assert error_of(case3(environment={"curent": [0.3, 0, 0]})) == "s.toml: key 'environment.curent': unknown key"
    assert error_of(case3(environment={"gauss_markov": {"tau": 1.0}})) == \
        "s.toml: key 'environment.gauss_markov.tau': unknown key"


def test_environment_reaches_the_options():
    sc = scenarios.scenario_from_dict(case3(environment={"current": [0.3, 0.0, 0.1]},
                                            controller={"current_feedforward": True}))
    assert np.allclose(sc.options["environment"].velocity, [0.3, 0.0, 0.1])
    assert sc.options["current_feedforward"] is True
    sc = scenarios.scenario_from_dict({"vehicle": "cybership2", "controller": {"k_D": 5, "k_I": 5, "Lambda": 1},
                                       "reference": {"type": "constant", "values": [0.2, 0.0, 0.0]},
                                       "environment": {"current": [0.1, -0.2]}})
    assert np.allclose(sc.options["environment"].velocity, [0.1, -0.2, 0.0])  # [v_N, v_E] in the horizontal plane
    msg = error_of(case3(environment={"current": [0.3, 0.0]}))
    assert msg.startswith("s.toml: key 'environment.current': ") and "\n" not in msg


# --------------------------------------------------------------------------- plane
def test_plane_of_a_planar_vehicle():
    msg = error_of({"vehicle": "cybership2", "plane": "vertical", "controller": {"k_D": 1, "k_I": 1, "Lambda": 1}})
    assert msg == ("s.toml: key 'plane': the scenario is in the vertical plane, but vehicle 'cybership2' is a "
                   "3-DOF vehicle in the horizontal plane")
    assert error_of(case3(plane="diagonal")).startswith("s.toml: key 'plane': ")
    sc = scenarios.scenario_from_dict({"vehicle": "cybership2", "plane": "horizontal",
                                       "controller": {"k_D": 1, "k_I": 1, "Lambda": 1}})
    assert sc.plant.dof == 3


def test_plane_restricts_vehicle_and_model():
    sc = scenarios.scenario_from_dict(case3(plane="vertical", reference={"type": "constant", "values": [1, 0, 0]}))
    v6 = qv.load_vehicle("underwater_250")
    assert sc.plant.dof == 3 and sc.controller.model.dof == 3 and tuple(sc.plant.labels) == ("u", "w", "q")
    rows = [0, 2, 4]
    assert np.allclose(sc.plant.M, v6.M[np.ix_(rows, rows)])
    msg = error_of(case3(plane="vertical", reference={"type": "constant", "values": [1, 0, 0, 0, 0, 0]}))
    assert "key 'reference.values': must have 3 entries" in msg


# --------------------------------------------------------------------------- to simulate_closed_loop
def test_options_reach_simulate_closed_loop(monkeypatch):
    seen = {}

    def fake(plant, controller, reference, **kwargs):
        seen.update(kwargs)
        return "result"

    monkeypatch.setattr(scenarios, "simulate_closed_loop", fake)
    sc = scenarios.scenario_from_dict(case3(controller={"integrator": "discrete", "current_feedforward": False},
                                            simulation={"attitude": "quaternion"}, control_period=0.05))
    assert sc.simulate(t_final=0.5) == "result"
    assert seen["integrator"] == "discrete" and seen["attitude"] == "quaternion"
    assert seen["current_feedforward"] is False and seen["control_period"] == 0.05 and seen["t_final"] == 0.5
    seen.clear()
    scenarios.scenario_from_dict(case3()).simulate()
    assert not set(NEW_OPTIONS) & set(seen)  # a plain scenario passes none of them


def test_the_new_options_canonicalise_for_the_sweep_hash():
    from quasivel.studies import sweep_store

    sc = scenarios.scenario_from_dict(case3(controller={"integrator": "discrete"}, simulation={}))
    doc = {k: sweep_store._canonical(v) for k, v in sc.options.items()}
    import json

    assert json.loads(json.dumps(doc)) == doc
    assert sweep_store.model_sha256(sc, [sc.controller]) != sweep_store.model_sha256(
        scenarios.scenario_from_dict(case3(controller={"integrator": "continuous"})), [sc.controller])


# --------------------------------------------------------------------------- the command line
def test_cli_run_on_a_bad_file_is_one_line_exit_2(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('vehicle = "underwater_250"\n[controller]\nk_D = 10\nk_I = 10\nLambda = 1.5\n'
                   '[actuators]\nallocation = true\n')
    r = CliRunner().invoke(main, ["run", str(bad), "--out", str(tmp_path / "out")])
    assert r.exit_code == 2, r.output
    lines = r.stderr.strip().splitlines()
    assert lines == [f"quasivel: error: {bad}: key 'actuators.allocation': vehicle 'underwater_250' has no "
                     "[[thrusters]]"]
    assert not (tmp_path / "out").exists()


# --------------------------------------------------------------------------- the dissipativity check
def test_reference_box_spans_the_reference():
    ref = qv.sim.references.piecewise_linear([0.0, 10.0, 20.0], [[0.0, -1.0, 0.5], [2.0, 0.5, 0.5],
                                                                 [1.0, 0.0, 0.5]])
    low, high = scenario_tables.reference_box(ref, 20.0)
    assert np.allclose(low, [0.0, 0.0, 0.5]) and np.allclose(high, [2.0, 1.0, 0.5])
    low, high = scenario_tables.reference_box(ref, 5.0)
    assert np.allclose(high, [1.0, 1.0, 0.5]) and np.allclose(low, [0.0, 0.25, 0.5])


def test_dissipativity_refusal_names_eigenvalue_and_velocity(monkeypatch):
    import quasivel.model.dissipativity as dissipativity

    calls = []

    def margin(vehicle, Upsilon, k_D, nu_box):
        calls.append(np.array(nu_box))
        high = np.asarray(nu_box)[:, 1]
        return (-0.25, high) if high[0] > 1.5 else (0.5, high)

    monkeypatch.setattr(dissipativity, "dissipativity_margin", margin)
    ok = case3(reference={"type": "constant", "values": [1.0, 0, 0, 0, 0, 0]})
    scenarios.scenario_from_dict(ok)  # passes: the margin is positive on this reference's range
    assert np.allclose(calls[-1], [[1, 1], [0, 0], [0, 0], [0, 0], [0, 0], [0, 0]])
    msg = error_of(case3(reference={"type": "constant", "values": [2.0, 0, 0, 0, 0, 0.1]}))
    assert msg.startswith("s.toml: key 'controller.k_D': Theorem 1 needs Upsilon^T D(nu) Upsilon + k_D > 0")
    assert "-0.25" in msg and "|u| = 2" in msg and "|r| = 0.1" in msg
    # other laws are not checked
    n = len(calls)
    scenarios.scenario_from_dict({**CASE3, "controller": {"type": "pid", "K_P": 1, "K_I": 1},
                                  "reference": {"type": "constant", "values": [2.0, 0, 0, 0, 0, 0]}})
    assert len(calls) == n


# --------------------------------------------------------------------------- built-in scenarios
NEW_BUILTINS = ("bluerov2_current", "case3_vertical", "hovercraft")


@pytest.mark.parametrize("name", NEW_BUILTINS)
def test_builtin_scenario_loads(name):
    assert name in qv.builtin_scenarios(), f"the built-in scenario {name} is missing"
    sc = qv.load_scenario(name)
    assert sc.name == name and sc.source.endswith(f"{name}.toml")
    if name == "bluerov2_current":
        assert sc.plant.dof == 6 and sc.options["integrator"] == "discrete"
        assert sc.options["actuators"].allocation and sc.control_period == pytest.approx(0.1)
        assert np.linalg.norm(sc.options["environment"].velocity) == pytest.approx(0.3)
    elif name == "hovercraft":
        assert sc.plant.dof == 3 and len(sc.plant.thrusters) == 3 and sc.options["actuators"].method == "qp"
    else:
        assert sc.plant.dof == 3 and tuple(sc.plant.labels) == ("u", "w", "q")
        assert np.allclose(sc.controller.k_D, 10) and np.allclose(sc.controller.Lambda, 1.5)


def test_case3_vertical_dives_and_tracks():
    """The kernel's vertical plane: (43)-(45) restricted track the diving profile; the vehicle pitches
    nose down (theta < 0, z down) and descends while the profile says so."""
    sc = qv.load_scenario("case3_vertical")
    r = sc.simulate(dt=0.01, t_final=30.0)
    e = r.nu_d - r.nu
    assert np.abs(e[r.t >= 5.0]).max() < 0.01  # m/s, rad/s: the nominal model, as Case 3
    i = np.searchsorted(r.t, 30.0)
    x, z, theta = r.eta[min(i, len(r.t) - 1)]
    assert theta == pytest.approx(-0.3, abs=0.01) and z > 3.0 and x > 15.0  # the glide: 0.3 rad nose down


def test_bluerov2_current_end_to_end():
    """10 Hz GVC with QP allocation, DVL-like noise, heading into a 0.3 m/s current: it converges, the
    thrusts stay within the T200 limits, the vehicle stays near level, and the current is felt."""
    sc = qv.load_scenario("bluerov2_current")
    r = sc.simulate()
    e = np.abs(r.nu_d - r.nu)[r.t >= 50.0]
    assert e[:, :3].max() < 0.05 and e[:, 3:].max() < 0.3  # m/s, rad/s over the last 10 s
    assert np.abs(r.eta[:, 3:5]).max() < 0.3  # rad: roll and pitch held (smaller angular gains roll it over)
    f_min = np.array([t.f_min for t in sc.plant.thrusters])
    f_max = np.array([t.f_max for t in sc.plant.thrusters])
    assert r.thrust.shape == (len(r.t), 8) and np.all(r.thrust >= f_min - 1e-9) and np.all(r.thrust <= f_max + 1e-9)
    still = scenarios.scenario_from_dict({k: v for k, v in _builtin_data("bluerov2_current").items()
                                          if k != "environment"}, source=sc.source).simulate()
    assert np.abs(r.thrust).max() > 1.5 * np.abs(still.thrust).max()  # pushing into the current
    assert np.array_equal(sc.simulate().nu, r.nu)  # the noise from its seed: the same run again


def test_hovercraft_sways_with_push_only_fans():
    """The paper's fully actuated hovercraft: surge, sway and yaw tracked, the fans only push (f >= 0)."""
    assert "hovercraft" in qv.builtin_scenarios(), "the hovercraft scenario is missing"
    sc = qv.load_scenario("hovercraft")
    r = sc.simulate(t_final=20.0)
    assert np.abs(r.nu_d - r.nu)[r.t >= 10.0].max() < 1e-3
    assert np.abs(r.nu[:, 1]).max() > 0.09  # it sways, which the two aft fans alone cannot do
    assert r.thrust[:, :2].min() >= 0.0 and r.thrust[:, :2].max() <= 4.5 + 1e-9


def _builtin_data(name: str) -> dict:
    import tomllib

    return tomllib.loads((ROOT / "src" / "quasivel" / "data" / "scenarios" / f"{name}.toml").read_text())


# --------------------------------------------------------------------------- docs/scenarios.md
PAGE = (ROOT / "docs" / "scenarios.md").read_text()


def _section(title: str) -> str:
    parts = re.split(r"^## (.+)$", PAGE, flags=re.M)
    return dict(zip((p.strip() for p in parts[1::2]), parts[2::2]))[title]


def _rows(text: str) -> dict:
    out = {}
    for line in text.splitlines():
        m = re.match(r"\|([^|]*)\|(.*)$", line)
        if m:
            for name in re.findall(r"`([^`]+)`", m.group(1)):
                out[name] = m.group(2)
    return out


@pytest.mark.parametrize("key", sorted(scenario_tables.TABLES))
def test_docs_list_every_key_of_the_new_tables_with_its_default(key):
    rows = _rows(_section(f"[{key}]"))
    models = [scenario_tables.TABLES[key]] + ([scenario_tables._GaussMarkovFile] if key == "environment" else [])
    for model in models:
        for name, info in model.model_fields.items():
            assert name in rows, f"[{key}] {name} not listed"
            d = info.default
            if isinstance(d, bool):
                assert f"`{str(d).lower()}`" in rows[name].split("|")[0]
            elif isinstance(d, str):
                assert f'`"{d}"`' in rows[name].split("|")[0]
            elif isinstance(d, (int, float)):
                assert f"`{d:g}`" in rows[name].split("|")[0], (key, name)
    assert "```toml" in _section(f"[{key}]") or key == "simulation"


def test_docs_list_the_new_controller_and_top_level_keys():
    assert {"integrator", "current_feedforward"} <= set(_rows(_section("[controller]")))
    assert {"plane", *scenario_tables.TABLES} <= set(_rows(_section("Top-level keys")))


# --------------------------------------------------------------------------- [uncertainty] of the conditions
@dataclasses.dataclass(frozen=True, eq=False)
class _Current:  # stand-ins with the fields of model.environment.Current / model.sensors.Sensors that a SPEC varies
    velocity: np.ndarray
    seed: int = 0


@dataclasses.dataclass(frozen=True, eq=False)
class _Sensors:
    noise_eta: np.ndarray
    noise_nu: np.ndarray
    seed: int = 0


class _Scenario:
    name = "s"

    def __init__(self, **options):
        self.options = options


def test_spec_condition_keys_read_back():
    s = parse_spec("mass=0.2,current_speed=0..2,noise_nu=0.5:normal")
    assert s.conditions and list(s.ranges) == ["mass"]
    assert parse_spec(s.canonical()) == s and spec_from_mapping(s.table()) == s
    assert "current_speed x0..2" in s.describe()
    assert s.vertices() == [{"mass": 0.8}, {"mass": 1.2}]  # conditions are not part of the plant's box
    with pytest.raises(ConfigError, match="factors must be in"):
        parse_spec("current_speed=-1..2")


def test_sample_conditions_scale_and_reseed_the_scenarios_objects():
    sc = _Scenario(environment=_Current(np.array([0.3, 0.0, 0.0])),
                   sensors=_Sensors(np.full(6, 0.01), np.full(6, 0.02)))
    spec = parse_spec("current_speed=0.5..1.5,noise_nu=0.5")
    env, sens, params = spec.sample_conditions(sc, np.random.default_rng([4, 7]))
    assert set(params) == {"current_speed", "noise_nu"}
    assert 0.5 <= params["current_speed"] <= 1.5 and np.allclose(env.velocity, [0.3 * params["current_speed"], 0, 0])
    assert np.allclose(sens.noise_nu, 0.02 * params["noise_nu"]) and np.allclose(sens.noise_eta, 0.01)
    assert sens.seed != 0 and env.seed != 0
    again = spec.sample_conditions(sc, np.random.default_rng([4, 7]))
    assert again[2] == params and again[1].seed == sens.seed  # reproducible from (seed, sample)
    other = spec.sample_conditions(sc, np.random.default_rng([4, 8]))
    assert other[2] != params
    # the plant's draws do not depend on the condition keys (their streams come after PARAMETERS')
    v = qv.load_vehicle("underwater_250")
    a = parse_spec("mass=0.2").sample(v, np.random.default_rng([4, 7]))[1]
    b = parse_spec("mass=0.2,noise_nu=0.5").sample(v, np.random.default_rng([4, 7]))[1]
    assert a == b and len(PARAMETERS) == 8


def test_condition_keys_need_their_table():
    spec = parse_spec("noise_eta=0.5")
    with pytest.raises(ConfigError) as err:
        spec.check_conditions(_Scenario(environment=None))
    assert str(err.value) == "key 'noise_eta': scenario 's' has no [sensors] table to vary"
    with pytest.raises(ConfigError, match="no \\[environment\\] table"):
        parse_spec("current_speed=0.2").sample_conditions(_Scenario(), np.random.default_rng(0))


def test_sweep_refuses_a_condition_the_scenario_lacks(tmp_path):
    from quasivel.studies.sweep import run_sweep

    with pytest.raises(ConfigError) as err:
        run_sweep("case3", 2, 0, "current_speed=0.5", tmp_path / "s.sqlite", progress=False)
    assert "key 'current_speed': scenario 'case3' has no [environment] table to vary" in str(err.value)
    assert not (tmp_path / "s.sqlite").exists()


def test_dissipativity_is_checked_on_the_reference_range_only(tmp_path):
    """A cross term D[v, r] += 20 |v| makes sym(D) indefinite from |v| ~ 0.1 m/s: refused only when nu_d goes there."""
    (tmp_path / "boat.toml").write_text(
        'name = "boat"\ndof = 3\nmass = 10.0\ninertia = 1.0\nadded_mass = [0.0, 0.0, 0.0]\n'
        'linear_damping = [1.0, 1.0, 1.0]\n'
        '[[damping_terms]]\nrow = "v"\ncolumn = "r"\nby = "v"\npower = 1\nvalue = 20.0\n')
    base = {"vehicle": "boat.toml", "t_final": 10.0, "dt": 0.01, "controller": {"k_D": 1, "k_I": 1, "Lambda": 1}}
    src = str(tmp_path / "s.toml")
    with pytest.warns(UserWarning, match="not dissipative"):  # the vehicle loads, with a warning naming the region
        scenarios.scenario_from_dict({**base, "reference": {"type": "constant", "values": [0.5, 0.01, 0.0]}},
                                     source=src)
    with pytest.raises(ConfigError) as err, pytest.warns(UserWarning):
        scenarios.scenario_from_dict({**base, "reference": {"type": "constant", "values": [0.5, 0.5, 0.0]}},
                                     source=src)
    msg = str(err.value)
    assert msg.startswith(f"{src}: key 'controller.k_D': Theorem 1 needs") and "|v| = 0.5" in msg
    value = float(re.search(r"smallest eigenvalue is (\S+) at", msg).group(1))
    assert value < 0



def test_sweep_gives_each_run_its_current_and_sensors(monkeypatch):
    """_run_chunk passes one Current and one Sensors per run (sample-major, each controller), drawn from
    (seed, sample) alone, and stores the condition draws with the plant's in the row's params."""
    import json

    from quasivel.studies import sweep
    from quasivel.studies.sweep_store import AXIS_METRICS, SCALAR_METRICS

    sc = scenarios.scenario_from_dict(case3(environment={"current": [0.5, 0.0, 0.0]},
                                            sensors={"noise_nu": 0.01, "seed": 3}), source="s.toml")
    spec = parse_spec("mass=0.1,current_speed=0..2,noise_nu=0.5")
    laws = (sc.controller, sc.controller_for("slotine_li"))
    ctx = sweep._Context(sc, spec, 5, ("gvc", "slotine_li"), laws, 0.01, 1.0)
    calls = []

    def fake_batch(scenario, plants, controllers, dt, t_final, **kw):
        calls.append(dict(kw, plants=plants, controllers=controllers))
        B = len(plants)
        return type("R", (), {"status": np.array(["ok"] * B), "steps": np.full(B, 100), "quantity": None,
                              "metadata": {"engine": "scalar"},
                              "metrics": {**{m: np.zeros(B) for m in SCALAR_METRICS},
                                          **{m: np.zeros((B, 6)) for m in AXIS_METRICS}}})()

    monkeypatch.setattr(sweep, "simulate_batch", fake_batch)
    rows = sweep._run_chunk(ctx, [3, 4])
    assert len(calls) == 2  # one batch per controller, each with one run per sample
    assert [c["controllers"] for c in calls] == [[laws[0]] * 2, [laws[1]] * 2]
    envs, sens = calls[0]["environments"], calls[0]["sensors"]
    assert len(envs) == len(sens) == len(calls[0]["plants"]) == 2
    assert calls[1]["environments"] == envs and calls[1]["sensors"] == sens  # the same draws for every controller
    params = [json.loads(r[6]) for r in rows]  # rows: sample-major, each controller
    assert params[0] == params[1] and params[2] == params[3]
    for b, p in zip((0, 0, 1, 1), params):
        assert np.allclose(envs[b].velocity, [0.5 * p["current_speed"], 0, 0])
        assert np.allclose(sens[b].noise_nu, 0.01 * p["noise_nu"]) and "mass" in p
    assert params[0] != params[2]
    assert all(r[7] == "scalar" for r in rows)  # the engine that ran each row
    again = sweep._conditions(ctx, 4)  # the same draws from (seed, sample), in any order or chunk
    assert np.allclose(again[0].velocity, envs[1].velocity) and again[1].seed == sens[1].seed
    calls.clear()
    sweep._run_chunk(sweep._Context(sc, parse_spec("mass=0.1"), 5, ("gvc",), laws[:1], 0.01, 1.0), [0])
    assert "environments" not in calls[0] and "sensors" not in calls[0]  # nothing varied: the scenario's own


def test_cybership2_published_is_refused_only_where_its_damping_fails():
    """CyberShip II as published (Skjetne et al. 2004): sym(D) is indefinite (Y_r = -7.25), so k_D must
    make up for it; k_D = 3 does on a slow reference and not on a fast one."""
    base = {"vehicle": "cybership2_published", "t_final": 20.0, "dt": 0.01,
            "controller": {"k_D": 3.0, "k_I": 1.0, "Lambda": 1.0}}
    slow = {"type": "constant", "values": [0.2, 0.05, 0.1]}
    fast = {"type": "sinusoids", "offset": [1.0, 0.0, 0.0], "terms": [[0, 1.0, 0.3, 0.0], [2, 1.0, 0.5, 0.0]]}
    with pytest.warns(UserWarning, match="not dissipative"):
        scenarios.scenario_from_dict({**base, "reference": slow}, source="s.toml")
    with pytest.raises(ConfigError) as err, pytest.warns(UserWarning):
        scenarios.scenario_from_dict({**base, "reference": fast}, source="s.toml")
    msg = str(err.value)
    assert msg.startswith("s.toml: key 'controller.k_D': Theorem 1 needs") and "|r| = 1" in msg
