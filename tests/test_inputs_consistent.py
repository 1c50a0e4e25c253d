"""Hostile inputs of issue 18 ("Complete and consistent"): each a one-line error, or working as stated."""

import subprocess
import sys
import tomllib
import warnings

import numpy as np
import pytest

import quasivel as qv
from quasivel.errors import ConfigError
from quasivel.model.thrusters import axis_capacity
from quasivel.model.vehicle_file import vehicle_from_dict

DATA = qv.__path__[0] + "/data"


def _qv(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "quasivel", *map(str, args)], capture_output=True, text=True,
                          timeout=timeout)


def _one_line(p, *texts):
    assert p.returncode != 0, p.stdout
    assert "Traceback" not in p.stderr, p.stderr
    assert len(p.stderr.strip().splitlines()) == 1, p.stderr
    assert p.stderr.startswith("quasivel: error: "), p.stderr
    for t in texts:
        assert t in p.stderr, p.stderr


def _bluerov2():
    with open(f"{DATA}/vehicles/bluerov2_heavy.toml", "rb") as f:
        return tomllib.load(f)


def test_thrusters_that_cannot_give_tau_max_name_the_axis():
    d = _bluerov2()
    for t in d["thrusters"][:4]:  # the horizontal thrusters 1e-7 m from the centre: rank 6, no yaw moment to speak of
        t["position"] = [1e-7 * np.sign(t["position"][0]), 1e-7 * np.sign(t["position"][1]), t["position"][2]]
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        with pytest.raises(ConfigError, match=r"'thrusters': axis N: the thrusters give at most .* but tau_max\[5\] = 34.6225 N m"):
            vehicle_from_dict(d, source="x.toml")
    assert any("nearly singular" in str(x.message) for x in w)


def test_the_shipped_layout_delivers_its_tau_max():
    v = qv.load_vehicle("bluerov2_heavy")
    cap = axis_capacity(v.thruster_matrix, [t.f_min for t in v.thrusters], [t.f_max for t in v.thrusters])
    np.testing.assert_allclose(cap, v.tau_max, rtol=1e-5)
    assert np.linalg.cond(v.thruster_matrix) < 10


def test_deeply_nested_arrays_are_a_config_error(tmp_path):
    deep = "[" * 800 + "1.0" + "]" * 800
    vehicle = tmp_path / "v.toml"
    vehicle.write_text(f"name = 'x'\ndof = 6\nmass = {deep}\n")
    _one_line(_qv("show", vehicle), "nested more than 16 deep")
    with pytest.raises(ConfigError, match="nested more than 16 deep"):
        vehicle_from_dict({"name": "x", "dof": 6, "mass": [[[[[[[[[[[[[[[[[[1.0]]]]]]]]]]]]]]]]]]})


def test_duplicate_formats_are_refused(tmp_path):
    _one_line(_qv("run", "case1", "--out", tmp_path / "o", "--format", "csv,csv", "--t-final", "1"),
              "'csv' is given more than once")


def test_a_sensor_delay_longer_than_the_run_is_refused(tmp_path):
    sc = tmp_path / "s.toml"
    sc.write_text('vehicle = "bluerov2_heavy"\nt_final = 2.0\ndt = 0.01\n[controller]\ntype = "gvc"\n'
                  'k_D = [20, 20, 30, 2.7, 2.1, 3.5]\nk_I = [20, 20, 30, 1.8, 3.3, 2.5]\n'
                  'Lambda = [1.0, 1.0, 1.0, 2.0, 2.0, 2.0]\n[sensors]\ndelay = 5.0\n')
    _one_line(_qv("run", sc, "--out", tmp_path / "o"), "sensors.delay", "not shorter than the run")


def test_quaternion_attitude_starts_at_pitch_90_deg(tmp_path):
    sc = tmp_path / "q.toml"
    sc.write_text('vehicle = "underwater_250"\nt_final = 1.0\ndt = 0.01\neta0 = [0, 0, 0, 0, 1.5707963267948966, 0]\n'
                  '[controller]\ntype = "gvc"\nk_D = [100, 100, 100, 100, 100, 100]\n'
                  'k_I = [10, 10, 10, 10, 10, 10]\nLambda = [1, 1, 1, 1, 1, 1]\n[simulation]\nattitude = "quaternion"\n')
    r = qv.load_scenario(sc).simulate()
    assert abs(r.eta[0, 4] - np.pi / 2) < 1e-12 and np.all(np.isfinite(r.nu))
    euler = sc.read_text().replace('[simulation]\nattitude = "quaternion"\n', "")
    (tmp_path / "e.toml").write_text(euler)
    with pytest.raises(ConfigError, match="Euler-angle singularity"):
        qv.load_scenario(tmp_path / "e.toml")


def test_out_below_a_file_names_the_file(tmp_path):
    afile = tmp_path / "afile"
    afile.write_text("x")
    _one_line(_qv("fmu", "case3", "--part", "controller", "--out", afile / "x.fmu"), str(afile), "is a file")


def test_usage_errors_are_one_line_in_the_same_style(tmp_path):
    _one_line(_qv("run", "case3", "--out", tmp_path / "o", "--dt", "abc"), "Invalid value for '--dt'", "--help")
    _one_line(_qv("run", "case3", "--nonsense"), "No such option", "--help")
    assert _qv("run", "--help").returncode == 0


def test_the_run_summary_line_has_units_axes_and_its_window(tmp_path):
    p = _qv("run", "case3", "--out", tmp_path / "o", "--t-final", "3", "--no-plots")
    assert p.returncode == 0, p.stderr
    assert "worst RMS velocity error over the whole 3 s run: " in p.stdout and " m/s, " in p.stdout
    assert " rad/s;" in p.stdout and "last 10 s" not in p.stdout


def test_a_sensor_bias_beyond_any_sensor_is_refused():
    from quasivel.model.sensors import Sensors

    with pytest.raises(ConfigError, match=r"key 'bias_eta': 1e\+12 m is beyond any sensor's error"):
        Sensors(noise_eta=[0.0] * 6, noise_nu=[0.0] * 6, bias_eta=[1e12, 0, 0, 0, 0, 0])
    with pytest.raises(ConfigError, match="key 'noise_nu'.* rad/s"):
        Sensors(noise_eta=[0.0] * 3, noise_nu=[0.0, 0.0, 50.0])
    Sensors(noise_eta=[0.01] * 6, noise_nu=[0.01] * 6, bias_eta=[100.0, 0, 0, 0, 0, 3.0])  # large but possible


@pytest.mark.parametrize("path", ["scenario", "realtime", "codegen"])
def test_a_gain_of_1e300_is_refused_on_every_path(tmp_path, path):
    text = (f"{DATA}/scenarios/case3.toml")
    src = open(text).read()
    import re

    bad = re.sub(r"Lambda = \[[^\]]*\]", "Lambda = [1e300, 1.0, 1.0, 1.0, 1.0, 1.0]", src, count=1)
    assert bad != src
    sc = tmp_path / "big.toml"
    sc.write_text(bad)
    if path == "scenario":
        _one_line(_qv("run", sc, "--out", tmp_path / "o"), "Lambda[0] = 1e+300 is larger than any physical gain")
    elif path == "codegen":
        _one_line(_qv("codegen", sc, "--out", tmp_path / "c"), "Lambda[0] = 1e+300")
    else:
        base = qv.load_scenario("case3").controller
        with pytest.raises(qv.GainError, match="larger than any physical gain"):
            qv.RealTimeLaw(type(base)(base.model, base.k_D, base.k_I, [1e300] * 6), period=0.01)


@pytest.mark.parametrize("module", ["quasivel.model.vehicle_file", "quasivel.model.vehicle", "quasivel.model.thrusters"])
def test_each_model_module_imports_first(module):
    """No half-built module: vehicle.py re-exports vehicle_file's readers lazily (they import each other)."""
    p = subprocess.run([sys.executable, "-c", f"import {module}; from quasivel.model.vehicle_file import load_vehicle; "
                        "load_vehicle('bluerov2_heavy')"], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
