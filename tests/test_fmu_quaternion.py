"""The FMUs with quaternion attitude (``[simulation] attitude = "quaternion"``) against ``quasivel run``.

The plant's state holds a unit quaternion (the kernel's Q6: ``x = [p, q, nu]``, normalised after
each RK4 step); its outputs ``eta_*`` are the Euler angles ``quasivel run`` logs (``Result.eta``,
computed from R(q)). On ``bluerov2_current`` (eight thrusters, QP allocation, the 0.3 m/s current,
DVL-like noise, whose angle offsets compose with the attitude as a rotation) over 10 s, and from
an initial pitch of 90 deg, which Euler angles cannot start from; every quantity relative to its
scale, tolerance 1e-9. The oracle is ``qv.simulate``; the FMUs share no code with it.
"""

from __future__ import annotations

import dataclasses
import math
import shutil
import subprocess
import zipfile

import numpy as np
import pytest

import quasivel as qv
from helpers import builtin_dict
from quasivel.codegen.fmu import build_fmu
from quasivel.sim.scenarios import scenario_from_dict

from fmpy import simulate_fmu  # noqa: E402

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None,
                                reason="gcc not found on PATH: the FMUs are compiled here (apt-get install gcc)")

PARTS = ("plant", "controller", "closed-loop")
T_FINAL = 10.0
TOL = 1e-9


def _rov(attitude="quaternion"):
    d = builtin_dict("scenarios", "bluerov2_current")
    d.update(name="rov_q", t_final=T_FINAL)
    d["simulation"] = {"attitude": attitude}
    return scenario_from_dict(d, name="rov_q")


@pytest.fixture(scope="module")
def rov():
    return _rov()


@pytest.fixture(scope="module")
def fmus(rov, tmp_path_factory):
    d = tmp_path_factory.mktemp("fmu_quaternion")
    return {part: build_fmu(rov, part, d / f"{part}.fmu") for part in PARTS}


@pytest.fixture(scope="module")
def run(rov):
    return rov.simulate(t_final=T_FINAL, log_every=round(rov.control_period / rov.options["dt"]))


def _rel(a, b) -> float:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    assert a.shape == b.shape, (a.shape, b.shape)
    return float(np.max(np.abs(a - b)) / max(1.0, float(np.max(np.abs(b)))))


def test_the_scenario_has_quaternion_attitude_and_the_plant_a_quaternion_state(rov, fmus, tmp_path):
    from quasivel.features import active

    assert {"quaternion", "current", "thrusters", "sensor_noise"} <= set(active(rov))
    with zipfile.ZipFile(fmus["plant"].path) as zf:
        header = zf.read("sources/qv_plant.h").decode()
    assert "#define QVP_QUATERNION 1" in header and "#define QVP_NE 7" in header


def test_closed_loop_fmu_is_quasivel_run(fmus, rov, run):
    n, k = 6, len(rov.plant.thrusters)
    names = [f"{b}_{i + 1}" for b in ("eta", "nu", "tau") for i in range(n)] + [f"f_{j + 1}" for j in range(k)]
    out = simulate_fmu(str(fmus["closed-loop"].path), stop_time=T_FINAL, output_interval=rov.control_period,
                       output=names)
    cols = lambda b, m: np.column_stack([out[f"{b}_{i + 1}"] for i in range(m)])  # noqa: E731
    diffs = {"eta": _rel(cols("eta", n), run.eta), "nu": _rel(cols("nu", n), run.nu),
             "tau": _rel(cols("tau", n), run.tau_cmd), "f": _rel(cols("f", k), run.thrust_cmd)}
    print(f"quaternion closed-loop FMU against quasivel run over {T_FINAL:g} s, relative to the scale: "
          + ", ".join(f"{b} {v:.1e}" for b, v in diffs.items()))
    assert max(diffs.values()) <= TOL, diffs


def test_plant_and_controller_fmus_cosimulated_are_quasivel_run(fmus, rov, run, tmp_path):
    from test_fmu_features import cosimulate

    got = cosimulate(fmus["plant"], fmus["controller"], rov, tmp_path, T_FINAL)
    diffs = {"eta": _rel(got["eta"], run.eta), "nu": _rel(got["nu"], run.nu), "tau": _rel(got["tau"], run.tau_cmd),
             "f": _rel(got["f"], run.thrust_cmd)}
    print(f"quaternion plant + controller FMUs against quasivel run over {T_FINAL:g} s, relative to the scale: "
          + ", ".join(f"{b} {v:.1e}" for b, v in diffs.items()))
    assert max(diffs.values()) <= TOL, diffs


def test_the_comparison_can_fail(fmus, rov, tmp_path):
    """The same scenario with Euler angles is the same loop but for rounding; the quaternion state's
    normalisation and R(q) are what the run does: the Euler plant FMU, run from a 1.2 rad pitch, is not."""
    sc = dataclasses.replace(rov, options={**rov.options, "t_final": 2.0,
                                            "eta0": np.array([0.0, 0.0, 0.0, 0.3, 1.2, 0.5])})
    r = sc.simulate(t_final=2.0, log_every=round(sc.control_period / sc.options["dt"]))
    names = [f"nu_{i + 1}" for i in range(6)]
    same = simulate_fmu(str(build_fmu(sc, "closed-loop", tmp_path / "q.fmu").path), stop_time=2.0,
                        output_interval=sc.control_period, output=names)
    assert _rel(np.column_stack([same[v] for v in names]), r.nu) <= TOL
    euler = dataclasses.replace(sc, options={**sc.options, "attitude": "euler", "sensors": None})
    other = simulate_fmu(str(build_fmu(euler, "closed-loop", tmp_path / "e.fmu").path), stop_time=2.0,
                         output_interval=sc.control_period, output=names)
    assert _rel(np.column_stack([other[v] for v in names]), r.nu) > 1e-4


def test_an_initial_pitch_of_90_deg(tmp_path):
    """Where Euler angles stop (the FMU with Euler angles refuses it), the quaternion FMU runs as quasivel run does."""
    d = builtin_dict("scenarios", "bluerov2_current")
    d.pop("sensors")
    d.update(name="rov_q90", t_final=2.0)
    d["simulation"] = {"attitude": "quaternion"}
    sc = scenario_from_dict(d, name="rov_q90")
    sc = dataclasses.replace(sc, options={**sc.options, "eta0": np.array([0.0, 0.0, 0.0, 0.0, math.pi / 2, 0.0])})
    r = sc.simulate(t_final=2.0, log_every=round(sc.control_period / sc.options["dt"]))
    assert len(r.t) == round(2.0 / sc.control_period) + 1  # the run went through
    names = [f"nu_{i + 1}" for i in range(6)]
    out = simulate_fmu(str(build_fmu(sc, "closed-loop", tmp_path / "q90.fmu").path), stop_time=2.0,
                       output_interval=sc.control_period, output=names)
    diff = _rel(np.column_stack([out[v] for v in names]), r.nu)
    print(f"quaternion closed-loop FMU from theta = 90 deg against quasivel run over 2 s: nu {diff:.1e}")
    assert diff <= TOL


def test_sources_compile_pedantic(fmus, tmp_path):
    for part, fmu in fmus.items():
        d = tmp_path / part
        with zipfile.ZipFile(fmu.path) as zf:
            zf.extractall(d)
        srcs = sorted(str(p) for p in (d / "sources").glob("*.c"))
        res = subprocess.run(["gcc", "-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror", "-O2", "-shared",
                              "-fPIC", "-fvisibility=hidden", *srcs, "-o", str(d / "x.so"), "-lm"],
                             capture_output=True, text=True)
        assert res.returncode == 0, f"{part}: {res.stderr}"
