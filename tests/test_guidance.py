"""The guidance layer: the outer loop, the reference model, pose references and the cascade (issue 20).

* the outer loop's NumPy form against its compiled form, against an independent implementation
  (``np.linalg.solve`` with ``J_dot`` by the complex step) to 1e-12, and its ``nu_d_dot`` against a
  finite difference of ``nu_d`` along the motion to 1e-6;
* the reference model's NumPy and compiled forms, its limits and its consistency;
* the cascade in the compiled kernel against the NumPy oracle (:mod:`quasivel.sim.numpy_loop`) on
  the shipped scenarios and both 3-DOF planes; station keeping in a constant current converging to
  the setpoint;
* the scenario keys' one-line errors and the paths that refuse a pose reference.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import quasivel as qv
from quasivel.errors import ConfigError
from quasivel.guidance import ReferenceModel, outer_loop, setpoint, waypoints
from quasivel.guidance.kernel import outer_loop_row, reference_model_table
from quasivel.guidance.metrics import position_metrics, track_errors
from quasivel.guidance.outer_loop import pose_error
from quasivel.guidance.reference_model import tabulate
from quasivel.model.kinematics import J
from quasivel.sim.numpy_loop import simulate_numpy
from quasivel.sim.scenarios import scenario_from_dict

PLANES = [(6, None), (3, "horizontal"), (3, "vertical")]


def _random_state(rng, n):
    eta = rng.normal(size=n)
    if n == 6:
        eta[4] = rng.uniform(-1.2, 1.2)  # away from the pitch singularity of T(Theta)
    return (eta, rng.normal(size=n), eta + 0.3 * rng.normal(size=n), rng.normal(size=n), rng.normal(size=n),
            rng.uniform(0.1, 2.0, size=n))


def _independent(eta, nu, eta_d, eta_d_dot, eta_d_ddot, K_p, plane):
    """nu_d = J^-1 w by a linear solve; nu_d_dot = J^-1 (w_dot - J_dot nu_d), J_dot by the complex step."""
    n = eta.size
    e = eta - eta_d
    ang = [3, 4, 5] if n == 6 else [2]
    e[ang] = (e[ang] + np.pi) % (2 * np.pi) - np.pi
    Jm = J(eta, plane)
    eta_dot = Jm @ nu
    w = eta_d_dot - K_p * e
    w_dot = eta_d_ddot - K_p * (eta_dot - eta_d_dot)
    h = 1e-30
    if n == 6:
        from quasivel.model.kinematics import Rzyx

        def Jc(x):
            phi, th, psi = x[3:6]
            T = np.array([[1, np.sin(phi) * np.tan(th), np.cos(phi) * np.tan(th)],
                          [0, np.cos(phi), -np.sin(phi)],
                          [0, np.sin(phi) / np.cos(th), np.cos(phi) / np.cos(th)]])
            out = np.zeros((6, 6), dtype=complex)
            out[:3, :3] = Rzyx(phi, th, psi)
            out[3:, 3:] = T
            return out
    else:
        def Jc(x):
            c, s = np.cos(x[2]), np.sin(x[2])
            if plane == "vertical":
                return np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]])
            return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    J_dot = np.imag(Jc(eta + 1j * h * eta_dot)) / h
    nu_d = np.linalg.solve(Jm, w)
    return nu_d, np.linalg.solve(Jm, w_dot - J_dot @ nu_d)


@pytest.mark.parametrize("n, plane", PLANES)
def test_outer_loop_numpy_compiled_and_independent_agree(n, plane):
    rng = np.random.default_rng(1)
    for _ in range(50):
        eta, nu, eta_d, ed, edd, K_p = _random_state(rng, n)
        a, a_dot = outer_loop(eta, nu, eta_d, ed, edd, K_p, plane)
        b, b_dot = _independent(eta, nu, eta_d, ed, edd, K_p, plane)
        y = np.concatenate([eta, nu])
        pose = np.concatenate([eta_d, ed, edd]).reshape(1, 3 * n)
        T = np.zeros((1, 2 * n))
        outer_loop_row(y, pose, 0, K_p, T, 0, plane == "vertical", False, n)
        scale = 1.0 + np.max(np.abs(b_dot))
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * (1 + np.max(np.abs(b))))
        np.testing.assert_allclose(a_dot, b_dot, rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(T[0, :n], a, rtol=0, atol=1e-13 * (1 + np.max(np.abs(a))))
        np.testing.assert_allclose(T[0, n:], a_dot, rtol=0, atol=1e-13 * scale)


@pytest.mark.parametrize("n, plane", PLANES)
def test_outer_loop_derivative_is_the_derivative_of_nu_d(n, plane):
    """nu_d_dot against a central difference of nu_d along eta_dot = J nu and the reference's own motion."""
    rng = np.random.default_rng(2)
    for _ in range(20):
        eta, nu, eta_d, ed, edd, K_p = _random_state(rng, n)
        jerk = rng.normal(size=n)
        eta_dot = J(eta, plane) @ nu
        nu_dot = rng.normal(size=n)

        def at(s):  # the state moved by s along its derivatives (second order in s)
            return outer_loop(eta + s * eta_dot, nu + s * nu_dot, eta_d + s * ed + 0.5 * s * s * edd,
                              ed + s * edd + 0.5 * s * s * jerk, edd + s * jerk, K_p, plane)[0]

        s = 1e-5
        fd = (at(s) - at(-s)) / (2 * s)
        exact = outer_loop(eta, nu, eta_d, ed, edd, K_p, plane)[1]
        assert np.max(np.abs(fd - exact)) < 1e-6 * (1 + np.max(np.abs(exact)))


def test_outer_loop_on_the_reference_gives_the_feedforward_and_wraps_angles():
    eta = np.array([1.0, 2.0, 3.0, 0.1, -0.2, 3.1])
    ed = np.array([0.3, 0.0, 0.1, 0.0, 0.0, 0.05])
    nu_d, _ = outer_loop(eta, np.zeros(6), eta, ed, np.zeros(6), np.ones(6))
    np.testing.assert_allclose(J(eta) @ nu_d, ed, atol=1e-14)
    # heading 3.1 against -3.1: the error is -0.083 rad the short way, not 6.2 rad
    target = eta.copy()
    target[5] = -3.1
    nu_d, _ = outer_loop(eta, np.zeros(6), target, np.zeros(6), np.zeros(6), np.ones(6))
    e = (3.1 - (-3.1) + np.pi) % (2 * np.pi) - np.pi
    assert abs((J(eta) @ nu_d)[5] + e) < 1e-12 and abs(e) < 0.1


# ----------------------------------------------------------------------------- reference model
def _model(n=3, **kw):
    args = dict(omega=[0.5] * n, zeta=[1.0] * n, v_max=[np.inf] * n, a_max=[np.inf] * n)
    args.update(kw)
    return ReferenceModel(**args)


@pytest.mark.parametrize("limits", [False, True])
def test_reference_model_numpy_and_compiled_agree(limits):
    m = _model(v_max=[0.3, 0.2, 0.1], a_max=[0.05, 0.1, 0.02]) if limits else _model()
    dt, N = 0.01, 4000
    r = np.zeros((N + 1, 3))
    r[:, 0], r[:, 1], r[:, 2] = 5.0, -2.0, np.where(np.arange(N + 1) * dt > 10, 1.0, 0.0)
    eta0 = np.array([0.0, 0.5, 0.0])
    a = tabulate(m, r, eta0, dt, 7)
    b = reference_model_table(r, eta0, m.omega.copy(), m.zeta.copy(), m.v_max.copy(), m.a_max.copy(), dt, 7)
    assert a.shape == b.shape == (N // 7 + 2, 9)
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)


def test_reference_model_reaches_the_target_within_its_limits_and_is_one_trajectory():
    m = _model(v_max=[0.3, 0.2, 0.1], a_max=[0.05, 0.1, 0.02])
    dt, N = 0.01, 12000
    r = np.tile([5.0, -2.0, 1.0], (N + 1, 1))
    x = tabulate(m, r, np.zeros(3), dt)
    eta_d, v, a = x[:, :3], x[:, 3:6], x[:, 6:]
    np.testing.assert_allclose(eta_d[-1], [5.0, -2.0, 1.0], atol=1e-3)
    assert np.all(np.abs(v) <= m.v_max * (1 + 1e-9)) and np.all(np.abs(a) <= m.a_max * (1 + 1e-9))
    assert np.max(np.abs(v[:, 0])) > 0.29  # the limit is reached, not avoided
    # eta_d_dot and eta_d_ddot are the derivatives of eta_d and eta_d_dot (one consistent trajectory): their
    # integrals give eta_d and eta_d_dot back (a_d jumps where a limit starts to hold: the trapezoid of the samples
    # is off there by up to a dt / 2, 4e-4 m/s here)
    from scipy.integrate import cumulative_trapezoid

    np.testing.assert_allclose(cumulative_trapezoid(v, dx=dt, axis=0), eta_d[1:] - eta_d[0], atol=1e-4)
    np.testing.assert_allclose(cumulative_trapezoid(a, dx=dt, axis=0), v[1:] - v[0], atol=1e-3)


def test_reference_model_without_limits_is_the_third_order_filter():
    """A step response of omega^3 / ((s + omega)(s^2 + 2 zeta omega s + omega^2)), zeta = 1: 1 - e^-wt (1 + wt + (wt)^2/2)."""
    m = _model(n=3)
    dt, N = 0.005, 4000
    x = tabulate(m, np.ones((N + 1, 3)), np.zeros(3), dt)
    wt = 0.5 * np.arange(N + 1) * dt
    np.testing.assert_allclose(x[:, 0], 1 - np.exp(-wt) * (1 + wt + wt ** 2 / 2), atol=1e-9)


# ----------------------------------------------------------------------------- the cascade
def _short(name, t_final, **changes):
    sc = qv.load_scenario(name)
    o = {**sc.options, "t_final": t_final, **changes}
    return sc, o


@pytest.mark.parametrize("name", ["bluerov2_station_keeping", "bluerov2_lawnmower", "rexrov_square"])
def test_the_cascade_in_the_kernel_equals_the_numpy_oracle(name):
    sc, o = _short(name, 6.0)
    r = qv.simulate_closed_loop(sc.plant, sc.controller, sc.reference, **o)
    q = simulate_numpy(sc.plant, sc.controller, sc.reference, **{k: v for k, v in o.items() if k != "log_every"})
    for a in ("eta", "nu", "nu_d", "tau", "eta_d"):
        A, B = getattr(r, a), getattr(q, a)
        assert A.shape == B.shape
        diff = np.max(np.abs(A - B)) / (1 + np.max(np.abs(B)))
        print(f"{name} {a}: kernel against the NumPy oracle {diff:.2g} of 1 + the largest value")
        assert diff <= 1e-11, a


@pytest.mark.parametrize("scenario, points", [("hovercraft", [[0, 0], [4, 0], [4, 3]]),
                                              ("case3_vertical", [[0, 0], [6, 2], [12, 2]])])
def test_the_cascade_in_both_planes(scenario, points):
    """A 3-DOF path in each plane: kernel equals the oracle, and the vehicle follows its reference."""
    base = qv.load_scenario(scenario)
    plane = getattr(base.plant, "plane", None)
    ref = waypoints(points, 0.5, [0.3, 0.3, 0.5], _model(omega=[0.6, 0.6, 1.0]), plane, turn_rate=0.5)
    o = {**base.options, "t_final": 30.0}
    r = qv.simulate_closed_loop(base.plant, base.controller, ref, **o)
    short = {**o, "t_final": 5.0}  # the oracle's NumPy loop is slow at case3_vertical's dt = 1 ms
    k = qv.simulate_closed_loop(base.plant, base.controller, ref, **short)
    q = simulate_numpy(base.plant, base.controller, ref, **{k: v for k, v in short.items() if k != "log_every"})
    for a in ("eta", "nu", "tau"):
        assert np.max(np.abs(getattr(k, a) - getattr(q, a))) <= 1e-10 * (1 + np.max(np.abs(getattr(q, a)))), a
    m = position_metrics(r.t, r.eta, r.eta_d, ref)
    assert m["position_error"]["max_abs"] < 0.5
    assert r.eta_d.shape == r.eta.shape and np.allclose(r.eta_d[0], r.eta[0])


def test_station_keeping_in_a_current_converges_to_the_setpoint():
    """Without sensor noise the position error goes to zero (the inner integrator takes the drag);
    the shipped scenario, noise on, holds within its 0.1 m tolerance."""
    sc = qv.load_scenario("bluerov2_station_keeping")
    o = {k: v for k, v in sc.options.items() if k != "sensors"}
    o["t_final"] = 150.0
    r = qv.simulate_closed_loop(sc.plant, sc.controller, sc.reference, **o)
    target = sc.reference.poses[0]
    final = np.linalg.norm(r.eta[-1, :3] - target[:3])
    assert final < 1e-3, final
    assert np.max(np.abs(r.eta[r.t > 120, 3:] - target[3:])) < 1e-3
    noisy = sc.simulate()
    m = position_metrics(noisy.t, noisy.eta, noisy.eta_d, sc.reference)
    assert m["time_to_stay_within"] is not None and m["position_error"]["max_abs_last_10s"] < 0.1


def test_track_errors_of_a_known_geometry():
    path = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]])
    d, tangent = track_errors(np.array([[5.0, 1.0], [11.0, 5.0], [-1.0, 0.0]]), path)
    np.testing.assert_allclose(d, [1.0, 1.0, 1.0])
    np.testing.assert_allclose(tangent, [[1, 0], [0, 1], [1, 0]])


def test_run_writes_the_desired_pose_and_the_position_metrics(tmp_path):
    from click.testing import CliRunner

    from quasivel.cli import main

    out = tmp_path / "run"
    res = CliRunner().invoke(main, ["run", "rexrov_square", "--out", str(out), "--t-final", "20"])
    assert res.exit_code == 0, res.output
    assert (out / "path.png").stat().st_size > 0 and (out / "position_errors.png").stat().st_size > 0
    page = (out / "report.html").read_text()
    assert "Track and desired track" in page and "Position metrics" in page and 'id="fig-run-pose_errors"' in page
    assert "RMS position error" in res.output
    header = (out / "trajectory.csv").read_text().splitlines()[0].split(",")
    for c in ("x_d", "y_d", "z_d", "phi_d", "theta_d", "psi_d"):
        assert c in header
    summary = json.loads((out / "summary.json").read_text())
    pos = summary["position"]
    assert set(pos["axes"]) == {"x", "y", "z", "phi", "theta", "psi"}
    assert {"position_error", "cross_track", "along_track"} <= set(pos)
    assert pos["cross_track"]["max_abs"] >= pos["cross_track"]["rms_last_10s"] >= 0


# ----------------------------------------------------------------------------- scenario keys
_BASE = {"vehicle": "bluerov2_heavy", "t_final": 10.0, "dt": 0.01, "control_period": 0.1,
         "controller": {"type": "gvc", "k_D": [20, 20, 30, 2.7, 2.1, 3.5], "k_I": [20, 20, 30, 1.8, 3.3, 2.5],
                        "Lambda": [1.0, 1.0, 1.0, 2.0, 2.0, 2.0]},
         "reference": {"type": "pose", "setpoint": [1, 0, 2, 0, 0, 0]}, "guidance": {"K_p": 0.3}}


def _with(**changes):
    d = json.loads(json.dumps(_BASE))
    for path, value in changes.items():
        keys = path.split("__")
        t = d
        for k in keys[:-1]:
            t = t.setdefault(k, {})
        if value is None:
            t.pop(keys[-1], None)
        else:
            t[keys[-1]] = value
    return d


@pytest.mark.parametrize("changes, key, words", [
    ({"guidance": None}, "guidance", "K_p"),
    ({"guidance__K_p": [0.3, 0.3]}, "guidance.K_p", "6 numbers"),
    ({"guidance__K_p": -1.0}, "guidance.K_p", "(0, 1000]"),
    ({"guidance__gain": 1.0}, "guidance.gain", ""),
    ({"guidance__reference_model": {"omega": 0.0}}, "guidance.reference_model.omega", "> 0"),
    ({"guidance__reference_model": {"v_max": [1, 2]}}, "guidance.reference_model.v_max", "one per DOF"),
    ({"reference__setpoint": [1, 2, 3]}, "reference.setpoint", "6 entries"),
    ({"reference__speed": 1.0}, "reference.speed", "takes only setpoint"),
    ({"reference": {"type": "waypoints", "points": [[0, 0, 1, 0], [1, 0, 1, 0]]}}, "reference.speed", "needs"),
    ({"reference": {"type": "waypoints", "points": [[0, 0, 1, 0]], "speed": 0.2}}, "reference.points", "2 rows"),
    ({"reference": {"type": "waypoints", "points": [[0, 0], [1, 0]], "speed": 0.2}}, "reference.points",
     "[x, y, z, psi]"),
    ({"reference": {"type": "waypoints", "points": [[0, 0, 1], [1, 0, 1]], "speed": -0.2}}, "reference.speed", "> 0"),
    ({"reference": {"type": "lawnmower", "legs": 0, "length": 5.0, "spacing": 1.0, "speed": 0.2}},
     "reference.legs", "integer"),
    ({"reference": {"type": "circle", "radius": 2.0}}, "reference.speed", "needs"),
    ({"reference": {"type": "sinusoids"}}, "guidance", "pose reference"),
    ({"controller__integrator": "continuous"}, "controller.integrator", "discrete"),
])
def test_guidance_keys_get_one_line_errors(changes, key, words):
    with pytest.raises(ConfigError) as exc:
        scenario_from_dict(_with(**changes), source="sk.toml")
    msg = str(exc.value)
    assert "\n" not in msg and "sk.toml" in msg and f"'{key}'" in msg and words in msg, msg


def test_a_trajectory_file(tmp_path):
    csv = tmp_path / "traj.csv"
    csv.write_text("t,x,y,z,phi,theta,psi\n0,0,0,1,0,0,0\n10,2,0,1,0,0,0\n20,2,2,1,0,0,1.5\n")
    d = _with(reference={"type": "trajectory", "file": "traj.csv"}, t_final=80.0,
              guidance={"K_p": 0.3, "reference_model": {"omega": 0.5}})
    sc = scenario_from_dict(d, source=str(tmp_path / "s.toml"))
    assert sc.reference.kind == "trajectory" and sc.reference.times.tolist() == [0, 10, 20]
    r = sc.simulate()
    assert np.linalg.norm(r.eta[-1, :2] - [2, 2]) < 0.3
    (tmp_path / "bad.csv").write_text("t,x,y\n0,0,0\n")
    with pytest.raises(ConfigError, match=r"bad\.csv.*no column\(s\) z, phi, theta, psi"):
        scenario_from_dict(_with(reference={"type": "trajectory", "file": "bad.csv"}), source=str(tmp_path / "s.toml"))


@pytest.mark.parametrize("args, path", [  # the FMUs carry it (tests/test_fmu_guidance.py)
    (["robust-bound", "bluerov2_station_keeping", "--out", "{tmp}/r.toml"], "quasivel robust"),
])
def test_paths_without_guidance_refuse_in_one_line(tmp_path, args, path):
    from click.testing import CliRunner

    from quasivel.cli import main

    res = CliRunner().invoke(main, [a.format(tmp=tmp_path) for a in args])
    assert res.exit_code != 0
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and path in lines[0] and "pose reference" in lines[0] and "reference.type" in lines[0], \
        res.output


def test_real_time_law_and_the_vectorized_batch_refuse_a_pose_reference():
    sc = qv.load_scenario("bluerov2_station_keeping")
    with pytest.raises(ConfigError, match="RealTimeLaw.from_scenario .*PoseLaw.from_scenario"):
        qv.RealTimeLaw.from_scenario(sc)
    with pytest.raises(ConfigError, match="the vectorized batch engine .*does not carry a pose reference"):
        qv.simulate_batch(sc, [sc.plant, sc.plant], engine="soa")


@pytest.mark.parametrize("name", ["bluerov2_station_keeping", "bluerov2_lawnmower", "rexrov_square"])
def test_the_batch_runs_the_cascade_as_the_single_run(name, monkeypatch, numba_single_run):
    """The scalar batch (what sweep, tune and the certificate run on) carries a pose reference: the same
    final state as the numba single run to the bit, and the final pose error against the reference model's
    last pose."""
    monkeypatch.setenv("QUASIVEL_BATCH_ENGINE", "auto")  # auto: the cascade goes to the scalar engine
    sc, o = _short(name, 8.0)
    sc.options.update(o)
    r = sc.simulate()
    b = qv.simulate_batch(sc, [sc.plant, sc.plant])
    assert b.metadata["engine"] == "scalar" and list(b.status) == ["ok", "ok"]
    n = sc.plant.dof
    final = np.concatenate([r.eta[-1], r.nu[-1], r.z[-1]])
    np.testing.assert_array_equal(b.final_state[0], final)
    np.testing.assert_array_equal(b.final_state[1], final)
    e = pose_error(r.eta[-1], r.eta_d[-1])
    np.testing.assert_allclose(b.metrics["final_position_error"][0], e, rtol=0, atol=1e-12)
    assert b.metrics["final_position_error"].shape == (2, n)


def test_the_outer_loop_gain_rule_of_the_docs():
    """A setpoint step with nu = nu_d exactly: e_dot = -K_p e (the kinematic loop alone)."""
    K_p = np.array([0.3, 0.4, 0.5])
    ref = setpoint([1.0, -1.0, 0.5], K_p, _model(omega=[50.0] * 3))
    dt, N = 0.01, 1000
    table = ref.tabulate(np.array([1.0, -1.0, 0.5]), dt, N)
    eta = np.array([0.0, 0.0, 0.0])
    for k in range(N):
        nu_d, _ = outer_loop(eta, np.zeros(3), table[k, :3], table[k, 3:6], table[k, 6:], K_p)
        eta = eta + dt * (J(eta) @ nu_d)  # the kinematics with nu = nu_d
    expected = np.array([1.0, -1.0, 0.5]) * (1 - np.exp(-K_p * N * dt))
    np.testing.assert_allclose(eta, expected, atol=0.02)


def test_the_online_cascade_is_the_kernel_s_and_takes_new_goals():
    """GuidanceLoop + LawLoop + PlantStepper (what the ROS 2 nodes run) == the compiled cascade; a new
    setpoint moves the reference model there smoothly from where it is."""
    from quasivel.ros2.law_loop import LawLoop
    from quasivel.sim.stepper import PlantStepper

    sc = qv.load_scenario("bluerov2_station_keeping")
    r = sc.simulate(t_final=6.0)
    st, loop = PlantStepper.from_scenario(sc), LawLoop(sc)
    while st.t < 6.0 - 1e-9:
        cmd = loop.step(st.t, *st.measurement())
        st.advance(f_cmd=cmd.f_cmd)
    eta, nu = st.truth()
    assert np.max(np.abs(eta - r.eta[-1])) < 1e-12 and np.max(np.abs(nu - r.nu[-1])) < 1e-12
    g = loop.guidance
    before = g.state[:6].copy()
    g.set_setpoint([5.0, 0.0, 2.0, 0.0, 0.0, np.pi])
    for k in range(3):
        g.step(6.0 + 0.1 * k, eta, nu)
    # smooth: no jump to the new goal, 4 m away; the model moves on at most at v_max = 0.2 m/s (0.3 s here)
    assert np.max(np.abs(g.state[:3] - before[:3])) < 0.3 * 0.2 + 1e-3
    for k in range(3, 3000):
        g.step(6.0 + 0.1 * k, eta, nu)
    np.testing.assert_allclose(g.state[:6], [5.0, 0.0, 2.0, 0.0, 0.0, np.pi], atol=1e-3)


@pytest.mark.parametrize("seed", [3, 4])
def test_the_quaternion_outer_loop_agrees_and_is_regular_at_pitch_90(seed):
    """(G1q)-(G2q): compiled == NumPy; equal to the Euler form on the reference (feed-forward); its
    derivative is the derivative along the quaternion's own motion, also at pitch 90 deg exactly."""
    from quasivel.guidance.outer_loop import outer_loop_quaternion
    from quasivel.model.attitude import Tquat, quat_from_euler, quat_normalize

    rng = np.random.default_rng(seed)
    for pitch in (rng.uniform(-1.2, 1.2), np.pi / 2):
        eta, nu, eta_d, ed, edd, K_p = _random_state(rng, 6)
        eta[4] = pitch
        q = quat_from_euler(*eta[3:])
        a, a_dot = outer_loop_quaternion(eta[:3], q, nu, eta_d, ed, edd, K_p)
        assert np.all(np.isfinite(a)) and np.all(np.isfinite(a_dot))
        T = np.zeros((1, 12))
        outer_loop_row(np.concatenate([eta, nu]), np.concatenate([eta_d, ed, edd])[None], 0, K_p, T, 0, False,
                       True, 6)
        np.testing.assert_allclose(T[0, :6], a, atol=1e-12 * (1 + np.abs(a).max()))
        np.testing.assert_allclose(T[0, 6:], a_dot, atol=1e-12 * (1 + np.abs(a_dot).max()))
        from quasivel.model.attitude import Rquat

        p_dot, nu_dot, jerk = Rquat(q) @ nu[:3], rng.normal(size=6), rng.normal(size=6)

        def at(s):
            qs = quat_normalize(q + s * Tquat(q) @ nu[3:] + 0.5 * s * s * Tquat(q) @ nu_dot[3:])
            return outer_loop_quaternion(eta[:3] + s * p_dot, qs, nu + s * nu_dot, eta_d + s * ed + 0.5 * s * s * edd,
                                         ed + s * edd + 0.5 * s * s * jerk, edd + s * jerk, K_p)[0]

        h = 1e-5
        fd = (at(h) - at(-h)) / (2 * h)
        assert np.max(np.abs(fd - a_dot)) < 1e-5 * (1 + np.abs(a_dot).max())
    # on the reference: nu_d is the feed-forward J(eta_d)^-1 eta_d_dot of both forms
    eta = np.array([0.5, -1.0, 2.0, 0.2, -0.4, 1.0])
    ed = rng.normal(size=6)
    A = outer_loop(eta, np.zeros(6), eta, ed, np.zeros(6), np.ones(6), attitude="quaternion")[0]
    B = outer_loop(eta, np.zeros(6), eta, ed, np.zeros(6), np.ones(6))[0]
    np.testing.assert_allclose(A, B, atol=1e-13)


def test_quaternion_attitude_holds_the_vehicle_at_pitch_90():
    """With quaternion attitude the cascade takes the BlueROV2 to pitch 90 deg and holds it there (compiled
    == oracle); with Euler angles the same run stops at the singularity."""
    sc = qv.load_scenario("bluerov2_station_keeping")
    ref = setpoint([1.0, 0.0, 2.0, 0.0, np.pi / 2, np.pi], sc.reference.K_p, sc.reference.model)
    o = {k: v for k, v in sc.options.items() if k not in ("sensors", "environment")}
    o.update(attitude="quaternion", t_final=90.0)
    r = qv.simulate_closed_loop(sc.plant, sc.controller, ref, **o)
    from quasivel.model.attitude import quat_from_euler

    q_d = quat_from_euler(0.0, np.pi / 2, np.pi)
    angle = 2 * np.degrees(np.arccos(min(1.0, abs(float(r.quaternion[-1] @ q_d)))))
    assert angle < 0.01 and np.linalg.norm(r.eta[-1, :3] - [1.0, 0.0, 2.0]) < 1e-3
    short = {**o, "t_final": 25.0}
    q = simulate_numpy(sc.plant, sc.controller, ref, **{k: v for k, v in short.items() if k != "log_every"})
    k = qv.simulate_closed_loop(sc.plant, sc.controller, ref, **short)
    assert np.max(np.abs(k.quaternion - q.quaternion)) < 1e-11 and np.max(np.abs(k.nu - q.nu)) < 1e-11
    with pytest.raises(qv.SimulationError, match="singularity"):
        qv.simulate_closed_loop(sc.plant, sc.controller, ref, **{**o, "attitude": "euler"})
