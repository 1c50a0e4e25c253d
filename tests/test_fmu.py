"""``quasivel fmu``: FMI 2.0 co-simulation units built from generated C, loaded and run with FMPy.

The oracles share no code with the FMUs: the package's NumPy model (``J(eta) nu`` and
``Vehicle.acceleration``) stepped by an RK4 written here, the controller's NumPy
``__call__`` (the literal law) with the discrete integrator ``z_{k+1} = z_k + h (nu_d - nu)``
written here, the reference's NumPy form, and ``qv.simulate``'s logged trajectory.
"""

from __future__ import annotations

import ctypes
import dataclasses
import inspect
import shutil
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import quasivel as qv
from quasivel.cli import main
from quasivel.codegen.fmu import build_fmu, fmu_variables
from quasivel.model.kinematics import J
from quasivel.sim.references import VelocityReference
from quasivel.sim.scenarios import scenario_from_dict
from quasivel.sim.simulate import simulate_closed_loop

import fmpy  # noqa: E402  (the test extra installs it: a missing FMPy fails, it does not skip)
from fmpy import read_model_description, simulate_fmu  # noqa: E402
from fmpy.fmi1 import FMICallException  # noqa: E402
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,  # noqa: E402
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
from fmpy.validation import validate_fmu  # noqa: E402

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None,
                                reason="gcc not found on PATH: the FMUs are compiled here (apt-get install gcc)")

PARTS = ("plant", "controller", "closed-loop")
T_FINAL = 10.0
NU_TOL = 1e-8


def _three_dof() -> qv.Scenario:
    """Cybership II, saturated, control period 10 dt, a non-zero initial state; nu_d an offset + sinusoids + a table."""
    sc = scenario_from_dict({
        "name": "cs2_fmu", "vehicle": "cybership2", "dt": 0.001, "control_period": 0.01, "t_final": T_FINAL,
        "eta0": [0.5, -0.2, 0.3], "nu0": [0.1, 0.0, -0.05],
        "controller": {"type": "gvc", "k_D": [5.0] * 3, "k_I": [5.0] * 3, "Lambda": [1.5] * 3,
                       "tau_max": [4.0, 4.0, 1.0]},
    }, name="cs2_fmu")
    ref = VelocityReference(offset=[0.2, 0.0, 0.0], terms=[[0, 0.1, 0.5, 0.0], [2, 0.05, 0.8, 1.0]],
                            times=[0.0, 2.0, 4.0, 7.5], values=[[0, 0, 0], [0.3, 0.15, 0], [0.3, -0.15, 0.04],
                                                              [0, 0, 0]], name="mixed")
    return dataclasses.replace(sc, reference=ref)


@pytest.fixture(scope="module")
def scenarios():
    return {"case3": qv.load_scenario("case3"), "cs2": _three_dof()}


@pytest.fixture(scope="module")
def fmus(scenarios, tmp_path_factory):
    d = tmp_path_factory.mktemp("fmu")
    return {(s, part): build_fmu(sc, part, d / f"{s}_{part}.fmu") for s, sc in scenarios.items() for part in PARTS}


class Slave:
    """An FMU instantiated with FMPy's FMU2Slave, its log captured, variables by name."""

    def __init__(self, fmu, tmp: Path, name="fmu"):
        md = read_model_description(str(fmu.path))
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.unzipped = fmpy.extract(str(fmu.path), unzipdir=str(tmp / name))
        self.log: list[str] = []
        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(lambda env, inst, status, cat, msg: self.log.append(msg.decode()))
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(fmpy.free)
        self._cb = cb  # kept alive as long as the instance
        self.s = FMU2Slave(guid=md.guid, unzipDirectory=self.unzipped,
                           modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        self.s.instantiate(callbacks=cb)

    def start(self, **params):
        self.s.setupExperiment(startTime=0.0)
        self.s.enterInitializationMode()
        for k, v in params.items():
            self.set(k, v)
        self.s.exitInitializationMode()
        return self

    def names(self, block, n):
        return [self.vr[f"{block}_{i + 1}"] for i in range(n)]

    def get(self, block, n):
        return np.array(self.s.getReal(self.names(block, n)))

    def set(self, block, values):
        self.s.setReal(self.names(block, len(values)), [float(v) for v in values])

    def close(self):
        self.s.terminate()
        self.s.freeInstance()


def _cosimulate(sc, fmus, key, tmp, **gains):
    """Plant FMU + controller FMU, connected here: a Gauss-Seidel master at h = the control period.

    ``gains``: the controller FMU's gain parameters to set, by block (``k_I=[...]``).
    """
    n, h = sc.plant.dof, sc.control_period
    plant = Slave(fmus[(key, "plant")], tmp, "plant").start()
    ctrl = Slave(fmus[(key, "controller")], tmp, "ctrl").start(**gains)
    steps = round(T_FINAL / h)
    nu, tau = np.empty((steps + 1, n)), np.empty((steps + 1, n))
    for k in range(steps + 1):
        t = k * h
        eta, nu[k] = plant.get("eta", n), plant.get("nu", n)
        nu_d, nu_d_dot = sc.reference.evaluate(t)
        for block, v in (("eta", eta), ("nu", nu[k]), ("nu_d", nu_d), ("nu_d_dot", nu_d_dot)):
            ctrl.set(block, v)
        tau[k] = ctrl.get("tau", n)  # the law at the inputs of t_k and z_k (direct feedthrough)
        if k == steps:
            break
        plant.set("tau", tau[k])
        ctrl.s.doStep(currentCommunicationPoint=t, communicationStepSize=h)  # z_{k+1}
        plant.s.doStep(currentCommunicationPoint=t, communicationStepSize=h)  # h / dt RK4 steps, tau held
    plant.close()
    ctrl.close()
    return nu, tau


def _rk4(x, tau, dt, plant):
    """The classical RK4 step of [eta, nu] written here, on the NumPy model: J(eta) nu (2) and nu_dot (1)."""
    n = tau.size

    def f(y):
        return np.concatenate([J(y[:n]) @ y[n:], plant.acceleration(y[:n], y[n:], tau)])

    k1 = f(x)
    k2 = f(x + 0.5 * dt * k1)
    k3 = f(x + 0.5 * dt * k2)
    k4 = f(x + dt * k3)
    return x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)


def _python_loop(sc):
    """The closed loop with the NumPy law and the discrete integrator: the vehicle's control loop."""
    n, h, dt = sc.plant.dof, sc.control_period, sc.options["dt"]
    hold = round(h / dt)
    x = np.zeros(2 * n)
    for k, key in enumerate(("eta0", "nu0")):
        if sc.options.get(key) is not None:
            x[k * n:(k + 1) * n] = sc.options[key]
    z = np.zeros(n)
    steps = round(T_FINAL / h)
    nu, tau = np.empty((steps + 1, n)), np.empty((steps + 1, n))
    for k in range(steps + 1):
        nu_d, nu_d_dot = sc.reference.evaluate_numpy(k * h)
        nu[k] = x[n:]
        tau[k] = sc.controller(x[:n], x[n:], z, nu_d, nu_d_dot).tau
        if k == steps:
            break
        z = z + h * (nu_d - x[n:])
        for _ in range(hold):
            x = _rk4(x, tau[k], dt, sc.plant)
    return nu, tau


@pytest.mark.parametrize("key", ["case3", "cs2"])
@pytest.mark.parametrize("part", PARTS)
def test_each_part_validates_and_simulates(fmus, scenarios, key, part):
    fmu = fmus[(key, part)]
    assert validate_fmu(str(fmu.path)) == []
    md = read_model_description(str(fmu.path))
    assert md.fmiVersion == "2.0" and md.coSimulation.modelIdentifier == fmu.model_identifier == md.modelName
    names = [v.name for v in md.modelVariables]
    assert names == [v.name for v in fmu.variables]
    n = scenarios[key].plant.dof
    expect = {"plant": {"inputs": ["tau"], "outputs": ["eta", "nu"]},
              "controller": {"inputs": ["eta", "nu", "nu_d", "nu_d_dot"], "outputs": ["tau"]},
              "closed-loop": {"inputs": [], "outputs": ["eta", "nu", "nu_d", "tau"]}}[part]
    for causality in ("input", "output"):
        got = [v.name for v in md.modelVariables if v.causality == causality]
        assert got == [f"{b}_{i + 1}" for b in expect[causality + "s"] for i in range(n)]
    with zipfile.ZipFile(fmu.path) as zf:
        assert f"binaries/linux64/{fmu.model_identifier}.so" in zf.namelist()
        assert "sources/qv_fmu.c" in zf.namelist()
    h = fmu.step
    res = simulate_fmu(str(fmu.path), stop_time=50 * h, output_interval=h)
    outs = [f"{b}_{i + 1}" for b in expect["outputs"] for i in range(n)]
    assert res["time"][-1] == pytest.approx(50 * h)
    assert all(np.all(np.isfinite(res[o])) for o in outs)
    if part == "closed-loop":  # the loop moves: the velocity follows the reference
        assert np.ptp(res["nu_1"]) > 0 and np.ptp(res["eta_1"]) > 0


@pytest.fixture(scope="module")
def cosims(fmus, scenarios, tmp_path_factory):
    """The 10 s plant + controller co-simulation of each scenario: (nu, tau) every control period."""
    return {key: _cosimulate(sc, fmus, key, tmp_path_factory.mktemp(key)) for key, sc in scenarios.items()}


@pytest.mark.parametrize("key", ["case3", "cs2"])
def test_cosimulation_matches_the_python_loop_and_the_closed_loop_fmu(fmus, scenarios, cosims, key):
    sc = scenarios[key]
    n = sc.plant.dof
    nu_fmu, tau_fmu = cosims[key]
    nu_py, tau_py = _python_loop(sc)
    assert np.max(np.abs(nu_fmu - nu_py)) <= NU_TOL
    assert np.max(np.abs(tau_fmu - tau_py)) <= 1e-6 * max(1.0, np.max(np.abs(tau_py)))
    if key == "cs2":
        assert np.any(np.abs(tau_fmu) >= np.array([4.0, 4.0, 1.0]) - 1e-12), "the run must saturate"
    # the closed-loop FMU is the same loop with its own reference in C
    h = sc.control_period
    res = simulate_fmu(str(fmus[(key, "closed-loop")].path), stop_time=T_FINAL, output_interval=h)
    assert res["time"].size == nu_fmu.shape[0]
    nu_cl = np.column_stack([res[f"nu_{i + 1}"] for i in range(n)])
    tau_cl = np.column_stack([res[f"tau_{i + 1}"] for i in range(n)])
    nu_d_cl = np.column_stack([res[f"nu_d_{i + 1}"] for i in range(n)])
    assert np.max(np.abs(nu_cl - nu_fmu)) <= NU_TOL
    assert np.max(np.abs(tau_cl - tau_fmu)) <= 1e-6 * max(1.0, np.max(np.abs(tau_fmu)))
    assert np.max(np.abs(nu_d_cl - sc.reference.evaluate_numpy(res["time"])[0])) <= 1e-12
    # quasivel run integrates z by RK4 instead: the same loop, within the difference of the two integrators
    r = sc.simulate(t_final=T_FINAL, log_every=round(h / sc.options["dt"]))
    assert r.nu.shape == nu_fmu.shape
    gap = np.max(np.abs(r.nu - nu_fmu))
    assert 0 < gap < 1e-2 * np.max(np.abs(r.nu))


@pytest.mark.parametrize("key", ["case3", "cs2"])
def test_cosimulation_matches_quasivel_run_with_the_discrete_integrator(scenarios, cosims, key):
    """``[controller] integrator = "discrete"``: quasivel run's loop is then the FMUs' loop."""
    assert "integrator" in inspect.signature(simulate_closed_loop).parameters
    sc = scenarios[key]
    discrete = dataclasses.replace(sc, options={**sc.options, "integrator": "discrete"})
    r = discrete.simulate(t_final=T_FINAL, log_every=round(sc.control_period / sc.options["dt"]))
    nu_fmu, tau_fmu = cosims[key]
    assert r.nu.shape == nu_fmu.shape
    assert np.max(np.abs(r.nu - nu_fmu)) <= NU_TOL
    assert np.max(np.abs(r.tau - tau_fmu)) <= 1e-6 * max(1.0, np.max(np.abs(r.tau)))


@pytest.mark.parametrize("key", ["case3", "cs2"])
def test_plant_source_replays_quasivel_run_step_by_step(fmus, scenarios, key, tmp_path):
    """From every logged state of qv.simulate, one C RK4 step with the logged tau gives the next logged state."""
    sc = scenarios[key]
    n = sc.plant.dof
    with zipfile.ZipFile(fmus[(key, "plant")].path) as zf:
        zf.extractall(tmp_path)
    lib_path = tmp_path / "plant.so"
    res = subprocess.run(["gcc", "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-shared", "-fPIC",
                          str(tmp_path / "sources" / "qv_plant.c"), "-o", str(lib_path), "-lm"],
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    lib = ctypes.CDLL(str(lib_path))
    dp = ctypes.POINTER(ctypes.c_double)
    lib.qv_plant_step.argtypes = [dp, dp]
    r = sc.simulate(t_final=T_FINAL)
    X = np.ascontiguousarray(np.hstack([r.eta, r.nu]))
    worst = 0.0
    for k in range(len(r.t) - 1):
        x, tau = X[k].copy(), np.ascontiguousarray(r.tau[k])
        assert lib.qv_plant_step(x.ctypes.data_as(dp), tau.ctypes.data_as(dp)) == 0
        worst = max(worst, float(np.max(np.abs(x - X[k + 1]) / np.maximum(np.abs(X[k + 1]), 1.0))))
    assert worst <= 1e-12, worst


def test_steps_that_are_not_multiples_are_refused_and_logged(fmus, scenarios, tmp_path):
    dt, h = 0.001, scenarios["cs2"].control_period
    cases = [("plant", 1.5 * dt, "not a whole multiple of the plant's RK4 step dt"),
             ("controller", 2 * h, "is not the control period"),
             ("closed-loop", 0.5 * h, "not a whole multiple of the control period")]
    for part, step, words in cases:
        s = Slave(fmus[("cs2", part)], tmp_path, part).start()
        with pytest.raises(FMICallException, match="fmi2DoStep failed with status 3"):
            s.s.doStep(currentCommunicationPoint=0.0, communicationStepSize=step)
        assert any(words in m and f"{step!r}"[:6] in m for m in s.log), s.log
        s.s.freeInstance()
    s = Slave(fmus[("cs2", "plant")], tmp_path, "ok").start()  # a multiple of dt is accepted
    s.s.doStep(currentCommunicationPoint=0.0, communicationStepSize=7 * dt)
    assert s.log == []
    s.close()


def test_parameters_give_the_initial_state(fmus, scenarios, tmp_path):
    sc = scenarios["cs2"]
    md = read_model_description(str(fmus[("cs2", "plant")].path))
    start = {v.name: float(v.start) for v in md.modelVariables if v.causality == "parameter"}
    assert [start[f"eta0_{i}"] for i in (1, 2, 3)] == sc.options["eta0"]
    s = Slave(fmus[("cs2", "plant")], tmp_path, "p").start(eta0=[1.0, 2.0, 0.5], nu0=[0.3, -0.1, 0.02])
    assert np.array_equal(s.get("eta", 3), [1.0, 2.0, 0.5]) and np.array_equal(s.get("nu", 3), [0.3, -0.1, 0.02])
    with pytest.raises(FMICallException):  # parameters are fixed once initialized
        s.set("eta0", [0.0, 0.0, 0.0])
    assert any("eta0_1 can be set only before" in m for m in s.log)
    s.s.freeInstance()
    bad = Slave(fmus[("case3", "plant")], tmp_path, "bad")
    bad.s.setupExperiment(startTime=0.0)
    bad.s.enterInitializationMode()
    bad.set("eta0", [0, 0, 0, 0, np.pi / 2, 0])
    with pytest.raises(FMICallException):
        bad.s.exitInitializationMode()
    assert any("eta0_5" in m and "singularity" in m for m in bad.log), bad.log
    bad.s.freeInstance()


def test_controller_is_the_law_at_its_inputs_and_refuses_nonfinite(fmus, scenarios, tmp_path):
    sc = scenarios["case3"]
    rng = np.random.default_rng(4)
    eta, nu, nu_d, nu_d_dot = (rng.normal(size=6) * 0.3 for _ in range(4))
    c = Slave(fmus[("case3", "controller")], tmp_path, "c").start()
    for block, v in (("eta", eta), ("nu", nu), ("nu_d", nu_d), ("nu_d_dot", nu_d_dot)):
        c.set(block, v)
    tau0 = sc.controller(eta, nu, np.zeros(6), nu_d, nu_d_dot).tau
    assert np.allclose(c.get("tau", 6), tau0, rtol=1e-12, atol=1e-12)
    assert np.array_equal(c.get("tau", 6), c.get("tau", 6))  # reading does not advance z
    c.s.doStep(currentCommunicationPoint=0.0, communicationStepSize=sc.control_period)
    z1 = sc.control_period * (nu_d - nu)
    assert np.allclose(c.get("tau", 6), sc.controller(eta, nu, z1, nu_d, nu_d_dot).tau, rtol=1e-12, atol=1e-12)
    state = c.s.getFMUstate()  # the state saved, stepped, restored: the same output again
    c.s.doStep(currentCommunicationPoint=sc.control_period, communicationStepSize=sc.control_period)
    after = c.get("tau", 6)
    c.s.setFMUstate(state)
    c.s.doStep(currentCommunicationPoint=sc.control_period, communicationStepSize=sc.control_period)
    assert np.array_equal(c.get("tau", 6), after)
    c.s.freeFMUstate(state)
    nu_bad = nu.copy()
    nu_bad[1] = np.nan
    c.set("nu", nu_bad)
    with pytest.raises(FMICallException):
        c.get("tau", 6)
    assert any("input nu_2 is not finite" in m for m in c.log), c.log
    c.s.freeInstance()


def test_wrapper_compiles_against_the_standard_headers(fmus, tmp_path):
    """The wrapper's own FMI 2.0 types agree with the standard's prototypes (FMPy ships fmi2Functions.h)."""
    headers = Path(fmpy.__file__).parent / "c-code"
    assert (headers / "fmi2Functions.h").is_file(), f"FMPy has no fmi2Functions.h in {headers}"
    for part in PARTS:
        d = tmp_path / part
        with zipfile.ZipFile(fmus[("case3", part)].path) as zf:
            zf.extractall(d)
        srcs = sorted(str(p) for p in (d / "sources").glob("*.c"))
        for extra in (["-DQV_FMI2_STANDARD_HEADERS", "-I", str(headers)], []):
            res = subprocess.run(["gcc", "-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror", "-O2", "-shared",
                                  "-fPIC", "-fvisibility=hidden", *extra, *srcs, "-o", str(d / "x.so"), "-lm"],
                                 capture_output=True, text=True)
            assert res.returncode == 0, f"{part} {extra}: {res.stderr}"


@pytest.mark.parametrize("key", ["case3", "cs2"])
def test_gain_parameters_change_the_loop_as_in_quasivel(fmus, scenarios, key, tmp_path):
    """k_D (K_D re-derived through Upsilon), k_I and Lambda set as FMI parameters: quasivel run with those gains."""
    sc = scenarios[key]
    n, h = sc.plant.dof, sc.control_period
    md = read_model_description(str(fmus[(key, "controller")].path))
    params = {v.name: v for v in md.modelVariables if v.causality == "parameter"}
    assert sorted(params) == sorted(f"{g}_{i + 1}" for g in ("k_D", "k_I", "Lambda") for i in range(n))
    assert all(v.variability == "fixed" for v in params.values())
    for g in ("k_D", "k_I", "Lambda"):
        assert [float(params[f"{g}_{i + 1}"].start) for i in range(n)] == list(getattr(sc.controller, g))
    gains = {g: np.array(getattr(sc.controller, g), dtype=float) for g in ("k_D", "k_I", "Lambda")}
    gains["k_D"][n - 1] *= 2.0
    gains["k_I"][1] *= 3.0
    gains["Lambda"][0] *= 0.5
    changed = dataclasses.replace(sc.controller, **gains)
    discrete = dataclasses.replace(sc, controller=changed, options={**sc.options, "integrator": "discrete"})
    r = discrete.simulate(t_final=T_FINAL, log_every=round(h / sc.options["dt"]))
    base = dataclasses.replace(sc, options={**sc.options, "integrator": "discrete"}).simulate(
        t_final=T_FINAL, log_every=round(h / sc.options["dt"]))
    assert np.max(np.abs(base.nu - r.nu)) > 1e4 * NU_TOL, "the changed gains must change the run"
    # the closed-loop FMU with FMPy's start_values
    start = {f"{g}_{i + 1}": float(v[i]) for g, v in gains.items() for i in range(n)}
    res = simulate_fmu(str(fmus[(key, "closed-loop")].path), stop_time=T_FINAL, output_interval=h,
                       start_values=start)
    nu_cl = np.column_stack([res[f"nu_{i + 1}"] for i in range(n)])
    assert nu_cl.shape == r.nu.shape and np.max(np.abs(nu_cl - r.nu)) <= NU_TOL
    # the plant FMU + the controller FMU with its parameters set before initialization
    nu_co, tau_co = _cosimulate(sc, fmus, key, tmp_path, **gains)
    assert np.max(np.abs(nu_co - r.nu)) <= NU_TOL
    assert np.max(np.abs(tau_co - r.tau)) <= 1e-6 * max(1.0, np.max(np.abs(r.tau)))
    print(f"{key}: gains changed, max |nu_FMU - nu_quasivel run|: closed-loop FMU {np.max(np.abs(nu_cl - r.nu)):.1e}, "
          f"plant + controller FMUs {np.max(np.abs(nu_co - r.nu)):.1e} (m/s, rad/s); the change itself "
          f"{np.max(np.abs(base.nu - r.nu)):.1e}")


def test_bad_gain_parameter_is_refused_and_logged(fmus, tmp_path):
    c = Slave(fmus[("cs2", "controller")], tmp_path, "g")
    c.s.setupExperiment(startTime=0.0)
    c.s.enterInitializationMode()
    with pytest.raises(FMICallException):  # fmi2SetReal applies the loader's rule (tests/test_fmu_checks.py)
        c.set("k_I", [5.0, -1.0, 5.0])
    assert c.log == ["k_I_2 = -1: must be finite and > 0 (Theorem 1 needs k_I > 0); k_I_2 stays 5"], c.log
    assert list(c.get("k_I", 3)) == [5.0, 5.0, 5.0]  # nothing of the refused call was written
    c.s.exitInitializationMode()
    c.s.freeInstance()
    ok = Slave(fmus[("cs2", "controller")], tmp_path, "ok").start(Lambda=[1.0, 2.0, 3.0])
    with pytest.raises(FMICallException):  # fixed once initialized
        ok.set("Lambda", [1.5, 1.5, 1.5])
    assert any("Lambda_1 can be set only before" in m for m in ok.log)
    ok.s.freeInstance()


def test_variable_table():
    v = fmu_variables("controller", 3)
    assert [x.name for x in v][:4] == ["eta_1", "eta_2", "eta_3", "nu_1"] and [x.vr for x in v] == list(range(12 + 3))
    assert {x.unit for x in v if x.block == "nu_d_dot"} == {"m/s2", "rad/s2"}
    p = fmu_variables("plant", 6, eta0=[1, 2, 3, 0.1, 0.2, 0.3])
    assert [x.start for x in p if x.block == "eta0"] == [1, 2, 3, 0.1, 0.2, 0.3]
    assert [x.unit for x in p if x.block == "tau"] == ["N"] * 3 + ["N.m"] * 3


def _one_line_error(r, *words):
    assert r.exit_code == 2, r.output
    assert "Traceback" not in r.output and r.output.count("\n") == 1, r.output
    assert r.output.startswith("quasivel: error:")
    for w in words:
        assert w in r.output, (w, r.output)


def test_cli(tmp_path):
    out = tmp_path / "sub" / "cl.fmu"
    r = CliRunner().invoke(main, ["fmu", "case3", "--part", "closed-loop", "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert str(out) in r.output and "closed-loop" in r.output and validate_fmu(str(out)) == []
    pid = tmp_path / "pid.fmu"
    r = CliRunner().invoke(main, ["fmu", "case3", "--part", "controller", "--controller", "pid", "--out", str(pid)])
    assert r.exit_code == 0 and validate_fmu(str(pid)) == [], r.output
    with zipfile.ZipFile(pid) as zf:
        assert '#define QV_LAW_NAME "pid"' in zf.read("sources/qv_law.h").decode()
    _one_line_error(CliRunner().invoke(main, ["fmu", "case3", "--part", "vehicle", "--out", str(out)]),
                    "--part", "'vehicle'", "closed-loop")
    _one_line_error(CliRunner().invoke(main, ["fmu", "case3", "--part", "plant", "--out", str(tmp_path / "p.zip")]),
                    "--out", ".fmu", "p.zip")
    (tmp_path / "d.fmu").mkdir()
    _one_line_error(CliRunner().invoke(main, ["fmu", "case3", "--part", "plant", "--out", str(tmp_path / "d.fmu")]),
                    "--out", "folder")
    _one_line_error(CliRunner().invoke(main, ["fmu", str(tmp_path / "none.toml"), "--part", "plant",
                                              "--out", str(tmp_path / "p.fmu")]), "none.toml")
    vertical = tmp_path / "vertical.fmu"  # the vertical plane is carried (tests/test_fmu_planes.py)
    r = CliRunner().invoke(main, ["fmu", "case3_vertical", "--part", "plant", "--out", str(vertical)])
    assert r.exit_code == 0 and validate_fmu(str(vertical)) == [], r.output
    assert not (tmp_path / "p.fmu").exists()


def test_features_not_in_the_c_are_refused(scenarios, tmp_path):
    """The current feed-forward (a pose reference is carried: tests/test_fmu_guidance.py; quaternion attitude:
    tests/test_fmu_quaternion.py)."""
    sc = qv.load_scenario("bluerov2_current")
    ff = dataclasses.replace(sc, options={**sc.options, "current_feedforward": True})
    with pytest.raises(qv.QuasivelError, match="the plant FMU does not carry current feed-forward"):
        build_fmu(ff, "plant", tmp_path / "p.fmu")
    assert not (tmp_path / "p.fmu").exists()
