"""The fixed-step RK4 closed loop against closed forms and against solve_ivp (DOP853)."""

import numpy as np
import pytest
from scipy.linalg import expm

import quasivel as qv

# a 6-DOF vehicle with a diagonal M and linear damping only: pure surge stays pure surge
m, X_udot, d = 100.0, 20.0, 15.0  # kg, kg, N s/m
SURGE = qv.Vehicle(dof=6, mass=m, inertia=[10, 20, 30], added_mass=[X_udot, 30, 40, 1, 2, 3],
                   linear_damping=[d, 10, 10, 5, 5, 5], name="surge")
k_D, k_I, Lam, u_d = 8.0, 6.0, 0.7, 1.5
CTRL = qv.GVCController(SURGE, [k_D] * 6, [k_I] * 6, [Lam] * 6)
REF = qv.constant([u_d, 0, 0, 0, 0, 0])


def _closed_loop_matrix():
    """Error dynamics of surge: m' e_dot = -(m' Lambda + d + k_D) e - ((d + k_D) Lambda + k_I) z, z_dot = e."""
    mp = m + X_udot
    return np.array([[-(mp * Lam + d + k_D) / mp, -((d + k_D) * Lam + k_I) / mp], [1.0, 0.0]])


def test_surge_matches_the_continuous_closed_form():
    """With continuous control the error solves a linear 2nd-order ODE: e(t) = e0 (s1 e^{s1 t} - s2 e^{s2 t})/(s1 - s2)."""
    A = _closed_loop_matrix()
    s1, s2 = np.linalg.eigvals(A)
    r = qv.simulate_ivp(SURGE, CTRL, REF, t_final=10.0, dt=0.1, zoh=False)
    e_exact = np.real(u_d * (s1 * np.exp(s1 * r.t) - s2 * np.exp(s2 * r.t)) / (s1 - s2))
    assert np.max(np.abs(r.error[:, 0] - e_exact)) < 1e-9
    assert np.max(np.abs(r.nu[:, 1:])) < 1e-12  # no coupling into the other axes


@pytest.mark.parametrize("dt", [0.05, 0.01])
def test_surge_matches_the_exact_zero_order_hold_solution(dt):
    """RK4 with the control held over each step vs the exact sampled-data map exp([[A, B], [0, 0]] dt)."""
    mp = m + X_udot
    # plant x = [u, z]: u_dot = (tau - d u)/m', z_dot = u_d - u; tau_k = K x_k + tau_ff
    Ap = np.array([[-d / mp, 0.0], [-1.0, 0.0]])
    Bp = np.array([[1.0 / mp, 0.0], [0.0, 1.0]])  # inputs [tau, u_d]
    K = np.array([-(mp * Lam + k_D), d * Lam + k_D * Lam + k_I])  # tau = K [u, z] + ff, with u_d_dot = 0
    ff = (mp * Lam + d + k_D) * u_d
    big = np.zeros((4, 4))
    big[:2, :2], big[:2, 2:] = Ap, Bp
    Phi = expm(big * dt)
    steps = round(5.0 / dt)
    x = np.zeros(2)
    us = [0.0]
    for _ in range(steps):
        tau = K @ x + ff
        x = Phi[:2, :2] @ x + Phi[:2, 2:] @ np.array([tau, u_d])
        us.append(x[0])
    r = qv.simulate(SURGE, CTRL, REF, t_final=5.0, dt=dt)
    assert np.max(np.abs(r.nu[:, 0] - np.array(us))) < 1e-5 * dt**3  # RK4 error is O(dt^4)


def test_rk4_converges_with_order_four_on_a_coupled_closed_loop():
    """Case 3's coupled plant and law, control held over 0.2 s, RK4 steps refined inside each hold period.

    The quadratic damping is removed: |nu| nu is only C^1 where a velocity crosses zero, and RK4's
    fourth order needs a smooth right-hand side.
    """
    sc = qv.load_scenario("case3")
    plant = sc.plant.replace(quadratic_damping=np.zeros(6))
    ctrl = qv.GVCController(plant, sc.controller.k_D, sc.controller.k_I, sc.controller.Lambda)
    T, hold = 2.0, 0.2
    ref = qv.simulate_ivp(plant, ctrl, sc.reference, t_final=T, dt=hold, rtol=1e-13, atol=1e-13)
    errs = []
    dts = [hold, hold / 2, hold / 4, hold / 8]
    for dt in dts:
        r = qv.simulate(plant, ctrl, sc.reference, dt=dt, t_final=T, control_period=hold)
        x = np.concatenate([r.eta[-1], r.nu[-1], r.z[-1]])
        x_ref = np.concatenate([ref.eta[-1], ref.nu[-1], ref.z[-1]])
        errs.append(np.max(np.abs(x - x_ref)))
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(orders > 3.6) and np.all(orders < 4.6), (errs, orders)


@pytest.mark.parametrize("name", ["case1", "case3"])
def test_kernel_equals_the_solve_ivp_path(name):
    """Compiled RK4 (law (28)) vs solve_ivp with the literal law (13) and the NumPy model, same hold."""
    sc = qv.load_scenario(name)
    dt = 0.005
    r = sc.simulate(dt=dt, t_final=1.0)
    ref = qv.simulate_ivp(sc.plant, sc.controller, sc.reference, t_final=1.0, dt=dt)
    assert np.max(np.abs(r.nu - ref.nu)) < 1e-8
    assert np.max(np.abs(r.tau - ref.tau)) < 1e-6 * max(1.0, np.max(np.abs(ref.tau)))


def test_control_period_and_decimation():
    sc = qv.load_scenario("case3")
    full = sc.simulate(dt=0.01, t_final=2.0)
    dec = sc.simulate(dt=0.01, t_final=2.0, log_every=10)
    assert len(dec.t) == 21 and np.allclose(dec.t, np.arange(21) * 0.1)
    assert np.array_equal(dec.nu, full.nu[::10])
    held = sc.simulate(dt=0.01, t_final=2.0, control_period=0.05)
    # the control is piecewise constant over 5 steps
    assert np.all(held.tau[1:5] == held.tau[0]) and not np.allclose(held.tau[5], held.tau[0])
    with pytest.raises(qv.ConfigError, match="control_period"):
        sc.simulate(dt=0.01, t_final=2.0, control_period=0.015)


# --------------------------------------------------------------------------- the pitch singularity: one rule
PITCH_MARGIN = qv.model.kinematics.PITCH_SINGULARITY_MARGIN  # |cos theta| below which every path stops
SC3 = qv.load_scenario("case3")
PITCH_UP = qv.constant([0, 0, 0, 0, 0.5, 0])  # q_d = 0.5 rad/s: the vehicle pitches up through 90 deg


def _eta0(theta_deg):
    return [0, 0, 0, 0, np.radians(theta_deg), 0]


def test_one_constant_for_the_pitch_singularity():
    """theta within 0.57 deg of +-90 deg (|tan theta| > 100); Tzyx, the kernel and the checks share it."""
    from quasivel.engine import _kernel
    from quasivel.sim.simulate import plant_arrays

    assert PITCH_MARGIN == pytest.approx(1e-2)
    p = plant_arrays(SC3.plant)
    for theta, singular in ((89.71, True), (-89.71, True), (89.0, False)):
        x = np.zeros(18)
        x[4] = np.radians(theta)
        status = _kernel.derivatives(x, np.zeros(6), np.zeros(6), p, np.empty(18))
        assert status == (_kernel.SINGULAR if singular else _kernel.OK), theta
        if singular:
            with pytest.raises(ValueError, match="singular"):
                qv.model.kinematics.Tzyx(0.0, x[4])
        else:
            qv.model.kinematics.Tzyx(0.0, x[4])


@pytest.mark.parametrize("theta0", [89.71, -89.71, 90.0])
def test_an_initial_pitch_inside_the_margin_is_refused_by_every_path(theta0):
    """Before issue 7 simulate accepted 89.71 deg (|cos| = 5e-3) and the kernel stopped one step later."""
    assert abs(np.cos(np.radians(theta0))) < 1e-2  # inside the margin
    kw = dict(dt=0.01, t_final=0.1, eta0=_eta0(theta0))
    for run in (lambda: qv.simulate(SC3.plant, SC3.controller, PITCH_UP, **kw),
                lambda: qv.simulate_batch(plants=[SC3.plant], controllers=[SC3.controller], reference=PITCH_UP, **kw),
                lambda: qv.simulate_ivp(SC3.plant, SC3.controller, PITCH_UP, **kw)):
        with pytest.raises(qv.ConfigError, match=r"key 'eta0'.*singularity") as info:
            run()
        assert "\n" not in str(info.value)


def test_an_initial_pitch_just_outside_the_margin_runs_on_every_path():
    kw = dict(dt=0.01, t_final=0.1, eta0=_eta0(89.0))
    hold = qv.constant([0, 0, 0, 0, 0, 0])
    assert qv.simulate(SC3.plant, SC3.controller, hold, **kw).t[-1] == pytest.approx(0.1)
    assert qv.simulate_batch(plants=[SC3.plant], controllers=[SC3.controller], reference=hold, **kw).status[0] == "ok"
    assert qv.simulate_ivp(SC3.plant, SC3.controller, hold, **kw).t[-1] == pytest.approx(0.1)


@pytest.mark.parametrize("zoh", [True, False])
def test_pitching_through_90_degrees_stops_the_kernel_the_batch_and_solve_ivp_alike(zoh):
    """The same rule in the three paths: a stop within one step of each other, at the margin, same error."""
    dt = 0.01
    kw = dict(dt=dt, t_final=2.0, eta0=_eta0(80.0))
    with pytest.raises(qv.SimulationError) as k_info:
        qv.simulate(SC3.plant, SC3.controller, PITCH_UP, **kw)
    with pytest.raises(qv.SimulationError) as i_info:
        qv.simulate_ivp(SC3.plant, SC3.controller, PITCH_UP, zoh=zoh, **kw)
    b = qv.simulate_batch(plants=[SC3.plant], controllers=[SC3.controller], reference=PITCH_UP, **kw)
    k, i = k_info.value, i_info.value
    for exc in (k, i):
        assert exc.quantity == "eta[4] (theta)" and "singularity" in str(exc) and "\n" not in str(exc)
        assert str(exc).startswith(f"simulation stopped at t = {exc.time:.6g} s: pitch theta")
        theta = exc.partial.eta[:, 4]
        # every kept sample is outside the margin, the last one within a step's pitch change of it
        assert np.all(np.abs(np.cos(theta)) >= PITCH_MARGIN)
        assert np.cos(theta[-1]) < PITCH_MARGIN + 0.6 * dt * 1.5
        assert exc.partial.t[-1] <= exc.time < exc.partial.t[-1] + 1.5 * dt
    assert 0.2 < k.time < 2.0
    assert b.status[0] == "singular" and b.stopped_at[0] == k.time and b.quantity[0] == k.quantity
    if zoh:
        assert abs(i.time - k.time) <= dt + 1e-12
        np.testing.assert_allclose(i.partial.eta[:, 4], k.partial.eta[: len(i.partial.t), 4], atol=1e-6)
    else:  # continuous control: the same crossing, up to the hold's effect
        assert abs(i.time - k.time) <= 3 * dt
