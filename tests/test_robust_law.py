"""The robust law of Sec. 3.2 (the beta term of (37)), its kernel form, and the metrics of the certificate."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import quasivel as qv
from quasivel.engine import _kernel
from quasivel.engine.structures import law_extras
from quasivel.sim import metrics as qm
from quasivel.errors import ConfigError, GainError

VEHICLES = {name: qv.load_vehicle(name) for name in qv.builtin_vehicles()}
SC3 = qv.load_scenario("case3")


# ----------------------------------------------------------------------------- an independent NumPy oracle
def _ldl_upsilon(M):
    """``M = Upsilon^-T N Upsilon^-1`` from a Cholesky factor (not the package's decomposition)."""
    Lc = np.linalg.cholesky(M)
    d = np.diag(Lc)
    L = Lc / d  # unit lower triangular: M = L diag(d^2) L^T, so Upsilon^-T = L
    return np.linalg.inv(L.T), d**2


def _sat_oracle(v, phi):
    out = np.empty_like(v)
    for i, (vi, p) in enumerate(zip(v, phi)):
        if p > 0:
            out[i] = max(-1.0, min(1.0, vi / p))
        else:
            out[i] = 0.0 if vi == 0 else (1.0 if vi > 0 else -1.0)
    return out


def robust_law_oracle(model, k_D, k_I, Lam, beta, phi, eta, nu, z, nu_d, nu_d_dot):
    """tau of (12) with pi of (13) plus ``beta_i sat(s_xi_i / phi_i)`` (Sec. 3.2), written from the paper."""
    Ups, N = _ldl_upsilon(model.M)
    Ui = np.linalg.inv(Ups)
    xi = Ui @ nu
    xi_r = Ui @ (nu_d + Lam * z)
    xi_r_dot = Ui @ (nu_d_dot + Lam * (nu_d - nu))
    s_xi = xi_r - xi
    C_xi = Ups.T @ model.coriolis(nu) @ Ups
    D_xi = Ups.T @ model.damping(nu) @ Ups
    pi = (N * xi_r_dot + C_xi @ xi_r + D_xi @ xi_r + Ups.T @ model.restoring(eta) + k_D * s_xi
          + Ups.T @ (k_I * z) + beta * _sat_oracle(s_xi, phi))
    return np.linalg.solve(Ups.T, pi), s_xi


def _case(rng, v):
    n = v.dof
    k_D, k_I, Lam = rng.uniform(0.5, 100, size=(3, n))
    beta = rng.uniform(0.0, 50.0, size=n)
    eta = rng.normal(size=n) * 0.4
    nu, z, nu_d, nu_d_dot = rng.normal(size=(4, n))
    return (k_D, k_I, Lam, beta), (eta, nu, z, nu_d, nu_d_dot)


def _kernel_tau(c, eta, nu, z, nu_d, nu_d_dot):
    n = len(nu)
    tau_cmd, tau = np.empty(n), np.empty(n)
    _kernel.law_v(np.concatenate([eta, nu, z]), nu_d, nu_d_dot, c.kernel_arrays(), law_extras(c), tau_cmd, tau,
                _kernel.initial_state(n), 1.0, getattr(c.model, "plane", None) == "vertical")
    return tau_cmd, tau


@settings(max_examples=60, deadline=None)
@given(name=st.sampled_from(sorted(VEHICLES)), seed=st.integers(0, 2**31), layer=st.booleans())
def test_robust_law_against_13_and_37_and_the_kernel(name, seed, layer):
    v = VEHICLES[name]
    rng = np.random.default_rng(seed)
    (k_D, k_I, Lam, beta), state = _case(rng, v)
    phi = rng.uniform(0.05, 2.0, size=v.dof) if layer else np.zeros(v.dof)
    c = qv.GVCController(v, k_D, k_I, Lam, beta=beta, boundary_layer=phi if layer else None)
    want, s_xi = robust_law_oracle(v, k_D, k_I, Lam, beta, phi, *state)
    sig = c(*state)
    scale = max(1.0, np.max(np.abs(want)))
    assert np.max(np.abs(sig.tau_cmd - want)) <= 1e-12 * scale
    np.testing.assert_allclose(sig.terms["robust"], beta * _sat_oracle(s_xi, phi), rtol=1e-12, atol=1e-12)
    tau_cmd, tau = _kernel_tau(c, *state)
    assert np.max(np.abs(tau_cmd - want)) <= 1e-12 * scale
    np.testing.assert_array_equal(tau, tau_cmd)  # no limits


@settings(max_examples=30, deadline=None)
@given(name=st.sampled_from(sorted(VEHICLES)), seed=st.integers(0, 2**31), layer=st.booleans())
def test_slotine_li_carries_the_robust_term_with_upsilon_identity(name, seed, layer):
    v = VEHICLES[name]
    rng = np.random.default_rng(seed)
    (k_D, k_I, Lam, beta), (eta, nu, z, nu_d, nu_d_dot) = _case(rng, v)
    phi = rng.uniform(0.05, 2.0, size=v.dof) if layer else np.zeros(v.dof)
    plain = qv.SlotineLiController(v, k_D, k_I, Lam)
    robust = qv.SlotineLiController(v, k_D, k_I, Lam, beta=beta, boundary_layer=phi)
    s = nu_d - nu + Lam * z
    want = plain(eta, nu, z, nu_d, nu_d_dot).tau_cmd + beta * _sat_oracle(s, phi)
    scale = max(1.0, np.max(np.abs(want)))
    assert np.max(np.abs(robust(eta, nu, z, nu_d, nu_d_dot).tau_cmd - want)) <= 1e-12 * scale
    assert np.max(np.abs(_kernel_tau(robust, eta, nu, z, nu_d, nu_d_dot)[0] - want)) <= 1e-12 * scale


def test_saturation_applies_after_the_robust_term():
    v = VEHICLES["underwater_250"]
    rng = np.random.default_rng(3)
    (k_D, k_I, Lam, beta), state = _case(rng, v)
    c = qv.GVCController(v, k_D, k_I, Lam, tau_max=np.full(6, 20.0), beta=beta * 10)
    sig = c(*state)
    tau_cmd, tau = _kernel_tau(c, *state)
    assert np.any(np.abs(sig.tau_cmd) > 20.0)
    np.testing.assert_allclose(tau, np.clip(sig.tau_cmd, -20, 20), rtol=1e-12, atol=1e-9)


# ----------------------------------------------------------------------------- the sign and its boundary layer
def test_boundary_layer_to_zero_approaches_the_sign():
    v = VEHICLES["underwater_250"]
    rng = np.random.default_rng(7)
    (k_D, k_I, Lam, beta), state = _case(rng, v)
    sign = qv.GVCController(v, k_D, k_I, Lam, beta=beta)
    s_xi = sign(*state).terms["s_xi"]
    assert np.all(np.abs(s_xi) > 1e-6)
    want = sign(*state).tau_cmd
    gaps = []
    for phi in (10.0, 1.0, 0.1, 1e-2, 1e-3, 1e-6):
        layer = qv.GVCController(v, k_D, k_I, Lam, beta=beta, boundary_layer=np.full(6, phi))
        gaps.append(np.max(np.abs(layer(*state).tau_cmd - want)))
        # once phi is below every |s_xi|, sat(s_xi / phi) is sgn(s_xi): the same law
        if phi < np.min(np.abs(s_xi)):
            np.testing.assert_allclose(layer(*state).tau_cmd, want, rtol=1e-12, atol=1e-9)
            np.testing.assert_allclose(_kernel_tau(layer, *state)[0], want, rtol=1e-12, atol=1e-9)
    assert gaps[0] > 1e-3 and all(b <= a + 1e-12 for a, b in zip(gaps, gaps[1:]))
    assert gaps[-1] < 1e-9


def test_sign_of_zero_is_zero():
    v = VEHICLES["underwater_250"]
    rng = np.random.default_rng(8)
    (k_D, k_I, Lam, beta), (eta, nu, z, nu_d, nu_d_dot) = _case(rng, v)
    nu = nu_d + Lam * z  # s = 0, so s_xi = 0
    plain = qv.GVCController(v, k_D, k_I, Lam)
    for phi in (None, np.zeros(6)):
        robust = qv.GVCController(v, k_D, k_I, Lam, beta=beta, boundary_layer=phi)
        sig = robust(eta, nu, z, nu_d, nu_d_dot)
        np.testing.assert_array_equal(sig.terms["robust"], np.zeros(6))
        np.testing.assert_allclose(sig.tau_cmd, plain(eta, nu, z, nu_d, nu_d_dot).tau_cmd, rtol=1e-13, atol=1e-12)
        np.testing.assert_allclose(_kernel_tau(robust, eta, nu, z, nu_d, nu_d_dot)[0],
                                   _kernel_tau(plain, eta, nu, z, nu_d, nu_d_dot)[0], rtol=1e-13, atol=1e-12)


# ----------------------------------------------------------------------------- beta = 0 is today's law, to the bit
def _with(c, **kw):
    return type(c)(c.model, c.k_D, c.k_I, c.Lambda, tau_max=c.tau_max, **kw)


def test_beta_zero_is_bit_identical_in_a_run_a_batch_and_realtime():
    base = SC3.controller
    zero = _with(base, beta=[0.0] * 6, boundary_layer=[0.1] * 6)
    r0, r1 = (qv.simulate_closed_loop(SC3.plant, c, SC3.reference, t_final=60.0, dt=1e-3) for c in (base, zero))
    for f in ("t", "eta", "nu", "z", "tau", "tau_cmd", "lyapunov"):
        np.testing.assert_array_equal(getattr(r0, f), getattr(r1, f))
    np.testing.assert_array_equal(base(r0.eta[-1], r0.nu[-1], r0.z[-1], *SC3.reference.evaluate(60.0)).tau_cmd,
                                  zero(r0.eta[-1], r0.nu[-1], r0.z[-1], *SC3.reference.evaluate(60.0)).tau_cmd)
    plants = [SC3.plant, SC3.plant.scaled(mass=0.8)]
    b0 = qv.simulate_batch(SC3, plants, controllers=[base] * 2, t_final=20.0, dt=1e-2)
    b1 = qv.simulate_batch(SC3, plants, controllers=[zero] * 2, t_final=20.0, dt=1e-2)
    np.testing.assert_array_equal(b0.final_state, b1.final_state)
    for k in b0.metrics:
        np.testing.assert_array_equal(b0.metrics[k], b1.metrics[k])
    rt0, rt1 = qv.RealTimeLaw(base, period=1e-3), qv.RealTimeLaw(zero, period=1e-3)
    rng = np.random.default_rng(0)
    for _ in range(20):
        x, nd, ndd = rng.normal(size=18), rng.normal(size=6), rng.normal(size=6)
        np.testing.assert_array_equal(rt0(x, nd, ndd), rt1(x, nd, ndd))
    # and the switch is really on when beta > 0 (the test above can fail)
    on = _with(base, beta=[1.0] * 6)
    assert not np.array_equal(qv.RealTimeLaw(on, period=1e-3)(x, nd, ndd), rt0(x, nd, ndd))
    assert base.kernel_arrays()[_kernel.law_layout(6)[9]] == 0.0 == zero.kernel_arrays()[_kernel.law_layout(6)[9]]


def test_realtime_and_batch_carry_beta(numba_single_run):
    c = _with(SC3.controller, beta=[5.0, 5.0, 5.0, 1.0, 1.0, 1.0], boundary_layer=[0.05] * 6)
    rng = np.random.default_rng(1)
    rt = qv.RealTimeLaw(c, period=1e-3)
    for _ in range(10):
        eta, nu, z = rng.normal(size=(3, 6)) * 0.3
        nd, ndd = rng.normal(size=(2, 6))
        np.testing.assert_allclose(rt(np.concatenate([eta, nu, z]), nd, ndd), c(eta, nu, z, nd, ndd).tau,
                                   rtol=1e-12, atol=1e-9)
    r = qv.simulate_closed_loop(SC3.plant, c, SC3.reference, t_final=10.0, dt=1e-2)
    b = qv.simulate_batch(SC3, [SC3.plant], controllers=[c], t_final=10.0, dt=1e-2, engine="scalar")  # to the bit
    np.testing.assert_array_equal(b.final_state[0], np.concatenate([r.eta[-1], r.nu[-1], r.z[-1]]))


# ----------------------------------------------------------------------------- gains and scenario keys
@pytest.mark.parametrize("kw, needle", [
    ({"beta": [-1.0] * 6}, "gain beta[0] = -1 must be finite and >= 0"),
    ({"beta": [1.0, np.nan, 1, 1, 1, 1]}, "gain beta[1] = nan must be finite and >= 0"),
    ({"beta": [1.0] * 5}, "gain beta must have 6 entries, got 5"),
    ({"beta": "1"}, "gain beta must be real numbers"),
    ({"beta": 1.0, "boundary_layer": [0.1, -0.1, 0.1, 0.1, 0.1, 0.1]},
     "gain boundary_layer[1] = -0.1 must be finite and >= 0"),
    ({"beta": 1.0, "boundary_layer": np.inf}, "gain boundary_layer[0] = inf must be finite"),
])
def test_robust_gains_are_checked(kw, needle):
    with pytest.raises(GainError) as exc:
        qv.GVCController(SC3.controller.model, 10, 10, 1.5, **kw)
    msg = str(exc.value)
    assert needle in msg and "\n" not in msg


def test_scenario_keys(tmp_path):
    from helpers import builtin_dict, write

    d = builtin_dict("scenarios", "case3")
    d["controller"]["beta"] = [3.0, 3.0, 3.0, 1.0, 1.0, 1.0]
    d["controller"]["boundary_layer"] = 0.02
    sc = qv.load_scenario(write(tmp_path / "s.toml", d))
    np.testing.assert_array_equal(sc.controller.beta, [3, 3, 3, 1, 1, 1])
    np.testing.assert_array_equal(sc.controller.boundary_layer, [0.02] * 6)
    assert sc.controller.gains["beta"] == [3, 3, 3, 1, 1, 1]
    d["controller"]["boundary_layer"] = -1.0
    with pytest.raises(ConfigError) as exc:
        qv.load_scenario(write(tmp_path / "bad.toml", d))
    assert "controller.boundary_layer" in str(exc.value) and "\n" not in str(exc.value)


def test_beta_and_boundary_layer_change_the_sweep_hash():
    from quasivel.studies.sweep_store import model_sha256

    base = SC3.controller
    hashes = {model_sha256(SC3, [c]) for c in (
        base, _with(base, beta=[1.0] * 6), _with(base, beta=[2.0] * 6),
        _with(base, beta=[1.0] * 6, boundary_layer=[0.1] * 6), _with(base, beta=[1.0] * 6, boundary_layer=[0.2] * 6))}
    assert len(hashes) == 5


# ----------------------------------------------------------------------------- (37) along a run
def test_37_holds_along_a_run_on_a_plant_inside_the_box():
    """L of (30) with the TRUE M decreases as (37) says wherever s_xi is outside the boundary layer.

    Along the run, exactly (tau held, nu_dot from the plant's own (1)):
    ``L_dot = -s_xi^T delta - sum_i beta_i s_xi_i sat(s_xi_i / phi_i) - s^T (D + K_D_hat) s - z^T Lambda k_I z``,
    so with ``beta_i >= |delta_i|`` (37) holds at every sample with all ``|s_xi_i| >= phi_i``, and the
    per-axis form ``-sum_i (beta_i min(1, |s_xi_i| / phi_i) - |delta_i|) |s_xi_i| - ...`` at every sample.
    """
    plant = SC3.plant.scaled(mass=0.8, linear_damping=1.2, quadratic_damping=1.2)
    model = SC3.controller.model
    k_D, k_I, Lam = SC3.controller.k_D, SC3.controller.k_I, SC3.controller.Lambda
    ref = SC3.reference
    Ups = np.asarray(model.Upsilon)
    Ui = np.linalg.inv(Ups)
    K_D_hat = Ui.T @ np.diag(k_D) @ Ui
    nu0 = np.array([-0.5, 0.4, -0.4, 0.3, -0.3, 0.3])  # an initial error on every axis

    def along(beta, phi, t_final):
        c = qv.GVCController(model, k_D, k_I, Lam, beta=beta, boundary_layer=phi)
        r = qv.simulate_closed_loop(plant, c, ref, t_final=t_final, dt=1e-3, nu0=nu0)
        nd, ndd = ref.evaluate_numpy(r.t)
        nu_t = nd - r.nu
        nu_r, nu_r_dot = nd + Lam * r.z, ndd + Lam * nu_t
        s = nu_t + Lam * r.z
        s_xi = s @ Ui.T
        K = len(r.t)
        delta, Ldot, quad = np.empty_like(s), np.empty(K), np.empty(K)
        for k in range(K):
            eta, nu = r.eta[k], r.nu[k]
            err = ((model.M - plant.M) @ nu_r_dot[k] + (model.coriolis(nu) - plant.coriolis(nu)) @ nu_r[k]
                   + (model.damping(nu) - plant.damping(nu)) @ nu_r[k] + model.restoring(eta) - plant.restoring(eta))
            delta[k] = Ups.T @ err
            nu_dot = plant.acceleration(eta, nu, r.tau[k])  # exact, not a finite difference
            Ldot[k] = s[k] @ plant.M @ (ndd[k] - nu_dot + Lam * nu_t[k]) + r.z[k] @ (k_I * nu_t[k])
            quad[k] = s[k] @ (plant.damping(nu) + K_D_hat) @ s[k] + r.z[k] @ (Lam * k_I * r.z[k])
        return s_xi, delta, Ldot, quad

    _, delta0, _, _ = along(None, None, 12.0)  # beta from a run without it, checked on the run it produces
    beta = 1.5 * np.max(np.abs(delta0), axis=0) + 1e-3
    phi = np.full(6, 1e-4)
    s_xi, delta, Ldot, quad = along(beta, phi, 12.0)
    assert np.all(beta >= np.max(np.abs(delta), axis=0)), "beta must dominate |delta_i| along the run"
    a = np.abs(s_xi)
    # the exact identity (C(nu) skew-symmetric), then the bounds
    sat = np.where(a >= phi, np.sign(s_xi), s_xi / phi)
    exact = -np.sum(s_xi * (delta + beta * sat), axis=1) - quad
    np.testing.assert_allclose(Ldot, exact, rtol=1e-9, atol=1e-9 * np.max(np.abs(exact)))
    tol = 1e-9 * (1.0 + np.abs(Ldot) + quad)
    outside = np.all(a >= phi, axis=1)
    assert outside.sum() >= 50
    bound37 = -np.sum((beta - np.abs(delta)) * a, axis=1) - quad
    assert np.all(Ldot[outside] <= bound37[outside] + tol[outside])
    per_axis = -np.sum((beta * np.minimum(1.0, a / phi) - np.abs(delta)) * a, axis=1) - quad
    assert np.all(Ldot <= per_axis + tol)
    # the check can fail: with half that beta, (37)'s bound is violated somewhere along the run
    s_xi, delta, Ldot, quad = along(0.25 * beta, phi, 3.0)
    a = np.abs(s_xi)
    outside = np.all(a >= phi, axis=1)
    bound_claimed = -np.sum((beta - np.abs(delta)) * a, axis=1) - quad  # the full beta's bound
    assert np.any(Ldot[outside] > bound_claimed[outside] + 1e-6)


# ----------------------------------------------------------------------------- the metrics of the certificate
@pytest.mark.parametrize("beta", [None, [20.0, 20.0, 20.0, 5.0, 5.0, 5.0]])
def test_new_metrics_kernel_against_numpy(beta):
    c = _with(SC3.controller, beta=beta, boundary_layer=None if beta is None else [0.01] * 6)
    c = type(c)(c.model, c.k_D, c.k_I, c.Lambda, tau_max=np.full(6, 300.0), beta=c.beta,
                boundary_layer=c.boundary_layer)
    plant = SC3.plant.scaled(mass=0.8)
    r = qv.simulate_closed_loop(plant, c, SC3.reference, t_final=25.0, dt=5e-3)
    b = qv.simulate_batch(SC3, [plant], controllers=[c], t_final=25.0, dt=5e-3)
    t_end = float(r.t[-1])
    want = {"tau_variation": qm.tau_variation(r), "max_abs_z": qm.max_abs_z(r),
            "max_abs_s_xi_last_10s": qm.max_abs_s_xi_after(r, c, t_end - 10.0)}
    for k, v in want.items():
        np.testing.assert_allclose(b.metrics[k][0], v, rtol=1e-12, atol=1e-12, err_msg=k)
    assert np.all(want["tau_variation"][1:] > 0)
    # the NumPy definitions themselves, written out once more
    tv = np.sum(np.abs(r.tau[1:] - r.tau[:-1]), axis=0) / (r.t[-1] - r.t[0])
    np.testing.assert_allclose(want["tau_variation"], tv, rtol=1e-13)
    last = r.t >= t_end - 10.0 - 1e-12
    sx = np.linalg.solve(np.asarray(c.model.Upsilon), (r.error + c.Lambda * r.z).T).T
    np.testing.assert_allclose(want["max_abs_s_xi_last_10s"], np.abs(sx[last]).max(axis=0), rtol=1e-13)


def test_sign_law_chatters_and_the_boundary_layer_trades_it():
    beta = [1000.0, 1000.0, 1000.0, 200.0, 200.0, 200.0]  # dominates the model error of this plant
    plant = SC3.plant.scaled(mass=0.8)
    runs = [_with(SC3.controller, beta=beta, boundary_layer=phi) for phi in (None, [0.05] * 6)]
    runs.insert(0, SC3.controller)
    b = qv.simulate_batch(SC3, [plant] * 3, controllers=runs, t_final=30.0, dt=2e-3)
    tv = b.metrics["tau_variation"].sum(axis=1)
    assert tv[1] > 5 * tv[2] and tv[1] > 5 * tv[0]  # the sign chatters; its boundary layer does not
    sx = b.metrics["max_abs_s_xi_last_10s"]
    assert np.all(sx[1] < sx[0]) and np.all(sx[2] <= 0.05)  # s_xi enters the layer; without beta it does not
    assert np.max(sx[0]) > 0.05


def test_summary_and_comparison_row_report_the_new_metrics():
    c = _with(SC3.controller, beta=[1.0] * 6)
    r = qv.simulate_closed_loop(SC3.plant, c, SC3.reference, t_final=12.0, dt=1e-2)
    s = qm.summary(r, c)["axes"]["u"]
    assert {"tau_variation", "max_abs_z", "max_abs_s_xi_last_10s"} <= set(s)
    row = qm.comparison_row(r, c)
    assert row["tau_variation_u"] == pytest.approx(qm.tau_variation(r)[0])
    assert row["max_abs_s_xi_last_10s_r"] == pytest.approx(qm.max_abs_s_xi_after(r, c, 2.0)[5])


def test_sweep_stores_and_reports_the_certificate_metrics(tmp_path):
    from helpers import builtin_dict, write

    from quasivel.studies import sweep as sw
    from quasivel.studies import sweep_results as swr
    from quasivel.studies.sweep_cli import write_sweep_report

    d = builtin_dict("scenarios", "case3")
    d["controller"]["beta"] = [200.0, 200.0, 200.0, 50.0, 50.0, 50.0]
    d["controller"]["boundary_layer"] = 0.05
    path = tmp_path / "s.sqlite"
    sw.run_sweep(str(write(tmp_path / "robust.toml", d)), 4, 3, "mass=0.2,damping=0.2", path, dt=0.02,
                 t_final=12.0, chunk_size=4, progress=False, controllers="gvc,slotine_li")
    t = swr.read_sweep(path)
    for m in ("tau_variation", "max_abs_s_xi_last_10s", "max_abs_z"):
        assert t.metrics[m].shape == (len(t), 6) and np.all(np.isfinite(t.metrics[m][t.status == "ok"])), m
    r = int(np.flatnonzero(t.mask("gvc", "ok"))[0])
    res = swr.rerun(path, int(t.sample[r]), "gvc")
    np.testing.assert_allclose(t.metrics["max_abs_z"][r], qm.max_abs_z(res), rtol=1e-12)
    np.testing.assert_allclose(t.metrics["tau_variation"][r], qm.tau_variation(res), rtol=1e-12)
    sc = qv.load_scenario(tmp_path / "robust.toml")
    np.testing.assert_allclose(t.metrics["max_abs_s_xi_last_10s"][r],
                               qm.max_abs_s_xi_after(res, sc.controller, 2.0), rtol=1e-12)
    md = write_sweep_report(path, tmp_path / "rep", max_runs=0).read_text()
    assert "## Convergence and chattering" in md and "| u [N/s] |" in md and "| p [rad] |" in md


def test_tune_searches_beta_when_the_scenario_has_one_and_holds_the_boundary_layer(tmp_path):
    from helpers import builtin_dict, write

    from quasivel.studies.tune import tune
    from quasivel.studies.tune_cli import write_tuned_scenario
    from quasivel.studies.tune_space import parametrization

    d = builtin_dict("scenarios", "case3")
    assert "beta" not in {g for g, _ in parametrization(qv.load_scenario("case3"), "gvc").params}
    d["controller"]["beta"] = [20.0, 20.0, 20.0, 5.0, 5.0, 5.0]
    d["controller"]["boundary_layer"] = 0.05
    d["t_final"] = 10.0
    sc = qv.load_scenario(write(tmp_path / "robust.toml", d))
    param = parametrization(sc, "gvc")
    assert {g for g, _ in param.params} == {"k_D", "k_I", "Lambda", "beta"}
    np.testing.assert_array_equal(param.fixed["boundary_layer"], [0.05] * 6)
    res = tune(sc, "gvc", maxiter=1, popsize=2, dt=0.02, seed=1)
    assert res.cost <= res.initial_cost
    tuned = qv.load_scenario(write_tuned_scenario(res, tmp_path / "tuned.toml"))
    np.testing.assert_allclose(tuned.controller.beta, res.gains["beta"], rtol=1e-12)
    np.testing.assert_array_equal(tuned.controller.boundary_layer, [0.05] * 6)


def test_run_summary_and_compare_csv_carry_the_certificate_metrics(tmp_path):
    import csv
    import json

    from helpers import builtin_dict, write

    from quasivel.studies.compare import write_comparison
    from quasivel.io.report import write_run

    d = builtin_dict("scenarios", "case3")
    d["controller"]["beta"] = [200.0, 200.0, 200.0, 50.0, 50.0, 50.0]
    d["controller"]["boundary_layer"] = 0.05
    d["t_final"], d["dt"] = 12.0, 0.01
    sc = qv.load_scenario(write(tmp_path / "robust.toml", d))
    result, _ = write_run(sc, tmp_path / "run", plots=False)
    axes = json.loads((tmp_path / "run" / "summary.json").read_text())["axes"]
    np.testing.assert_allclose([axes[a]["max_abs_s_xi_last_10s"] for a in result.labels],
                               qm.max_abs_s_xi_after(result, sc.controller, 2.0), rtol=1e-12)
    np.testing.assert_allclose([axes[a]["tau_variation"] for a in result.labels], qm.tau_variation(result), rtol=1e-12)
    write_comparison(sc, tmp_path / "cmp", names=("gvc", "slotine_li"), plots=False)
    rows = {r["controller"]: r for r in csv.DictReader(open(tmp_path / "cmp" / "metrics.csv"))}
    assert float(rows["gvc"]["tau_variation_u"]) == pytest.approx(qm.tau_variation(result)[0], rel=1e-12)
    assert all(float(rows[c]["max_abs_s_xi_last_10s_u"]) >= 0 for c in rows)
    # Slotine-Li takes the GVC gains as they are, the robust term's included
    sl = sc.controller_for("slotine_li")
    np.testing.assert_array_equal(sl.beta, sc.controller.beta)
    np.testing.assert_array_equal(sl.boundary_layer, sc.controller.boundary_layer)
