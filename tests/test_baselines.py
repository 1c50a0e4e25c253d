"""The baseline controllers: compiled law vs NumPy oracle, bandwidth matching, anti-windup, compare."""

import numpy as np
import pytest
from click.testing import CliRunner

import quasivel as qv
from quasivel.sim import metrics
from quasivel.engine import _kernel
from quasivel.engine.structures import law_extras
from quasivel.cli import main
from quasivel.control import (ComputedTorqueController, PIDController, SlidingModeController,
                                  gvc_axis_polynomial, make_controller, matched_controller)

VEHICLES = {name: qv.load_vehicle(name) for name in qv.builtin_vehicles()}


def _kernel_law(c, x, nd, ndd, cs=None, h=1.0):
    n = len(nd)
    tau_cmd, tau = np.empty(n), np.empty(n)
    cs = _kernel.initial_state(n) if cs is None else cs
    # the extras the simulation passes (the model's damping terms; none for PID)
    L = _kernel.law_v(x, nd, ndd, c.kernel_arrays(), law_extras(c), tau_cmd, tau, cs, h, False)
    return tau_cmd, tau, L, cs


@pytest.mark.parametrize("name", sorted(VEHICLES))
def test_compiled_baselines_match_their_numpy_form(name):
    v = VEHICLES[name]
    n = v.dof
    rng = np.random.default_rng(2)
    lim = np.full(n, 40.0)
    ctrls = [ComputedTorqueController(v, rng.uniform(0.5, 3, n), rng.uniform(0.1, 2, n), tau_max=lim),
             SlidingModeController(v, rng.uniform(0.2, 2, n), rng.uniform(5, 50, n), rng.uniform(0.05, 1, n),
                                   tau_max=lim),
             PIDController(v, rng.uniform(5, 50, n), rng.uniform(1, 10, n), rng.uniform(0, 3, n), tau_max=lim)]
    for c in ctrls:
        for _ in range(10):
            x = rng.normal(size=3 * n) * 0.5
            nd, ndd = rng.normal(size=(2, n))
            if isinstance(c, PIDController):
                cs = _kernel.initial_state(n)
                e_prev = rng.normal(size=n)
                cs[n : 2 * n], cs[2 * n] = e_prev, 1.0
                tau_cmd, tau, L, cs = _kernel_law(c, x, nd, ndd, cs, h=0.01)
                sig = c(x[:n], x[n : 2 * n], x[2 * n :], nd, ndd, e_prev=e_prev, h=0.01)
                assert np.array_equal(cs[:n], sig.terms["gate"])
                assert np.allclose(cs[n : 2 * n], nd - x[n : 2 * n])  # the memory now holds this error
            else:
                tau_cmd, tau, L, _ = _kernel_law(c, x, nd, ndd)
                sig = c(x[:n], x[n : 2 * n], x[2 * n :], nd, ndd)
            scale = max(1.0, np.max(np.abs(sig.tau_cmd)))
            assert np.allclose(tau_cmd, sig.tau_cmd, rtol=1e-10, atol=1e-10 * scale), c.name
            assert np.allclose(tau, sig.tau, rtol=1e-10, atol=1e-10 * scale)
            assert L == pytest.approx(sig.lyapunov, rel=1e-9, abs=1e-12)


# an undamped, decoupled surge vehicle: every matched controller has the GVC's error polynomial exactly
SURGE = qv.Vehicle(dof=6, mass=80.0, inertia=[5, 6, 7], added_mass=[20, 30, 30, 1, 2, 2],
                   linear_damping=np.zeros(6), name="surge")
GVC = qv.GVCController(SURGE, [40.0] * 6, [30.0] * 6, [2.0] * 6)  # real poles (SMC matches those)


@pytest.mark.parametrize("name", ["computed_torque", "smc", "pid"])
def test_matched_controllers_share_the_gvc_closed_loop_on_a_decoupled_axis(name):
    ref = qv.constant([0.5, 0, 0, 0, 0, 0])
    other = matched_controller(name, GVC)
    r_gvc = qv.simulate(SURGE, GVC, ref, dt=0.005, t_final=8.0)
    r = qv.simulate(SURGE, other, ref, dt=0.005, t_final=8.0)
    assert np.max(np.abs(r.nu[:, 0] - r_gvc.nu[:, 0])) < 1e-9 * 0.5
    assert np.max(np.abs(r.tau[:, 0] - r_gvc.tau[:, 0])) < 1e-7 * np.max(np.abs(r_gvc.tau[:, 0]))


def test_gvc_axis_polynomial_is_the_surge_closed_form():
    a1, a0 = gvc_axis_polynomial(GVC)
    m = 100.0
    assert a1[0] == pytest.approx(2.0 + 40.0 / m) and a0[0] == pytest.approx((40.0 * 2.0 + 30.0) / m)


def test_pid_anti_windup_holds_the_integral_exactly_while_saturated():
    """Conditional integration: z_dot = 0 on an axis clipped in the direction of its error, else z_dot = e."""
    dt = 0.01
    ref = qv.constant([2.0, 0, 0, 0, 0, 0])
    kw = dict(K_P=[200.0] * 6, K_I=[100.0] * 6, tau_max=[20.0] * 6)
    on = PIDController(SURGE, **kw)
    off = PIDController(SURGE, **kw, anti_windup=False)
    r_on = qv.simulate(SURGE, on, ref, dt=dt, t_final=20.0)
    r_off = qv.simulate(SURGE, off, ref, dt=dt, t_final=20.0)
    sat = np.abs(r_on.tau_cmd[:, 0]) > 20.0
    k = int(np.argmin(sat))  # the first sample at which surge is no longer clipped
    assert k > 100 and sat[:k].all() and not sat[k:].any()  # clipped for the first 9.5 s, then never
    # z(t_k) comes from steps 0..k-1, all taken with the gate closed: the integral has not moved at all
    assert np.all(r_on.z[: k + 1, 0] == 0.0)

    def integrates(r, start):
        """Each step's increment of z is the integral of the error over it (trapezoid; e is linear here)."""
        e = r.error[start:, 0]
        return np.allclose(np.diff(r.z[start:, 0]), dt * (e[1:] + e[:-1]) / 2, rtol=1e-9, atol=1e-12)

    assert r_on.z[k + 1, 0] > 0 and integrates(r_on, k)  # the gate opens with the first unclipped sample
    assert integrates(r_off, 0) and r_off.z[k, 0] > 1.0  # without anti-windup the integral winds up
    over_on, over_off = metrics.overshoot(r_on)[0], metrics.overshoot(r_off)[0]
    assert over_on < over_off


def test_make_controller_names_the_bad_gain():
    with pytest.raises(qv.ConfigError, match="K_P"):
        make_controller("pid", SURGE, {"K_I": [1.0] * 6})
    with pytest.raises(qv.ConfigError, match="unknown key"):
        make_controller("smc", SURGE, {"Lambda": 1.0, "K": 1.0, "phi": 1.0, "k_D": 1.0})
    with pytest.raises(qv.ConfigError, match="lqr"):
        make_controller("lqr", SURGE, {})


def test_compare_cli(tmp_path):
    out = tmp_path / "cmp"
    res = CliRunner().invoke(main, ["compare", "case1", "--out", str(out), "--dt", "0.05", "--t-final", "10"])
    assert res.exit_code == 0, res.output
    lines = (out / "metrics.csv").read_text().splitlines()
    assert lines[0].startswith("controller,status,loop,iae_u")
    assert [ln.split(",")[0] for ln in lines[1:]] == ["gvc", "slotine_li", "pid", "computed_torque", "smc"]
    assert (out / "compare_errors.png").read_bytes()[:4] == b"\x89PNG"
    res = CliRunner().invoke(main, ["compare", "case1", "--out", str(out), "--controllers", "gvc,lqg"])
    assert res.exit_code == 2 and "lqg" in res.output and "Traceback" not in res.output


def test_scenario_controller_tables(tmp_path):
    text = (qv.load_scenario("case3").source and open(qv.load_scenario("case3").source).read())
    text += '\n[controllers.pid]\nK_P = [100, 100, 100, 10, 10, 10]\nK_I = [5, 5, 5, 1, 1, 1]\n'
    p = tmp_path / "s.toml"
    p.write_text(text)
    sc = qv.load_scenario(p)
    assert sc.controller_for("pid").K_P[0] == 100.0
    assert isinstance(sc.controller_for("smc"), SlidingModeController)  # matched default
    p.write_text(text.replace("K_I = [5, 5, 5, 1, 1, 1]", "K_I = [5, 5, 5, 1, 1, 0]"))
    with pytest.raises(qv.ConfigError, match=r"controllers\.pid\.K_I"):
        qv.load_scenario(p)
