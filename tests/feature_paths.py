"""The feature-by-path matrix's two directions, as code the test runs (tests/test_features.py).

:func:`scenario_with` builds, for each feature of :data:`quasivel.features.FEATURES`, a short scenario
that turns it on (on the BlueROV2 Heavy, a 6-DOF vehicle with thrusters; the planes on the
hovercraft and case3_vertical). :data:`RUNNERS` runs a scenario down one path and returns how far
the path's result is from the single run's (``qv.simulate``; for the single run itself, from the
NumPy oracle), relative to the quantity's scale.
"""

from __future__ import annotations

import copy
import dataclasses
from pathlib import Path

import numpy as np

import quasivel as qv
from helpers import builtin_dict
from quasivel.features import LAWS
from quasivel.sim.scenarios import scenario_from_dict

T_FINAL = 2.0


def _base() -> dict:
    d = builtin_dict("scenarios", "bluerov2_current")
    for k in ("environment", "actuators", "sensors"):
        d.pop(k, None)
    d["controller"].pop("integrator", None)
    d.pop("control_period", None)
    d["t_final"] = T_FINAL
    d["name"] = "feature"
    return d


def _thrusters(time_constant: float | None) -> list[dict]:
    rows = copy.deepcopy(builtin_dict("vehicles", "bluerov2_heavy")["thrusters"])
    if time_constant is not None:
        for r in rows:
            r["time_constant"] = time_constant
    return rows


def feature_dict(feature: str) -> dict:
    """The scenario file (as a dict) of ``feature``."""
    d = _base()
    c = d["controller"]
    if feature == "current":
        d["environment"] = {"current": [0.3, 0.0, 0.0]}
    elif feature == "current_feedforward":
        d["environment"] = {"current": [0.3, 0.0, 0.0]}
        c["current_feedforward"] = True
    elif feature == "thrusters":
        d["actuators"] = {"allocation": True, "method": "qp"}
        d["plant"] = {"thrusters": _thrusters(0.0)}
    elif feature == "thruster_dynamics":
        d["actuators"] = {"allocation": True, "method": "qp"}
    elif feature == "sensor_noise":
        d["sensors"] = {"noise_eta": [0.01, 0.01, 0.01, 0.005, 0.005, 0.005], "noise_nu": [0.01] * 6, "seed": 3}
    elif feature == "sensor_bias":
        d["sensors"] = {"bias_nu": [0.01, 0.0, 0.0, 0.0, 0.0, 0.002]}
    elif feature == "sensor_rate":
        d["control_period"] = 0.1
    elif feature == "sensor_delay":
        d["sensors"] = {"delay": 0.2}
    elif feature == "discrete_integrator":
        c["integrator"] = "discrete"
    elif feature == "quaternion":
        d["simulation"] = {"attitude": "quaternion"}
    elif feature == "horizontal_plane":
        d = builtin_dict("scenarios", "hovercraft")
        d.pop("actuators")
        d["t_final"] = T_FINAL
    elif feature == "vertical_plane":
        d = builtin_dict("scenarios", "case3_vertical")
        d["t_final"] = 1.0
    elif feature == "beta":
        c["beta"] = [2.0, 2.0, 2.0, 0.2, 0.2, 0.2]
        c["boundary_layer"] = [0.05] * 6
    elif feature == "saturation":
        c["saturate"] = True
    elif feature == "damping_terms":  # Cybership II (3 DOF), whose file has the cubic and |v| terms
        d = {"name": "feature", "vehicle": "cybership2_published", "dt": 0.01, "t_final": T_FINAL,
             "controller": {"type": "gvc", "k_D": [5.0] * 3, "k_I": [5.0] * 3, "Lambda": [1.5] * 3},
             "reference": {"type": "sinusoids", "offset": [0.3, 0.0, 0.0],
                           "terms": [[0, 0.1, 0.5, 0.0], [1, 0.05, 0.8, 1.0], [2, 0.05, 0.6, 0.0]]}}
    elif feature == "pose_reference":
        d = builtin_dict("scenarios", "bluerov2_station_keeping")
        for k in ("environment", "sensors", "actuators"):
            d.pop(k, None)
        d["t_final"] = T_FINAL
    elif feature not in LAWS:
        raise KeyError(feature)
    return d


def scenario_with(feature: str) -> qv.Scenario:
    """A short scenario with ``feature`` on (a law: the base scenario under that law)."""
    sc = scenario_from_dict(feature_dict(feature), source=f"<{feature}>")
    if feature in LAWS and LAWS[feature] != "gvc":
        sc = dataclasses.replace(sc, controller=sc.controller_for(LAWS[feature]))
    return sc


def _rel(a, b) -> float:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    assert a.shape == b.shape, (a.shape, b.shape)
    return float(np.max(np.abs(a - b)) / max(1.0, float(np.max(np.abs(b)))))


def r_pose(sc) -> bool:
    return type(sc.reference).__name__ == "PoseReference"


def _discrete(sc):
    return dataclasses.replace(sc, options={**sc.options, "integrator": "discrete"})


def _hold(sc) -> int:
    return round(sc.control_period / sc.options["dt"])


# --- the paths -----------------------------------------------------------------------------------

def run_single(sc, tmp: Path) -> float:
    """The single run against the NumPy oracle (quasivel.sim.numpy_loop); a PID, whose memory the oracle
    does not model, against the plant stepper closed by hand with the ROS 2 node's law loop."""
    from quasivel.sim.numpy_loop import simulate_numpy

    if sc.controller.name == "pid":
        from test_stepper import closed_by_hand

        d = _discrete(sc)
        rows, _ = closed_by_hand(d, d.options["t_final"])
        r = d.simulate(log_every=_hold(d))
        n = sc.plant.dof
        return _rel(rows[:, 1 + n:], r.nu)
    r = sc.simulate()
    o = {k: v for k, v in sc.options.items() if k != "log_every"}
    q = simulate_numpy(sc.plant, sc.controller, sc.reference, **o)
    return max(_rel(r.nu, q.nu), _rel(r.tau, q.tau))


def _final(r) -> np.ndarray:
    return np.concatenate([r.nu[-1], r.z[-1]])


def _batch(engine):
    def run(sc, tmp: Path) -> float:
        b = qv.simulate_batch(sc, [sc.plant], engine=engine)
        assert b.metadata["engine"] == ("vectorized" if engine == "soa" else "scalar")
        n = sc.plant.dof
        return _rel(b.final_state[0, -2 * n:], _final(sc.simulate()))
    return run


def _sweep_rows_against_reruns(path) -> float:
    from quasivel.sim.metrics import summary
    from quasivel.studies.sweep_results import read_sweep, rerun

    table = read_sweep(path)
    assert len(table) > 0 and set(table.status) == {"ok"}, set(table.status)
    worst = 0.0
    for row in range(len(table)):
        r = rerun(path, int(table.sample[row]), str(table.controller[row]))
        axes = summary(r)["axes"]
        iae = np.array([axes[k]["iae"] for k in table.labels])
        worst = max(worst, _rel(table.metrics["iae"][row], iae))
    return worst


def scenario_file(feature: str, tmp: Path, **changes) -> Path:
    """``feature``'s scenario written to ``tmp/feature.toml`` (the studies re-read their scenario)."""
    from helpers import write

    d = feature_dict(feature)
    for k, v in changes.items():
        d.setdefault(k, {}).update(v) if isinstance(v, dict) else d.__setitem__(k, v)
    return write(tmp / "feature.toml", d)


def _law(feature):
    return LAWS.get(feature)


def run_sweep(feature: str, tmp: Path) -> float:
    from quasivel.studies.sweep import run_sweep as sweep

    out = tmp / "sweep.sqlite"
    law = _law(feature)
    sweep(scenario_file(feature, tmp), 2, 0, "mass=0.05", out, progress=False,
          controllers=None if law is None else [law])
    return _sweep_rows_against_reruns(out)


def run_tune(feature: str, tmp: Path) -> float:
    """tune's cost of the scenario's own gains against the cost computed from the single run."""
    from types import SimpleNamespace

    from quasivel.sim.metrics import summary
    from quasivel.studies import tune

    law = _law(feature) or "gvc"
    J = float(tune.evaluate(str(scenario_file(feature, tmp)), None, controller=law, robust=0))
    sc = scenario_with(feature)
    r = sc.simulate(log_every=1)
    axes = summary(r)["axes"]
    ise = np.trapezoid(r.error ** 2, r.t, axis=0)[None, :]
    sat = np.array([[axes[a]["saturated_fraction"] for a in r.labels]])
    m = {"ise": ise, "saturated_fraction": sat}
    scale = getattr(sc.reference, "tolerance", None)
    if r.eta_d is not None:  # a pose reference: the pose error at the end enters the cost
        from quasivel.guidance.outer_loop import pose_error

        m["final_position_error"] = pose_error(r.eta[-1], r.eta_d[-1])[None, :]
    one = SimpleNamespace(metrics=m, status=np.array(["ok"]), metadata={"t_final": sc.options["t_final"]})
    ref = float(tune.tracking_cost(one, tune.reference_scales(sc.reference, sc.options["t_final"]), 1, None,
                                   scale)[0])
    return abs(J - ref) / max(1.0, abs(ref))


def run_certificate(feature: str, tmp: Path) -> float:
    """The certificate's two sweeps (with beta and without), each row against its single re-run."""
    from quasivel.studies.certificate import run_certificate as certificate

    n = scenario_with(feature).plant.dof
    ctrl = {"beta": [1.0] * n, "boundary_layer": [0.05] * n}
    if _law(feature):
        ctrl["type"] = _law(feature)
    path = scenario_file(feature, tmp, controller=ctrl, uncertainty={"mass": 0.05})
    certificate(path, 2, 0, tmp / "cert", t_final=T_FINAL)
    return max(_sweep_rows_against_reruns(tmp / "cert" / f) for f in ("robust.sqlite", "nobeta.sqlite"))


def _ticks(sc):
    """A run logged at every control tick with the discrete integrator, and nu_d, nu_d_dot there."""
    d = _discrete(sc)
    r = d.simulate(log_every=_hold(d))
    nu_d, nu_d_dot = sc.reference.evaluate_numpy(r.t)
    return d, r, nu_d, nu_d_dot


def run_realtime(sc, tmp: Path) -> float:
    """RealTimeLaw at each logged tick's state against the kernel's commanded tau there (with a pose
    reference, PoseLaw: the outer loop and the reference model ticked before the law)."""
    if r_pose(sc):
        from quasivel.control import PoseLaw

        law = PoseLaw.from_scenario(_discrete(sc))
        d = _discrete(sc)
        r = d.simulate(log_every=_hold(d))
        worst = 0.0
        for k in range(len(r.t) - 1):
            tau = law(r.t[k], np.concatenate([r.eta[k], r.nu[k], r.z[k]]))
            worst = max(worst, _rel(tau, r.tau_cmd[k]), _rel(law.nu_d, r.nu_d[k]))
        return worst
    rt = qv.RealTimeLaw.from_scenario(_discrete(sc))
    d, r, nu_d, nu_d_dot = _ticks(sc)
    eta = r.eta
    worst = 0.0
    for k in range(len(r.t) - 1):
        tau = rt(np.concatenate([eta[k], r.nu[k], r.z[k]]), nu_d[k], nu_d_dot[k])
        worst = max(worst, _rel(tau, r.tau_cmd[k]))
    return worst


def run_c_code(sc, tmp: Path) -> float:
    """The generated C law stepped along the logged ticks (it integrates z itself) against the kernel."""
    from test_codegen import CLaw

    from quasivel.codegen import write_c_law

    if r_pose(sc):  # the C guidance (reference model, outer loop) chained before the C law
        from test_codegen_guidance import CGuidance

        from quasivel.codegen.c_guidance import write_c_guidance

        d = _discrete(sc)
        write_c_law(d, tmp)
        write_c_guidance(d, tmp)
        law, g = CLaw(tmp, sc.plant.dof), CGuidance(tmp, sc.plant.dof)
        r = d.simulate(log_every=_hold(d))
        worst = 0.0
        for k in range(len(r.t) - 1):
            code, nu_d, nu_d_dot = g.step(r.t[k], r.eta[k], r.nu[k])
            assert code == 0
            code, _ = law.step(r.eta[k], r.nu[k], nu_d, nu_d_dot)
            assert code == 0
            worst = max(worst, _rel(law.tau_cmd(), r.tau_cmd[k]), _rel(nu_d, r.nu_d[k]))
        return worst
    write_c_law(_discrete(sc), tmp)
    d, r, nu_d, nu_d_dot = _ticks(sc)
    law = CLaw(tmp, sc.plant.dof)
    worst = 0.0
    for k in range(len(r.t) - 1):
        code, _ = law.step(r.eta[k], r.nu[k], nu_d[k], nu_d_dot[k])
        assert code == 0
        worst = max(worst, _rel(law.tau_cmd(), r.tau_cmd[k]))
    return worst


def _fmu(sc, part, tmp):
    from quasivel.codegen.fmu import build_fmu

    return build_fmu(sc, part, tmp / f"{part}.fmu")


def run_fmu_closed_loop(sc, tmp: Path) -> float:
    import fmpy

    d = _discrete(sc)
    f = _fmu(d, "closed-loop", tmp)
    n, h = sc.plant.dof, d.control_period
    out = fmpy.simulate_fmu(str(f.path), stop_time=d.options["t_final"], output_interval=h,
                            output=[f"nu_{i + 1}" for i in range(n)])
    r = d.simulate(log_every=_hold(d))
    nu = np.column_stack([out[f"nu_{i + 1}"] for i in range(n)])
    return _rel(nu[-len(r.t):], r.nu)


def _cosimulate(first: str):
    return lambda sc, tmp: _cosimulation(sc, tmp, first)


def _cosimulation(sc, tmp: Path, first: str) -> float:
    """The plant and controller FMUs (``first`` built first) co-simulated in FMPy against the run."""
    from test_fmu import Slave

    d = _discrete(sc)
    n, h = sc.plant.dof, d.control_period
    fmus = {part: _fmu(d, part, tmp) for part in (first, "controller" if first == "plant" else "plant")}
    plant = Slave(fmus["plant"], tmp, "plant").start()
    ctrl = Slave(fmus["controller"], tmp, "ctrl").start()
    steps = round(d.options["t_final"] / h)
    nu = np.empty((steps + 1, n))
    # with thrusters the plant takes the controller's thrust commands f; with sensors the law its measurement
    u, m = ("f", len(sc.plant.thrusters)) if "f_1" in plant.vr else ("tau", n)
    y = "_m" if "eta_m_1" in plant.vr else ""
    for k in range(steps + 1):
        t = k * h
        nu[k] = plant.get("nu", n)
        ctrl.set("eta", plant.get("eta" + y, n))
        ctrl.set("nu", plant.get("nu" + y, n))
        if not r_pose(d):  # a pose reference: the controller's guidance gives nu_d from eta, nu
            nu_d, nu_d_dot = d.reference.evaluate(t)
            ctrl.set("nu_d", nu_d)
            ctrl.set("nu_d_dot", nu_d_dot)
        command = ctrl.get(u, m)
        if k == steps:
            break
        plant.set(u, command)
        ctrl.s.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        plant.s.doStep(currentCommunicationPoint=t, communicationStepSize=h)
    plant.close()
    ctrl.close()
    r = d.simulate(log_every=_hold(d))
    return _rel(nu, r.nu)


def run_python_control(sc, tmp: Path) -> float:
    """python-control's closed loop (continuous control) against the single run at dt = 0.1 ms.

    The kernel holds the law over each step, so the two differ by O(dt): 1e-4 of the scale here.
    """
    import control

    from quasivel.interop.control import to_iosystem

    system = to_iosystem(sc)
    T, dt = 1.0, 1e-4
    t = np.arange(0.0, T + dt / 2, 1e-2)
    nu_d, nu_d_dot = sc.reference.evaluate_numpy(t)
    n = sc.plant.dof
    resp = control.input_output_response(system, t, np.vstack([nu_d.T, nu_d_dot.T]), np.zeros(3 * n),
                                         solve_ivp_kwargs={"rtol": 1e-9, "atol": 1e-11, "max_step": 0.01})
    r = sc.simulate(t_final=T, dt=dt)
    k = np.round(t / dt).astype(int)
    return _rel(np.asarray(resp.outputs).T[:, n:2 * n], r.nu[k])


def _on_scenario(fn):
    return lambda feature, tmp: fn(scenario_with(feature), tmp)


#: Path -> runner ``(feature, tmp dir) -> difference from the single run, relative to the scale``.
RUNNERS = {
    "run": _on_scenario(run_single),
    "batch_scalar": _on_scenario(_batch("scalar")),
    "batch_vectorized": _on_scenario(_batch("soa")),
    "sweep": run_sweep,
    "tune": run_tune,
    "certificate": run_certificate,
    "realtime": _on_scenario(run_realtime),
    "c_code": _on_scenario(run_c_code),
    "fmu_plant": _on_scenario(_cosimulate("plant")),
    "fmu_controller": _on_scenario(_cosimulate("controller")),
    "fmu_closed_loop": _on_scenario(run_fmu_closed_loop),
    "python_control": _on_scenario(run_python_control),
}

def _accepts(path: str, feature: str, tmp: Path) -> None:
    """Build the path's object for ``feature``'s scenario (the law paths, for what has no meaning there)."""
    sc = scenario_with(feature)
    if path == "realtime":
        qv.RealTimeLaw.from_scenario(sc)
    elif path == "c_code":
        from quasivel.codegen import write_c_law

        write_c_law(_discrete(sc), tmp)
    elif path == "fmu_controller":
        _fmu(_discrete(sc), "controller", tmp)
    else:
        RUNNERS[path](feature, tmp)


#: Path -> what accepting a feature means: building the path's object (law paths) or running it.
ACCEPTS = {p: (lambda f, tmp, p=p: _accepts(p, f, tmp)) for p in RUNNERS}

#: Path -> how close a "yes" must be (relative to the scale).
TOLERANCE = {"run": 1e-9, "batch_scalar": 1e-12, "batch_vectorized": 1e-9, "sweep": 1e-9, "tune": 1e-9,
             "certificate": 1e-9, "realtime": 1e-9, "c_code": 1e-9, "fmu_plant": 1e-9, "fmu_controller": 1e-9,
             "fmu_closed_loop": 1e-9, "python_control": 1e-3}
