"""Issue 8, the real vehicle: independent verification of the closed loop with its new features."""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import numpy as np

import quasivel as qv

DATA = Path(__file__).parent / "data"
FINGERPRINT = DATA / "features_off_fingerprint.json"
FEATURES_OFF = DATA / "features_off"  # frozen copies of case1-3 and their vehicles as they were before issue 8
FINGERPRINT_CASES = ("case1", "case2", "case3")
FINGERPRINT_T_FINAL, FINGERPRINT_DT = 10.0, 0.01
FINGERPRINT_ROWS = (0, 250, 500, 750)  # sampled rows stored in full (hex floats), besides the final row
_FIELDS = ("t", "eta", "nu", "z", "nu_d", "tau_cmd", "tau", "lyapunov")


def _hex(a) -> list:
    return [float(v).hex() for v in np.ravel(a)]


def features_off_run(case: str, controller: str, **kwargs):
    """The run behind one entry of the fingerprint: the frozen scenario ``case`` with one controller."""
    sc = qv.load_scenario(FEATURES_OFF / f"{case}.toml")
    return qv.simulate_closed_loop(sc.plant, sc.controller_for(controller), sc.reference,
                                   t_final=FINGERPRINT_T_FINAL, dt=FINGERPRINT_DT, **kwargs)


def fingerprint(result) -> dict:
    """Bit-exact fingerprint of a Result: the SHA-256 of every logged array and some rows as hex floats."""
    blob = b"".join(np.ascontiguousarray(getattr(result, f), dtype="<f8").tobytes() for f in _FIELDS)
    rows = list(FINGERPRINT_ROWS) + [len(result.t) - 1]
    return {
        "sha256": hashlib.sha256(blob).hexdigest(),
        "rows": {str(i): {f: _hex(getattr(result, f)[i]) for f in _FIELDS} for i in rows},
    }


def _write_fingerprint() -> None:
    import platform

    import llvmlite.binding
    import numba

    out = {
        "_comment": ("bit-exact fingerprint of case1-3 (tests/data/features_off/, copies of the scenario and vehicle "
                     "files before issue 8) at dt = 0.01 s, t_final = 10 s with every controller of "
                     "qv.CONTROLLERS, from the kernel before issue 8 (commit 7f68a5f); produced by "
                     "`MPLBACKEND=Agg .venv/bin/python tests/test_real_vehicle.py --write-fingerprint`"),
        "_host": {"cpu": llvmlite.binding.get_host_cpu_name(), "numba": numba.__version__,
                  "numpy": np.__version__, "machine": platform.machine()},
        "runs": {},
    }
    for case in FINGERPRINT_CASES:
        for name in qv.CONTROLLERS:
            try:
                out["runs"][f"{case}/{name}"] = fingerprint(features_off_run(case, name))
            except qv.SimulationError as exc:
                out["runs"][f"{case}/{name}"] = {"error": str(exc)}
    FINGERPRINT.write_text(json.dumps(out, indent=1) + "\n")


# ============================================================================ the tests
import math  # noqa: E402
import os  # noqa: E402
import subprocess  # noqa: E402
import textwrap  # noqa: E402
import tomllib  # noqa: E402

import pytest  # noqa: E402
from scipy.integrate import solve_ivp  # noqa: E402

from quasivel.model.kinematics import Rz, Rzyx, Smtrx, J  # noqa: E402
from quasivel.sim.numpy_loop import simulate_numpy  # noqa: E402
from quasivel.sim.references import constant, sinusoids  # noqa: E402



CASE3_GAINS = dict(k_D=[10.0] * 6, k_I=[10.0] * 6, Lambda=[1.5] * 6)  # (43)-(45)


def _uv():
    """underwater_250 as before issue 8 (frozen copy), 6 DOF."""
    return qv.load_vehicle(FEATURES_OFF / "underwater_250.toml")


def _uv_with_thrusters(time_constant=0.05, rate_limit=4000.0):
    """The frozen underwater_250 with eight thrusters in the vectored layout of a BlueROV2 Heavy (scaled):
    four horizontal at 45 deg (X, Y, N) and four vertical (Z, K, M); limits that saturate in case3's first second."""
    from quasivel.model.vehicle_file import vehicle_from_dict

    data = tomllib.loads((FEATURES_OFF / "underwater_250.toml").read_text())
    c = math.sqrt(0.5)
    horizontal = [((0.8, 0.5, 0.1), (c, -c, 0.0)), ((0.8, -0.5, 0.1), (c, c, 0.0)),
                  ((-0.8, 0.5, 0.1), (c, c, 0.0)), ((-0.8, -0.5, 0.1), (c, -c, 0.0))]
    vertical = [((0.6, 0.7, -0.2), (0.0, 0.0, 1.0)), ((0.6, -0.7, -0.2), (0.0, 0.0, -1.0)),
                ((-0.6, 0.7, -0.2), (0.0, 0.0, -1.0)), ((-0.6, -0.7, -0.2), (0.0, 0.0, 1.0))]
    data["thrusters"] = [
        {"name": f"T{i + 1}", "position": list(p), "direction": list(d), "f_min": -450.0, "f_max": 500.0,
         "time_constant": time_constant, "rate_limit": rate_limit}
        for i, (p, d) in enumerate(horizontal + vertical)]
    data["name"] = "underwater_250_thrusters"
    return vehicle_from_dict(data, name="underwater_250_thrusters")


def _gvc(model, **gains):
    return qv.GVCController(model, **{**CASE3_GAINS, **gains})


def _paper39():
    return qv.load_scenario(FEATURES_OFF / "case3.toml").reference


def _current(**kw):
    from quasivel.model.environment import Current

    return Current(**kw)


def _sensors(n, delay=0.03, seed=7, noise=1.0):
    from quasivel.model.sensors import Sensors

    eta_std = np.array([0.01, 0.01, 0.01, 0.002, 0.002, 0.004][:n]) * noise
    nu_std = np.array([0.02, 0.02, 0.02, 0.004, 0.004, 0.004][:n]) * noise
    return Sensors(noise_eta=eta_std, noise_nu=nu_std, bias_eta=0.5 * eta_std, bias_nu=-0.5 * nu_std,
                   delay=delay, seed=seed)


def _actuators(method):
    from quasivel.model.thrusters import Actuators

    return Actuators(allocation=True, method=method)


def rel_diffs(a, b) -> dict:
    """max |a - b| / max |b| per logged quantity (the optional ones where both have them)."""
    out = {}
    for f in ("eta", "nu", "z", "nu_d", "tau_cmd", "tau", "lyapunov", "thrust", "quaternion"):
        x, y = getattr(a, f), getattr(b, f)
        if x is None and y is None:
            continue
        assert x is not None and y is not None, f"{f} is logged by one run only"
        assert x.shape == y.shape, f"{f}: shapes {x.shape} and {y.shape}"
        out[f] = float(np.max(np.abs(x - y)) / max(float(np.max(np.abs(y))), 1e-300))
    assert np.array_equal(a.t, b.t)
    return out


# ---------------------------------------------------------------------------- features off
def _host_matches(stored: dict) -> bool:
    import llvmlite.binding
    import numba

    return stored == {"cpu": llvmlite.binding.get_host_cpu_name(), "numba": numba.__version__,
                      "numpy": np.__version__, "machine": __import__("platform").machine()}


def test_features_off_match_the_kernel_before_issue_8():
    """case1-3 with every controller, the code of today against the stored fingerprint of the kernel before
    issue 8: bit-identical (the SHA-256 of every logged array). Numba compiles for the host CPU, so on another
    CPU or numba version the stored rows are compared to 1e-12 relative instead (the hash then may differ)."""
    stored = json.loads(FINGERPRINT.read_text())
    same_host = _host_matches(stored["_host"])
    if not same_host:  # said in the output (-ra lists it), not weakened silently
        import warnings

        warnings.warn(f"host differs from the fingerprint's ({stored['_host']}): compared on the sampled rows to "
                      "1e-12, not bit for bit", UserWarning, stacklevel=1)
    for key, want in stored["runs"].items():
        case, name = key.split("/")
        if "error" in want:
            with pytest.raises(qv.SimulationError):
                features_off_run(case, name)
            continue
        got = fingerprint(features_off_run(case, name))
        if same_host:
            assert got["sha256"] == want["sha256"], f"{key}: not bit-identical to the kernel before issue 8"
            assert got["rows"] == want["rows"]
        else:
            for i, row in want["rows"].items():
                for f, hexes in row.items():
                    np.testing.assert_allclose([float.fromhex(v) for v in got["rows"][i][f]],
                                               [float.fromhex(v) for v in hexes], rtol=1e-12, atol=1e-12,
                                               err_msg=f"{key} row {i} {f}")


def test_features_off_keywords_are_bit_identical():
    """The new keywords at their defaults (and None) change nothing, to the bit."""
    plain = features_off_run("case3", "gvc")
    off = features_off_run("case3", "gvc", environment=None, actuators=None, sensors=None,
                           integrator="continuous", current_feedforward=False, attitude="euler")
    assert fingerprint(off) == fingerprint(plain)
    for r in (plain, off):
        assert r.thrust is None and r.thrust_cmd is None and r.quaternion is None


@pytest.mark.parametrize("case", FINGERPRINT_CASES)
def test_plain_entry_equals_the_entry_with_features(case, monkeypatch, numba_single_run):
    """With every feature off, simulate on the numba engine runs the entry with the features compiled out; the
    entry that carries them (switched off at run time) gives the same run to the bit, for every controller, and
    so does the batch."""
    from quasivel.engine import _kernel
    from quasivel.sim import simulate as simulate_mod

    used = []
    real = simulate_mod.kernel_for

    def spy(*args):
        used.append(real(*args))
        return used[-1]

    monkeypatch.setattr(simulate_mod, "kernel_for", spy)
    for name in qv.CONTROLLERS:
        try:
            plain = fingerprint(features_off_run(case, name))
        except qv.SimulationError:
            continue
        assert used[-1] in _kernel.RUN_PLAIN.values()
        monkeypatch.setattr(simulate_mod, "kernel_for", lambda n, plane=None, att="euler", feat=True, engine="numba":
                            real(n, plane, att))  # the entry with features, whatever the run needs
        full = fingerprint(features_off_run(case, name))
        monkeypatch.setattr(simulate_mod, "kernel_for", spy)
        assert full == plain, f"{case}/{name}: the plain entry differs from the entry with features"
    sc = qv.load_scenario(FEATURES_OFF / f"{case}.toml")
    plants = [sc.plant.scaled(added_mass=f, linear_damping=2.0 - f) for f in (0.9, 1.0, 1.1)]
    batch = qv.simulate_batch(sc, plants, t_final=2.0, dt=0.01, engine="scalar")  # the scalar batch's entries
    monkeypatch.setattr(_kernel, "BATCH_PLAIN", _kernel.BATCH)
    full = qv.simulate_batch(sc, plants, t_final=2.0, dt=0.01, engine="scalar")
    np.testing.assert_array_equal(batch.final_state, full.final_state)
    for key in batch.metrics:
        np.testing.assert_array_equal(batch.metrics[key], full.metrics[key], err_msg=key)


def test_numpy_loop_features_off_matches_the_kernel():
    """simulate_numpy with every feature off agrees with the compiled kernel (6 DOF and 3 DOF)."""
    sc = qv.load_scenario(FEATURES_OFF / "case1.toml")
    r = rel_diffs(simulate_numpy(sc.plant, sc.controller, sc.reference, t_final=1.0, dt=0.01),
                  qv.simulate_closed_loop(sc.plant, sc.controller, sc.reference, t_final=1.0, dt=0.01))
    assert max(r.values()) < 1e-12, r
    ship = qv.load_vehicle("cybership2")
    ctrl = qv.GVCController(ship, k_D=[5.0] * 3, k_I=[2.0] * 3, Lambda=[1.0] * 3)
    ref = sinusoids([0.2, 0.0, 0.0], [[1, 0.05, 0.7, 0.0], [2, 0.1, 0.9, 0.3]])
    r = rel_diffs(simulate_numpy(ship, ctrl, ref, t_final=1.0, dt=0.01),
                  qv.simulate_closed_loop(ship, ctrl, ref, t_final=1.0, dt=0.01))
    assert max(r.values()) < 1e-12, r


# ---------------------------------------------------------------------------- the current against solve_ivp
def _C_thm32(M, nu):
    """C(nu) of Fossen (2011) Thm 3.2 for a symmetric M: 6 DOF, or the horizontal 3-DOF form (u, v, r)."""
    if len(nu) == 6:
        a1, a2 = M[:3] @ nu, M[3:] @ nu
        return np.block([[np.zeros((3, 3)), -Smtrx(a1)], [-Smtrx(a1), -Smtrx(a2)]])
    a = M @ nu
    return np.array([[0.0, 0.0, -a[1]], [0.0, 0.0, a[0]], [a[1], -a[0], 0.0]])


def _fossen_10_1(plant, eta, nu, tau, v_c):
    """[eta_dot, nu_dot] of Fossen (2011) eq. 10.1 in a constant NED current v_c (3,):
    M_RB nu_dot + C_RB(nu) nu + M_A nu_r_dot + C_A(nu_r) nu_r + D(nu_r) nu_r + g(eta) = tau, nu_r = nu - nu_c,
    nu_c = [R^T v_c; 0], nu_c_dot = [-S(omega) R^T v_c; 0] (so that nu_r_dot = nu_dot - nu_c_dot)."""
    n = plant.dof
    if n == 6:
        R, omega, eta_dot = Rzyx(*eta[3:]), nu[3:], J(eta) @ nu
    else:
        R, omega, eta_dot = Rz(eta[2]), np.array([0.0, 0.0, nu[2]]), Rz(eta[2]) @ nu
    v_b = R.T @ v_c
    v_b_dot = -np.cross(omega, v_b)
    nu_c = np.concatenate([v_b, np.zeros(3)]) if n == 6 else np.array([v_b[0], v_b[1], 0.0])
    nu_c_dot = np.concatenate([v_b_dot, np.zeros(3)]) if n == 6 else np.array([v_b_dot[0], v_b_dot[1], 0.0])
    M_RB, M_A = plant.M_RB, plant.added_mass
    nu_r = nu - nu_c
    D = plant.linear_damping + plant.quadratic_damping * np.abs(nu_r)[None, :]
    lhs_known = _C_thm32(M_RB, nu) @ nu + _C_thm32(M_A, nu_r) @ nu_r + D @ nu_r + plant.restoring(eta)
    # M_RB nu_dot + M_A (nu_dot - nu_c_dot) = tau - ...
    nu_dot = np.linalg.solve(M_RB + M_A, tau - lhs_known + M_A @ nu_c_dot)
    return eta_dot, nu_dot


def _ivp_current(plant, controller, reference, v_c, *, t_final, dt):
    """The closed loop in a constant current by solve_ivp (DOP853, rtol = atol = 1e-12), the control held
    over each step of dt (each interval integrated on its own), z the integral (14) in the state."""
    n = plant.dof
    steps = round(t_final / dt)
    x = np.zeros(3 * n)
    xs = [x]
    for i in range(steps):
        t = i * dt
        nu_d, nu_d_dot = reference.evaluate_numpy(t)
        tau = controller(x[:n], x[n:2 * n], x[2 * n:], nu_d, nu_d_dot).tau

        def rhs(s, y, tau=tau):
            eta_dot, nu_dot = _fossen_10_1(plant, y[:n], y[n:2 * n], tau, v_c)
            return np.concatenate([eta_dot, nu_dot, reference.evaluate_numpy(s)[0] - y[n:2 * n]])

        x = solve_ivp(rhs, (t, t + dt), x, method="DOP853", rtol=1e-12, atol=1e-12).y[:, -1]
        xs.append(x)
    return np.array(xs)


def _current_case(dof):
    if dof == 6:
        plant = _uv()
        return plant, _gvc(plant), _paper39(), np.array([0.4, -0.3, 0.15])
    ship = qv.load_vehicle("cybership2")
    ctrl = qv.GVCController(ship, k_D=[5.0] * 3, k_I=[2.0] * 3, Lambda=[1.0] * 3)
    ref = sinusoids([0.2, 0.0, 0.0], [[1, 0.05, 0.7, 0.0], [2, 0.1, 0.9, 0.3]])
    return ship, ctrl, ref, np.array([0.15, -0.1, 0.0])


@pytest.mark.parametrize("dof", [6, 3])
def test_current_against_solve_ivp(dof):
    """Fossen's eq. 10.1 with a constant current, written here from the equation and integrated by DOP853,
    against simulate_numpy and the compiled kernel, the control held over h = 0.01 s on both sides. RK4 runs
    at dt = h / 4: |nu_r| in D(nu_r) has kinks where a relative velocity crosses zero inside a step, which
    cost RK4 its fourth order there (~1e-8 at dt = 0.01 s, ~1e-9 at 0.0025 s; without the current 2e-10)."""
    plant, ctrl, ref, v_c = _current_case(dof)
    assert plant.damping_terms.size == 0  # D(nu) of the test is D_lin + D_quad |nu|
    n, h, dt, t_final = plant.dof, 0.01, 0.0025, 1.0
    xs = _ivp_current(plant, ctrl, ref, v_c, t_final=t_final, dt=h)
    current = _current(velocity=v_c)
    runs = {"numpy": simulate_numpy(plant, ctrl, ref, t_final=t_final, dt=dt, control_period=h,
                                    environment=current),
            "kernel": qv.simulate_closed_loop(plant, ctrl, ref, t_final=t_final, dt=dt, control_period=h,
                                              environment=current)}
    still = _ivp_current(plant, ctrl, ref, np.zeros(3), t_final=0.2, dt=h)
    assert np.max(np.abs(still[:, n:2 * n] - xs[:21, n:2 * n])) > 1e-4  # the current does change the run
    for name, r in runs.items():
        for part, got, want in (("eta", r.eta, xs[:, :n]), ("nu", r.nu, xs[:, n:2 * n]), ("z", r.z, xs[:, 2 * n:])):
            err = np.max(np.abs(got[::4] - want)) / np.max(np.abs(want))
            assert err < 1e-8, f"{name} {part}: {err:.3g}"


# ---------------------------------------------------------------------------- kernel == simulate_numpy
def _case_current(ff=False, gauss_markov=False):
    plant = _uv()
    kw = dict(mu=0.2, sigma=0.1, mu_direction=0.1, sigma_direction=0.2, period=0.25, seed=11) if gauss_markov else {}
    return plant, _gvc(plant), _paper39(), dict(environment=_current(velocity=[0.4, -0.3, 0.15], **kw),
                                                current_feedforward=ff)


def _case_allocation(method):
    plant = _uv_with_thrusters()
    return plant, _gvc(plant), _paper39(), dict(actuators=_actuators(method), control_period=0.02)


def _case_sensors():
    plant = _uv()
    return plant, _gvc(plant), _paper39(), dict(sensors=_sensors(6), control_period=0.05, integrator="discrete")


def _case_quaternion():
    plant = _uv()
    return plant, _gvc(plant), _paper39(), dict(attitude="quaternion", eta0=[0.5, -0.2, 1.0, 0.3, -0.4, 0.8],
                                                nu0=[0.2, 0.1, -0.1, 0.05, 0.1, -0.2])


def _vertical():
    plant = _uv().planar("vertical")
    ref = sinusoids([0.3, 0.0, 0.0], [[1, 0.2, 0.8, 0.0], [2, 0.1, 1.1, 0.4]])
    return plant, _gvc(plant, k_D=[10.0] * 3, k_I=[10.0] * 3, Lambda=[1.5] * 3), ref


def _case_vertical(current=False):
    plant, ctrl, ref = _vertical()
    kw = dict(environment=_current(velocity=[0.3, 0.0, 0.1])) if current else {}
    return plant, ctrl, ref, dict(eta0=[0.0, 2.0, 0.2], **kw)


def _case_horizontal_current():
    plant, ctrl, ref, v_c = _current_case(3)
    return plant, ctrl, ref, dict(environment=_current(velocity=v_c), current_feedforward=True)


def _case_everything():
    plant = _uv_with_thrusters()
    return plant, _gvc(plant), _paper39(), dict(
        environment=_current(velocity=[0.3, 0.2, 0.0], mu=0.1, sigma=0.05, period=0.5, seed=4),
        actuators=_actuators("qp"), sensors=_sensors(6, delay=0.02, seed=5), control_period=0.05,
        attitude="quaternion", integrator="discrete")


def _case_bluerov2():
    """bluerov2_heavy as shipped: current, allocation on its eight T200s, DVL-like noise, a 20 Hz controller."""
    plant = qv.load_vehicle("bluerov2_heavy")
    ctrl = qv.GVCController(plant, k_D=[20.0, 20.0, 20.0, 1.0, 1.0, 1.0], k_I=[5.0, 5.0, 5.0, 0.5, 0.5, 0.5],
                            Lambda=[1.0] * 6)
    ref = sinusoids([0.3, 0.0, 0.0, 0.0, 0.0, 0.0], [[1, 0.2, 0.8, 0.0], [5, 0.3, 0.6, 0.0], [2, 0.1, 1.0, 0.3]])
    return plant, ctrl, ref, dict(environment=_current(velocity=[0.3, 0.0, 0.0]), actuators=_actuators("qp"),
                                  sensors=_sensors(6, delay=0.02, seed=1, noise=0.5), control_period=0.05)


FEATURE_CASES = {
    "current": _case_current,
    "current+feedforward": lambda: _case_current(ff=True),
    "current gauss-markov": lambda: _case_current(gauss_markov=True),
    "horizontal current+feedforward": _case_horizontal_current,
    "allocation qp": lambda: _case_allocation("qp"),
    "allocation pinv": lambda: _case_allocation("pinv"),
    "sensors+discrete": _case_sensors,
    "quaternion": _case_quaternion,
    "vertical plane": _case_vertical,
    "vertical plane current": lambda: _case_vertical(current=True),
    "everything": _case_everything,
    "bluerov2_heavy": _case_bluerov2,
}


@pytest.mark.parametrize("case", list(FEATURE_CASES))
def test_kernel_equals_numpy_loop(case):
    """The compiled kernel against simulate_numpy, 1.5 s at dt = 0.01 s: every logged quantity to 1e-12
    relative (its largest absolute difference over its largest magnitude)."""
    plant, ctrl, ref, kw = FEATURE_CASES[case]()
    k = qv.simulate_closed_loop(plant, ctrl, ref, t_final=1.5, dt=0.01, **kw)
    p = simulate_numpy(plant, ctrl, ref, t_final=1.5, dt=0.01, **kw)
    d = rel_diffs(k, p)
    assert max(d.values()) < 1e-12, d
    if "actuators" in kw:
        assert k.thrust_cmd is not None and k.thrust.shape == (len(k.t), len(plant.thrusters))
        np.testing.assert_allclose(k.thrust_cmd, p.thrust_cmd, rtol=0, atol=1e-12 * np.max(np.abs(p.thrust_cmd)))
        at_bound = np.isclose(k.thrust, [t.f_max for t in plant.thrusters]) | np.isclose(
            k.thrust, [t.f_min for t in plant.thrusters])
        assert at_bound.any() or case == "bluerov2_heavy"  # the limits are exercised (by the scaled layout)
        np.testing.assert_allclose(k.tau, k.thrust @ plant.thruster_matrix.T, rtol=1e-12, atol=1e-9)
    if kw.get("attitude") == "quaternion":
        np.testing.assert_allclose(np.linalg.norm(k.quaternion, axis=1), 1.0, rtol=0, atol=1e-14)


# ---------------------------------------------------------------------------- the discrete controller with delay
def _discrete_rule_loop(plant, ctrl, ref, *, t_final, dt, h, delay, nu0):
    """Point 3 of issue 8, literally: at t_k = k h, y_k = [eta, nu](t_k - delay) (the initial state before 0),
    tau_k = law(y_k, z_k, nu_d(t_k), nu_d_dot(t_k)) held on [t_k, t_k + h), z_{k+1} = z_k + h (nu_d(t_k) - y_nu,k).
    The plant (1)-(2) by RK4 at dt. Returns the state [eta, nu] at every step and z_k at every tick."""
    n, hold, d = plant.dof, round(h / dt), round(delay / dt)
    eta, nu, z = np.zeros(n), np.array(nu0, dtype=float), np.zeros(n)
    states, zs = [np.concatenate([eta, nu])], []
    f = lambda x, tau: np.concatenate([J(x[:n]) @ x[n:], plant.acceleration(x[:n], x[n:], tau)])  # noqa: E731
    for i in range(round(t_final / dt)):
        if i % hold == 0:
            y = states[max(i - d, 0)]
            nu_d, nu_d_dot = ref.evaluate_numpy(i * dt)
            zs.append(z)
            tau = ctrl(y[:n], y[n:], z, nu_d, nu_d_dot).tau
            z = z + h * (nu_d - y[n:])
        x = states[-1]
        k1 = f(x, tau)
        k2 = f(x + dt / 2 * k1, tau)
        k3 = f(x + dt / 2 * k2, tau)
        k4 = f(x + dt * k3, tau)
        states.append(x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4))
    return np.array(states), np.array(zs)


@pytest.mark.parametrize("engine", ["numpy", "kernel"])
def test_discrete_controller_with_delay_follows_the_rule(engine):
    """The discrete controller (h = 0.05 s) with a 0.03 s measurement delay and no noise, against the rule of
    point 3 written out above; the delay changes the run (so the test sees the ring buffer)."""
    from quasivel.model.sensors import Sensors

    plant = _uv()
    ctrl, ref = _gvc(plant), _paper39()
    nu0 = [0.3, -0.2, 0.1, 0.05, -0.05, 0.1]
    states, zs = _discrete_rule_loop(plant, ctrl, ref, t_final=1.5, dt=0.01, h=0.05, delay=0.03, nu0=nu0)
    run = simulate_numpy if engine == "numpy" else qv.simulate_closed_loop
    r = run(plant, ctrl, ref, t_final=1.5, dt=0.01, control_period=0.05, integrator="discrete", nu0=nu0,
            sensors=Sensors(noise_eta=np.zeros(6), delay=0.03))
    x = np.hstack([r.eta, r.nu])
    err = np.max(np.abs(x - states)) / np.max(np.abs(states))
    assert err < 1e-12, err
    np.testing.assert_allclose(r.z[::5][: len(zs)], zs, rtol=0, atol=1e-12 * np.max(np.abs(zs)))
    undelayed, _ = _discrete_rule_loop(plant, ctrl, ref, t_final=1.5, dt=0.01, h=0.05, delay=0.0, nu0=nu0)
    assert np.max(np.abs(undelayed - states)) > 1e-4


# ---------------------------------------------------------------------------- through 90 deg pitch
@pytest.mark.parametrize("engine", ["numpy", "kernel"])
def test_quaternion_run_through_90_deg_pitch(engine):
    """A constant pitch rate q_d = 0.6 rad/s on underwater_250: with quaternions the run finishes and its Euler
    output passes through theta = 90 deg (theta rises to 90 deg and falls again, phi and psi jump to 180 deg);
    with Euler angles the same run stops at the singularity."""
    plant = _uv()
    ctrl, ref = _gvc(plant), constant([0.0, 0.0, 0.0, 0.0, 0.6, 0.0])
    run = simulate_numpy if engine == "numpy" else qv.simulate_closed_loop
    r = run(plant, ctrl, ref, t_final=4.0, dt=0.01, attitude="quaternion")
    theta = np.degrees(r.eta[:, 4])
    top = int(np.argmax(theta))
    assert theta[top] > 89.5 and theta[-1] < 60.0 and 1.0 < r.t[top] < 3.5
    assert abs(abs(np.degrees(r.eta[-1, 3])) - 180.0) < 5.0 and abs(abs(np.degrees(r.eta[-1, 5])) - 180.0) < 5.0
    np.testing.assert_allclose(np.linalg.norm(r.quaternion, axis=1), 1.0, rtol=0, atol=1e-14)
    # the body pitch angle from q (no Euler angles): 2 atan2(eps_2, eta) tracks the integral of q
    pitch = 2.0 * np.arctan2(r.quaternion[:, 2], r.quaternion[:, 0])
    assert np.degrees(pitch[-1]) > 120.0
    if engine == "kernel":  # through the gimbal lock of the Euler output too
        d = rel_diffs(r, simulate_numpy(plant, ctrl, ref, t_final=4.0, dt=0.01, attitude="quaternion"))
        assert max(d.values()) < 1e-12, d
    with pytest.raises(qv.SimulationError, match="singularity") as exc:
        run(plant, ctrl, ref, t_final=4.0, dt=0.01, attitude="euler")
    assert abs(exc.value.time - r.t[top]) < 0.1


# ---------------------------------------------------------------------------- reproducible across processes
_SEEDED_RUN = textwrap.dedent("""
    import hashlib, sys
    import numpy as np
    sys.path.insert(0, {tests!r})
    import test_real_vehicle as T
    print(T.seeded_run_hash({engine!r}, int(sys.argv[1])))
""")


def seeded_run_hash(engine: str, seed: int) -> str:
    """SHA-256 of a run with sensor noise and a Gauss–Markov current, both drawn from ``seed``."""
    plant = _uv()
    kw = dict(environment=_current(velocity=[0.3, 0.1, 0.0], mu=0.2, sigma=0.2, mu_direction=0.1,
                                   sigma_direction=0.3, period=0.2, seed=seed),
              sensors=_sensors(6, delay=0.02, seed=seed), control_period=0.05, integrator="discrete")
    run = simulate_numpy if engine == "numpy" else qv.simulate_closed_loop
    r = run(plant, _gvc(plant), _paper39(), t_final=1.0, dt=0.01, **kw)
    blob = b"".join(np.ascontiguousarray(getattr(r, f), dtype="<f8").tobytes() for f in _FIELDS)
    return hashlib.sha256(blob).hexdigest()


@pytest.mark.parametrize("engine", ["numpy", "kernel"])
def test_same_seed_same_run_across_processes(engine):
    """Sensor noise and a Gauss–Markov current from one seed: two fresh processes and this one give the same
    run to the bit; another seed gives another run."""
    script = _SEEDED_RUN.format(tests=str(Path(__file__).parent), engine=engine)
    env = {**os.environ, "MPLBACKEND": "Agg"}
    out = [subprocess.run([sys.executable, "-c", script, "3"], capture_output=True, text=True, env=env,
                          timeout=300) for _ in range(2)]
    for o in out:
        assert o.returncode == 0, o.stderr[-2000:]
    hashes = [o.stdout.split()[-1] for o in out]
    assert hashes[0] == hashes[1] == seeded_run_hash(engine, 3)
    assert seeded_run_hash(engine, 4) != hashes[0]


@pytest.mark.parametrize("name", ["bluerov2_current", "case3_vertical", "hovercraft"])
def test_builtin_scenarios_of_issue_8_equal_the_numpy_loop(name):
    """The built-in scenarios of issue 8 through Scenario.simulate (file -> options -> kernel), 2 s, against
    simulate_numpy given the same options."""
    sc = qv.load_scenario(name)
    opts = {k: v for k, v in sc.options.items() if k not in ("t_final", "log_every") and v is not None}
    d = rel_diffs(sc.simulate(t_final=2.0, log_every=1), simulate_numpy(sc.plant, sc.controller, sc.reference,
                                                                        t_final=2.0, **opts))
    # L is ~1e-6 J when the tracking is this good (case3_vertical): its last digits are rounding of s
    assert all(v < (1e-10 if f == "lyapunov" else 1e-12) for f, v in d.items()), d
