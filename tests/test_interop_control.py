"""python-control systems of quasivel (issue 9 point 3): ``qv.to_iosystem``.

The plant's ``control.linearize`` is checked against a central-difference Jacobian of the package's
own NumPy model (Vehicle.acceleration, kinematics.J); the closed loop simulated by
``control.input_output_response`` against :meth:`Scenario.simulate` (the compiled RK4 kernel);
the LQR law of :mod:`quasivel.interop.lqr` against the Riccati equation and in closed loop.
"""

import dataclasses

import numpy as np
import pytest
from scipy.linalg import solve_continuous_are

import quasivel as qv
from quasivel.interop.control import controller_iosystem, signal_names, to_iosystem
from quasivel.interop.lqr import bryson_weights, compare_lqr_gvc, lqi_design
from quasivel.model.kinematics import J

control = pytest.importorskip("control")


def _model_rhs(vehicle, x, tau):
    """``[J(eta) nu, nu_dot]`` from the package's NumPy model, independent of the iosystem."""
    n = vehicle.dof
    return np.concatenate([J(x[:n]) @ x[n:], vehicle.acceleration(x[:n], x[n:], tau)])


def _central_jacobian(f, x, h):
    cols = []
    for i in range(len(x)):
        d = np.zeros(len(x))
        d[i] = h
        cols.append((f(x + d) - f(x - d)) / (2 * h))
    return np.array(cols).T


OPERATING_POINTS = {  # non-zero velocity (every component, off the kink of |nu| in D) and attitude
    6: (np.array([1.0, -2.0, 3.0, 0.2, -0.3, 0.7]), np.array([0.5, -0.3, 0.2, 0.1, -0.15, 0.05]),
        np.array([10.0, -5.0, 3.0, 1.0, 2.0, -1.0])),
    3: (np.array([1.0, -2.0, 0.7]), np.array([0.5, -0.3, 0.05]), np.array([10.0, -5.0, -1.0])),
}


@pytest.mark.parametrize("name", qv.builtin_vehicles())
def test_linearize_matches_the_models_jacobian(name):
    v = qv.load_vehicle(name)
    n = v.dof
    eta0, nu0, tau0 = OPERATING_POINTS[n]
    x0 = np.concatenate([eta0, nu0])
    plant = to_iosystem(v)
    assert plant.ninputs == n and plant.nstates == 2 * n and plant.noutputs == 2 * n
    names = signal_names(n)
    assert [plant.input_labels, plant.state_labels, plant.output_labels] == [
        names["tau"], names["eta"] + names["nu"], names["eta"] + names["nu"]]
    lin = control.linearize(plant, x0, tau0)
    A = _central_jacobian(lambda x: _model_rhs(v, x, tau0), x0, 1e-5)
    B = _central_jacobian(lambda u: _model_rhs(v, x0, u), tau0, 1e-3)
    # control.linearize takes forward differences of step 1e-6: error eps/2 |f''|, up to 1.9e-6 of the largest
    # entry on cybership2_published (its |v| v and |v| r terms)
    np.testing.assert_allclose(lin.A, A, rtol=0, atol=5e-6 * np.abs(A).max())
    np.testing.assert_allclose(lin.B, B, rtol=0, atol=1e-6 * np.abs(B).max())
    np.testing.assert_allclose(lin.C, np.eye(2 * n), rtol=0, atol=1e-9)  # outputs = states (by differences too)
    np.testing.assert_allclose(lin.D, 0.0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(lin.B[n:], v.M_inv, rtol=0, atol=1e-6 * np.abs(v.M_inv).max())  # B = [0; M^-1]
    assert np.abs(lin.A[n:, :n]).max() > 0 or n == 3  # the restoring forces g(eta) enter in 6 DOF


def _closed_loop(scenario, t_final, dt=1e-3):
    t = np.arange(0.0, t_final + dt / 2, dt)
    nu_d, nu_d_dot = scenario.reference.evaluate_numpy(t)
    n = scenario.plant.dof
    resp = control.input_output_response(to_iosystem(scenario), t, np.vstack([nu_d.T, nu_d_dot.T]), np.zeros(3 * n),
                                         solve_ivp_kwargs={"rtol": 1e-9, "atol": 1e-11, "max_step": 0.01})
    return t, np.asarray(resp.outputs).T


@pytest.mark.parametrize("case", ["case1", "case3"])
def test_closed_loop_agrees_with_simulate(case):
    """The continuous-control loop vs the kernel's zero-order hold: they differ by O(dt)."""
    sc = qv.load_scenario(case)
    n = sc.plant.dof
    cl = to_iosystem(sc)
    s = signal_names(n)
    assert cl.input_labels == s["nu_d"] + s["nu_d_dot"]
    assert cl.state_labels == s["eta"] + s["nu"] + s["z"]
    assert cl.output_labels == s["eta"] + s["nu"] + s["z"] + s["tau"] + ["L"]
    T = 2.0
    t, y = _closed_loop(sc, T)
    gaps = {}
    for dt in (1e-3, 1e-4):
        r = sc.simulate(t_final=T, dt=dt)
        k = np.round(t / dt).astype(int)
        gaps[dt] = {"eta": np.abs(y[:, :n] - r.eta[k]).max(), "nu": np.abs(y[:, n:2 * n] - r.nu[k]).max(),
                    "z": np.abs(y[:, 2 * n:3 * n] - r.z[k]).max(),
                    "tau": np.abs(y[:, 3 * n:4 * n] - r.tau[k]).max() / np.abs(r.tau).max(),
                    "L": np.abs(y[:, 4 * n] - r.lyapunov[k]).max() / np.abs(r.lyapunov).max()}
    # at dt = 0.1 ms: 2e-4 m/s (rad/s) in nu, 1e-4 m (rad) in eta and z, 1e-4 of the peak in tau and L
    fine = gaps[1e-4]
    assert fine["nu"] < 2e-4 and fine["eta"] < 1e-4 and fine["z"] < 1e-4, fine
    assert fine["tau"] < 1e-4 and fine["L"] < 1e-4, fine
    for key in fine:  # first order in dt: ten times smaller at a ten times smaller step
        assert 5 < gaps[1e-3][key] / fine[key] < 20, (key, gaps)


def test_interconnected_plant_and_controller_equal_the_closed_loop():
    sc = qv.load_scenario("case3")
    n = sc.plant.dof
    s = signal_names(n)
    loop = control.interconnect([to_iosystem(sc.plant, name="plant"), controller_iosystem(sc.controller)],
                                inplist=s["nu_d"] + s["nu_d_dot"], outlist=s["eta"] + s["nu"] + s["z"] + s["tau"] + ["L"])
    rng = np.random.default_rng(9)
    x, u = rng.normal(size=3 * n) * 0.3, rng.normal(size=2 * n)
    direct = to_iosystem(sc)
    np.testing.assert_allclose(loop.dynamics(0.0, x, u), direct.dynamics(0.0, x, u), rtol=1e-13, atol=1e-12)
    np.testing.assert_allclose(loop.output(0.0, x, u), direct.output(0.0, x, u), rtol=1e-13, atol=1e-12)


def test_bad_input_is_one_line():
    for bad in ("case3", 3.0, None):
        with pytest.raises(qv.ArgumentError, match="expected a Vehicle or a Scenario") as exc:
            qv.to_iosystem(bad)
        assert "\n" not in str(exc.value) and type(bad).__name__ in str(exc.value)
    sc = qv.load_scenario("case3")
    pid = dataclasses.replace(sc, controller=sc.controller_for("pid"))
    with pytest.raises(qv.ConfigError, match="python-control .* does not carry the law pid") as exc:
        to_iosystem(pid)
    assert "\n" not in str(exc.value)


def test_lqr_on_the_linearized_plant_next_to_gvc():
    """docs/python-control.md: the LQR gains solve the Riccati equation, and the LQR loop tracks (39)."""
    sc = qv.load_scenario("case3")
    v = sc.controller.model
    n = v.dof
    lqr = lqi_design(v)
    A_a = np.block([[lqr.A_v, np.zeros((n, n))], [-np.eye(n), np.zeros((n, n))]])
    B_a = np.vstack([lqr.B_v, np.zeros((n, n))])
    Q, R = bryson_weights(n)
    S = solve_continuous_are(A_a, B_a, Q, R)  # SciPy's Riccati solver, independent of control.lqr
    np.testing.assert_allclose(lqr.K, np.linalg.solve(R, B_a.T @ S), rtol=1e-6, atol=1e-6 * np.abs(lqr.K).max())
    assert np.linalg.eigvals(A_a - B_a @ lqr.K).real.max() < 0
    np.testing.assert_allclose(lqr.B_v, v.M_inv, rtol=0, atol=1e-6 * np.abs(v.M_inv).max())
    res = compare_lqr_gvc(sc, t_final=6.0, last=2.0)
    for key in ("gvc", "lqr"):
        row = res[key]
        assert np.all(np.isfinite(row["error"])) and row["max_abs_tau"].max() > 0
        # both converge: the error over the last 2 s is far below the initial error (2 m/s in u)
        assert row["rms_last"].max() < 0.2 * np.abs(row["error"][0]).max(), (key, row["rms_last"])
    assert not np.array_equal(res["gvc"]["tau"], res["lqr"]["tau"])


def test_scenario_lqr_gains_are_control_lqr_of_the_linearization_about_the_mean_velocity():
    """``quasivel compare --controllers lqr``: control.lqr of control.linearize at the reference's mean nu."""
    from quasivel.interop.lqr import scenario_lqr
    from quasivel.interop.control import plant_iosystem

    sc = qv.load_scenario("case3")
    law = sc.controller
    v = law.model
    n = v.dof
    lqr = scenario_lqr(sc)
    t = np.linspace(0.0, sc.options["t_final"], 601)
    nu_0 = sc.reference.evaluate_numpy(t)[0].mean(axis=0)
    assert abs(nu_0[0]) > 0.5  # case3's reference moves: the trim is not hover
    np.testing.assert_allclose(lqr.nu_0, nu_0, rtol=1e-12)
    tau_0 = (v.coriolis(nu_0) + v.damping(nu_0)) @ nu_0 + v.restoring(np.zeros(n))
    np.testing.assert_allclose(v.acceleration(np.zeros(n), nu_0, tau_0), 0.0, atol=1e-9)  # a trim: nu_dot = 0
    lin = control.linearize(plant_iosystem(v), np.concatenate([np.zeros(n), nu_0]), tau_0)
    A_v, B_v = np.asarray(lin.A)[n:, n:], np.asarray(lin.B)[n:, :]
    assert np.abs(A_v - lqr.A_v).max() < 1e-9 and np.abs(A_v - control.linearize(
        plant_iosystem(v), np.zeros(2 * n), v.restoring(np.zeros(n))).A[n:, n:]).max() > 1.0  # not hover's
    e = np.array([0.05] * 3 + [0.005] * 3)
    G = np.diag(v.M @ np.diag(law.Lambda) + law.K_D)
    Q, R = np.diag(np.concatenate([e, e]) ** -2), np.diag((e * G) ** -2)
    A_a = np.block([[A_v, np.zeros((n, n))], [-np.eye(n), np.zeros((n, n))]])
    B_a = np.vstack([B_v, np.zeros((n, n))])
    K, _, _ = control.lqr(A_a, B_a, Q, R)
    np.testing.assert_allclose(lqr.K, K, rtol=1e-9, atol=1e-9 * np.abs(K).max())
    assert np.linalg.eigvals(A_a - B_a @ lqr.K).real.max() < 0
    g = lqr.gains
    np.testing.assert_allclose(np.hstack([g["K_nu"], g["K_z"]]), lqr.K)


def test_compare_cli_writes_an_lqr_row_run_by_the_numpy_loop(tmp_path):
    import csv
    import json
    import math

    from click.testing import CliRunner

    from quasivel.cli import main

    out = tmp_path / "cmp"
    r = CliRunner().invoke(main, ["compare", "case3", "--controllers", "gvc,lqr", "--t-final", "5", "--dt", "0.01",
                                  "--out", str(out), "--no-plots"])
    assert r.exit_code == 0, r.output
    with open(out / "metrics.csv", newline="") as f:
        rows = {row["controller"]: row for row in csv.DictReader(f)}
    assert list(rows) == ["gvc", "lqr"]
    assert rows["lqr"]["status"] == "ok" and rows["lqr"]["loop"] == "numpy" and rows["gvc"]["loop"] == "kernel"
    rms = {k: [float(rows[k][f"rms_last_10s_{a}"]) for a in ("u", "v", "w", "p", "q", "r")] for k in rows}
    assert all(math.isfinite(x) for x in rms["lqr"]) and max(rms["lqr"]) > 0
    assert rms["lqr"] != rms["gvc"]  # another law, not a copy of the GVC row
    # the LQR loop tracks: its RMS over the last 5 s is below the initial 2 m/s error in u
    assert float(rows["lqr"]["rms_last_10s_linear"]) < 2.0
    lqr_line = [line for line in r.stdout.splitlines() if line.startswith("lqr ")]
    assert len(lqr_line) == 1 and lqr_line[0].endswith("NumPy loop"), r.stdout
    assert not any(line.startswith("gvc ") and "NumPy" in line for line in r.stdout.splitlines())
    gains = json.loads((out / "gains.json").read_text())
    assert np.array(gains["lqr"]["K_nu"]).shape == (6, 6)


def test_lqr_is_not_a_default_controller():
    from quasivel.studies.compare import DEFAULT_CONTROLLERS, check_controller_names

    assert "lqr" not in DEFAULT_CONTROLLERS
    assert check_controller_names(["gvc", "lqr"]) == ["gvc", "lqr"]
