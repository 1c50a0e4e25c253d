"""The vehicle model (1)-(2): properties of M, C(nu), D(nu), g(eta), J(eta), and the kernel's copies."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import quasivel as qv
from quasivel.engine import _kernel, _kernel_plant
from quasivel.model.kinematics import J, Rzyx, Smtrx, Tzyx
from quasivel.sim.simulate import plant_arrays
import math
import warnings

from quasivel.model.dissipativity import damping_check, dissipativity_margin
from quasivel.model.vehicle import GRAVITY, coriolis_matrix, rigid_body_inertia
from quasivel.model.vehicle_file import vehicle_from_dict

VEHICLES = {name: qv.load_vehicle(name) for name in qv.builtin_vehicles()}
vel = st.floats(-5, 5, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(name=st.sampled_from(sorted(VEHICLES)), nu6=st.lists(vel, min_size=6, max_size=6))
def test_coriolis_is_skew_symmetric(name, nu6):
    v = VEHICLES[name]
    nu = np.array(nu6[: v.dof])
    C = v.coriolis(nu)
    assert np.max(np.abs(C + C.T)) <= 1e-12 * max(1.0, np.max(np.abs(C)))
    # hence C(nu) does no work: s^T C(nu) s = 0 for every s (used in the proof of Theorem 1)
    s = np.roll(nu, 1) + 0.3
    assert abs(s @ C @ s) <= 1e-9 * max(1.0, np.abs(C).max()) * (s @ s)


@settings(max_examples=100, deadline=None)
@given(name=st.sampled_from(sorted(VEHICLES)), nu6=st.lists(vel, min_size=6, max_size=6),
       v6=st.lists(vel, min_size=6, max_size=6))
def test_kernel_coriolis_and_damping_match_the_matrices(name, nu6, v6):
    veh = VEHICLES[name]
    n = veh.dof
    nu, w = np.array(nu6[:n]), np.array(v6[:n])
    out, a = np.empty(n), np.empty(n)
    _kernel.coriolis_times(veh.M.ravel(), 0, nu, 0, w, 0, out, a, n, getattr(veh, "plane", None) == "vertical")
    assert np.allclose(out, veh.coriolis(nu) @ w, rtol=1e-12, atol=1e-9)
    out[:] = 0.0
    D = np.concatenate([veh.linear_damping.ravel(), veh.quadratic_damping.ravel()])
    _kernel.add_damping_times(D, 0, D, n * n, nu, 0, w, 0, out, n)
    _kernel_plant.add_damping_terms(veh.damping_terms, nu, 0, w, 0, out)  # cross terms of a published damping
    assert np.allclose(out, veh.damping(nu) @ w, rtol=1e-12, atol=1e-9)


def test_damping_is_dissipative_for_built_in_vehicles():
    """s^T D(nu) s >= 0, which Theorem 1 needs (A_11 = Upsilon^T D Upsilon + k_D > 0), unless the
    vehicle loads with a warning (published damping, issue 8): then the load-time check says so."""
    rng = np.random.default_rng(1)
    for v in VEHICLES.values():
        if damping_check(v).message is not None:
            continue  # test_published_damping_warning_names_the_region checks the region
        for _ in range(200):
            nu, s = rng.normal(size=(2, v.dof)) * 2
            assert s @ v.damping(nu) @ s >= -1e-12


def test_rigid_body_inertia_matches_fossen():
    m, r_g = 10.0, np.array([0.1, -0.2, 0.3])
    I_g = np.array([[2.0, 0.1, 0.0], [0.1, 3.0, 0.2], [0.0, 0.2, 4.0]])
    M = rigid_body_inertia(m, I_g, r_g, 6)
    assert np.allclose(M, M.T)
    assert np.all(np.linalg.eigvalsh(M) > 0)
    # parallel-axis theorem: I_o = I_g - m S(r_g)^2 = I_g + m (|r|^2 I - r r^T)
    assert np.allclose(M[3:, 3:], I_g + m * (r_g @ r_g * np.eye(3) - np.outer(r_g, r_g)))
    assert M[0, 4] == pytest.approx(m * r_g[2]) and M[1, 3] == pytest.approx(-m * r_g[2])
    # 3 DOF: rows/cols (u, v, r) of the 6-DOF matrix, Fossen (2011) eq. (7.12)
    M3 = rigid_body_inertia(m, 4.0, r_g, 3)
    xg, yg = r_g[:2]
    assert np.allclose(M3, [[m, 0, -m * yg], [0, m, m * xg], [-m * yg, m * xg, 4.0 + m * (xg**2 + yg**2)]])


def test_3dof_model_is_the_planar_restriction_of_6dof():
    """C and g of a 3-DOF vehicle equal the 6-DOF ones at w = p = q = 0, phi = theta = 0."""
    rng = np.random.default_rng(2)
    A = rng.normal(size=(6, 6))
    MA6 = A @ A.T + 6 * np.eye(6)
    idx = [0, 1, 5]
    kw = dict(mass=20.0, r_g=[0.05, 0.02, 0.1], linear_damping=np.eye(6), quadratic_damping=np.zeros(6))
    v6 = qv.Vehicle(dof=6, inertia=np.diag([1.0, 2.0, 3.0]), added_mass=MA6, **kw)
    kw.update(linear_damping=np.eye(3), quadratic_damping=np.zeros(3))
    v3 = qv.Vehicle(dof=3, inertia=3.0, added_mass=MA6[np.ix_(idx, idx)], **kw)
    assert np.allclose(v3.M, v6.M[np.ix_(idx, idx)])
    for _ in range(20):
        nu3 = rng.normal(size=3)
        nu6 = np.zeros(6)
        nu6[idx] = nu3
        assert np.allclose(v3.coriolis(nu3), v6.coriolis(nu6)[np.ix_(idx, idx)], atol=1e-12)
        psi = rng.normal()
        assert np.allclose(J([0, 0, psi]), J([0, 0, 0, 0, 0, psi])[np.ix_(idx, idx)])
        assert np.allclose(v6.restoring([0, 0, 0, 0, 0, psi])[idx], 0.0)


def test_restoring_forces():
    v = qv.Vehicle(dof=6, mass=10.0, inertia=[1, 1, 1], added_mass=np.zeros(6), linear_damping=np.ones(6), quadratic_damping=np.zeros(6),
                   r_g=[0, 0, 0.1], r_b=[0, 0, -0.1], weight=98.1, buoyancy=100.0)
    g0 = v.restoring(np.zeros(6))
    assert np.allclose(g0, [0, 0, -(98.1 - 100.0), 0, 0, 0])  # net buoyancy pushes up (-z)
    # a small roll is opposed by a moment proportional to the metacentric height (z_g W - z_b B)
    phi = 0.01
    g = v.restoring([0, 0, 0, phi, 0, 0])
    assert g[3] == pytest.approx((0.1 * 98.1 + 0.1 * 100.0) * np.sin(phi), rel=1e-6)


@settings(max_examples=100, deadline=None)
@given(angles=st.lists(st.floats(-1.4, 1.4), min_size=3, max_size=3))
def test_rotation_is_orthonormal_and_T_inverts_angular_rates(angles):
    phi, theta, psi = angles
    R = Rzyx(phi, theta, psi)
    assert np.allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)
    assert np.allclose(Smtrx([1, 2, 3]) @ [4, 5, 6], np.cross([1, 2, 3], [4, 5, 6]))
    # Tzyx maps body rates to Euler-angle rates: check against a finite difference of R
    pqr = np.array([0.3, -0.2, 0.1])
    h = 1e-6
    dTheta = Tzyx(phi, theta) @ pqr
    Rdot = (Rzyx(*(np.array(angles) + h * dTheta)) - R) / h
    assert np.allclose(Rdot, R @ Smtrx(pqr), atol=1e-4)


@settings(max_examples=60, deadline=None)
@given(name=st.sampled_from(sorted(VEHICLES)), seed=st.integers(0, 2**31))
def test_kernel_derivatives_match_numpy_model(name, seed):
    v = VEHICLES[name]
    n = v.dof
    rng = np.random.default_rng(seed)
    x = rng.normal(size=3 * n) * 0.5
    if n == 6:
        x[4] = np.clip(x[4], -1.4, 1.4)  # pitch away from +-90 deg (test_kernel_reports_the_pitch_singularity)
    tau = rng.normal(size=n) * 10
    ref = qv.paper39(n)
    dx = np.empty(3 * n)
    t = 3.7
    assert _kernel.derivatives(x, tau, ref(t), plant_arrays(v), dx) == _kernel.OK
    eta, nu = x[:n], x[n : 2 * n]
    assert np.allclose(dx[:n], J(eta) @ nu, rtol=1e-12, atol=1e-12)
    assert np.allclose(dx[n : 2 * n], v.acceleration(eta, nu, tau), rtol=1e-10, atol=1e-10)
    assert np.allclose(dx[2 * n :], ref(t) - nu, rtol=1e-14, atol=1e-14)


def test_kernel_reports_the_pitch_singularity():
    v = VEHICLES["underwater_250"]
    x = np.zeros(18)
    x[4] = np.pi / 2
    st_ = _kernel.derivatives(x, np.zeros(6), np.zeros(6), plant_arrays(v), np.empty(18))
    assert st_ == _kernel.SINGULAR
    with pytest.raises(ValueError, match="singular"):
        Tzyx(0.0, np.pi / 2)


# --------------------------------------------------------------------------- weight and buoyancy follow the mass
# issue 7, item 8: scaled(mass=f) used to keep the old weight (case3 at f = 0.8: W - m g = 490 N)
def test_scaled_mass_derives_the_weight_again_and_keeps_a_given_buoyancy():
    v = qv.load_vehicle("underwater_250")
    assert v.weight_derived and not v.buoyancy_derived
    for f in (0.5, 0.8, 1.2):
        for w in (v.scaled(mass=f), v.replace(mass=f * v.mass)):
            assert w.weight == pytest.approx(w.mass * GRAVITY, rel=1e-15)
            assert w.mass == pytest.approx(f * v.mass, rel=1e-15)
            assert w.buoyancy == v.buoyancy  # rho g V of the hull: not a function of the mass
            assert w.weight_derived


def test_neutrally_buoyant_vehicle_stays_neutrally_buoyant():
    v = qv.load_vehicle("airship_as500")
    assert v.weight == v.buoyancy and v.buoyancy_derived
    w = v.scaled(mass=0.5)
    assert w.weight == w.buoyancy == pytest.approx(0.5 * v.weight, rel=1e-15)
    np.testing.assert_allclose(w.restoring(np.zeros(6))[:3], 0.0, atol=1e-12)  # no net heave force
    # a buoyancy given in the call is kept, and from then on
    lifted = v.replace(buoyancy=1.1 * v.buoyancy).scaled(mass=0.9)
    assert lifted.buoyancy == pytest.approx(1.1 * v.buoyancy) and not lifted.buoyancy_derived
    assert lifted.weight == pytest.approx(0.9 * v.weight)


def test_a_given_weight_does_not_silently_survive_a_new_mass():
    v = qv.load_vehicle("underwater_250").replace(weight=2400.0)  # W given: ballast, say
    assert not v.weight_derived
    with pytest.raises(qv.ConfigError) as info:
        v.scaled(mass=0.8)
    assert info.value.key == "weight" and "2400" in str(info.value) and "weight=" in str(info.value)
    with pytest.raises(qv.ConfigError, match="weight"):
        v.replace(mass=200.0)
    assert v.scaled(mass=0.8, weight=0.8).weight == pytest.approx(1920.0)  # said what it becomes
    assert v.replace(mass=200.0, weight=None).weight == pytest.approx(200.0 * GRAVITY)
    assert v.scaled(added_mass=1.1).weight == 2400.0  # no new mass: W is kept


def test_uncertainty_draw_of_mass_moves_a_derived_buoyancy_as_scaled_does():
    """The `mass` range changes m and W by one factor; a derived B = W follows W as in Vehicle.scaled
    (docs/sweeps.md; issue 11: the case-2 box keeps the airship neutrally buoyant)."""
    from quasivel.model.uncertainty import Range, UncertaintySpec

    v = qv.load_vehicle("airship_as500")
    p, params, status = UncertaintySpec(mass=Range(0.3)).sample(v, np.random.default_rng(3))
    assert status == "ok" and params["mass"] != 1.0
    assert p.weight == pytest.approx(v.weight * params["mass"]) and p.buoyancy == p.weight
    assert p.buoyancy == pytest.approx(v.scaled(mass=params["mass"]).buoyancy)


def test_readme_batch_example_plants_have_weight_m_g():
    """The README's `sc.plant.scaled(mass=f, added_mass=f)` on case3 keeps W = m g for every f."""
    sc = qv.load_scenario("case3")
    for f in (0.8, 0.9, 1.0, 1.1, 1.2):
        p = sc.plant.scaled(mass=f, added_mass=f)
        assert abs(p.weight - p.mass * GRAVITY) < 1e-9 * p.weight


# --------------------------------------------------------------------------- currents (Fossen 2011, eq. 10.1)
def _random_vehicle(seed, dof=6, **kw):
    rng = np.random.default_rng(seed)
    n = dof
    A, L = rng.normal(size=(2, n, n))
    I = rng.normal(size=(3, 3))
    base = dict(dof=n, mass=30.0, inertia=I @ I.T + np.eye(3) if n == 6 else 2.0, added_mass=A @ A.T + n * np.eye(n),
                linear_damping=L @ L.T + np.eye(n), quadratic_damping=np.abs(rng.normal(size=n)),
                r_g=rng.normal(size=3) * 0.05, r_b=[0.0, 0.0, -0.05], buoyancy=310.0)
    return qv.Vehicle(**{**base, **kw})


def test_without_a_current_the_acceleration_is_bit_for_bit_model_1():
    rng = np.random.default_rng(4)
    for n in (6, 3):
        v = _random_vehicle(n, dof=n)
        for _ in range(10):
            eta, nu, tau = rng.normal(size=(3, n))
            rhs = tau - (coriolis_matrix(v.M, nu) + v.damping(nu)) @ nu - v.restoring(eta)
            np.testing.assert_array_equal(v.acceleration(eta, nu, tau), v.M_inv @ rhs)
            # a zero current is the same model up to rounding (C = C_RB + C_A is linear in M)
            np.testing.assert_allclose(v.acceleration(eta, nu, tau, np.zeros(n), np.zeros(n)),
                                       v.acceleration(eta, nu, tau), rtol=1e-11, atol=1e-12)


@pytest.mark.parametrize("n", [6, 3])
def test_current_acceleration_satisfies_fossen_10_1(n):
    """M_RB nu_dot + C_RB(nu) nu + M_A nu_r_dot + C_A(nu_r) nu_r + D(nu_r) nu_r + g(eta) = tau,
    written out with C_RB and C_A from Thm 3.2 (Smtrx here, not the package's coriolis_matrix)."""
    v = _random_vehicle(7, dof=n)
    M_A = 0.5 * (v.added_mass + v.added_mass.T)

    def C(M, x):  # Fossen (2011) Thm 3.2, or its (u, v, r) restriction
        if n == 6:
            return _C6(M, x)
        idx = [0, 1, 5]
        x6, M6 = np.zeros(6), np.zeros((6, 6))
        x6[idx] = x
        M6[np.ix_(idx, idx)] = M
        return _C6(M6, x6)[np.ix_(idx, idx)]

    rng = np.random.default_rng(8)
    for _ in range(10):
        eta, nu, tau, nu_c, nu_c_dot = rng.normal(size=(5, n))
        nu_dot = v.acceleration(eta, nu, tau, nu_c, nu_c_dot)
        nu_r = nu - nu_c
        lhs = (v.M_RB @ nu_dot + C(v.M_RB, nu) @ nu + M_A @ (nu_dot - nu_c_dot) + C(M_A, nu_r) @ nu_r
               + v.damping(nu_r) @ nu_r + v.restoring(eta))
        np.testing.assert_allclose(lhs, tau, rtol=1e-10, atol=1e-10)


def _C6(M, nu):
    a1 = M[:3] @ nu
    a2 = M[3:] @ nu
    return np.block([[np.zeros((3, 3)), -Smtrx(a1)], [-Smtrx(a1), -Smtrx(a2)]])


def test_a_neutral_vehicle_drifts_with_a_constant_current():
    """Irrotational constant current, nu = nu_c, r_g = r_b = 0, W = B, tau = 0: no force, nu_dot = 0,
    although M_A couples the axes and D(nu) != 0 (a planted sign of nu_r in C_A or D fails here)."""
    v = _random_vehicle(9, r_g=np.zeros(3), r_b=np.zeros(3), buoyancy=None)
    nu_c = np.array([0.3, -0.2, 0.1, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(v.acceleration(np.zeros(6), nu_c, np.zeros(6), nu_c, np.zeros(6)), 0.0, atol=1e-13)
    assert np.linalg.norm(v.acceleration(np.zeros(6), nu_c, np.zeros(6))) > 1e-3  # without the current it is not


# --------------------------------------------------------------------------- damping terms and dissipativity
# CyberShip II as published (Skjetne, Smogeli & Fossen 2004): every coefficient in the sense of D (minus Fossen's)
CS2_PUBLISHED = dict(
    dof=3, mass=23.8, inertia=1.7096392, r_g=[0.046, 0.0, 0.0], added_mass=[2.0, 10.0, 1.0],
    linear_damping=[[0.72253, 0.0, 0.0], [0.0, 0.88965, 7.25], [0.0, -0.0313, 1.9]],
    quadratic_damping=[[1.32742, 0.0, 0.0], [0.0, 36.47287, 0.0], [0.0, 0.0, 0.75]],
    damping_terms=[dict(row="v", column="v", by="r", power=1, value=0.805),
                   dict(row="v", column="r", by="v", power=1, value=0.845),
                   dict(row="v", column="r", by="r", power=1, value=3.45),
                   dict(row="r", column="v", by="v", power=1, value=-3.95645),
                   dict(row="r", column="v", by="r", power=1, value=-0.13),
                   dict(row="r", column="r", by="v", power=1, value=-0.08),
                   dict(row="u", column="u", by="u", power=2, value=5.86643)])


def _load_warned(d, source="cs2.toml"):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        v = vehicle_from_dict(d, source=source)
    return v, [str(w.message) for w in caught]


def test_damping_terms_give_the_published_forces():
    v, _ = _load_warned(CS2_PUBLISHED)
    u, vv, r = 0.4, -0.3, 0.2
    Y = -(-0.88965 * vv - 7.25 * r - 36.47287 * abs(vv) * vv - 0.805 * abs(r) * vv - 0.845 * abs(vv) * r
          - 3.45 * abs(r) * r)
    N = -(0.0313 * vv - 1.9 * r + 3.95645 * abs(vv) * vv + 0.13 * abs(r) * vv + 0.08 * abs(vv) * r - 0.75 * abs(r) * r)
    X = -(-0.72253 * u - 1.32742 * abs(u) * u - 5.86643 * u**3)
    # D(nu) nu is minus Fossen's damping force: Y = Y_v v + Y_r r + Y_|v|v |v| v + ... (Skjetne et al. 2004)
    np.testing.assert_allclose(v.damping([u, vv, r]) @ [u, vv, r], [X, Y, N], rtol=1e-13)


def test_published_damping_warning_names_the_region():
    v, msgs = _load_warned(CS2_PUBLISHED)
    assert len(msgs) == 1 and msgs[0].startswith("cs2.toml: key 'damping': the damping is not dissipative")
    assert "|r|" in msgs[0] and "|v|" in msgs[0] and "\n" not in msgs[0]
    check = damping_check(v)
    # an independent search: random velocities in the box, symmetric part's eigenvalues
    rng = np.random.default_rng(11)
    nu = rng.uniform(-2, 2, size=(20000, 3))
    lam = np.array([np.linalg.eigvalsh(0.5 * (D + D.T))[0] for D in (v.damping(x) for x in nu)])
    assert lam.min() < 0 and check.min_eigenvalue <= lam.min() + 1e-12  # the grid finds the worst (at u = 0)
    failing = np.abs(nu[lam < -1e-9])
    step = 2.0 / 40  # grid spacing
    for lab, k in (("v", 1), ("r", 2)):
        lo, hi = check.region[lab]
        assert failing[:, k].min() >= lo - step and failing[:, k].max() <= hi + step
    # a dissipative damping loads silently; a negative diagonal entry is still refused
    d = dict(CS2_PUBLISHED, damping_terms=[], linear_damping=[0.72253, 0.88965, 1.9])
    assert _load_warned(d)[1] == []
    with pytest.raises(qv.ConfigError, match="positive semi-definite"):
        vehicle_from_dict(dict(d, linear_damping=[0.7, -0.9, 1.9]), source="x.toml")


def test_dissipativity_margin_is_the_smallest_eigenvalue_on_the_box():
    v, _ = _load_warned(CS2_PUBLISHED)
    k_D = np.array([2.0, 3.0, 4.0])
    box = np.array([[0.0, 1.0], [-0.3, 0.3], [-0.6, 0.6]])
    margin, where = dissipativity_margin(v, v.Upsilon, k_D, box)
    assert np.all(box[:, 0] <= where) and np.all(where <= box[:, 1])

    def lam(x):
        A = v.Upsilon.T @ v.damping(x) @ v.Upsilon + np.diag(k_D)
        return np.linalg.eigvalsh(0.5 * (A + A.T))[0]

    assert lam(where) == pytest.approx(margin, rel=1e-12)
    rng = np.random.default_rng(12)
    brute = min(lam(x) for x in rng.uniform(box[:, 0], box[:, 1], size=(5000, 3)))
    assert margin <= brute + 1e-3 * abs(brute)
    # the theorem's condition fails with small gains, and the margin says so
    small, _ = dissipativity_margin(v, v.Upsilon, np.full(3, 0.1), box)
    assert small < 0 < margin


def test_quadratic_factor_scales_every_speed_dependent_term():
    v, _ = _load_warned(CS2_PUBLISHED)
    w = v.scaled(linear_damping=1.3, quadratic_damping=1.3)
    for nu in ([0.3, -0.2, 0.5], [1.5, 0.4, -1.0]):
        np.testing.assert_allclose(w.damping(nu), 1.3 * v.damping(nu), rtol=1e-14)
    q = v.scaled(quadratic_damping=2.0)
    np.testing.assert_array_equal(q.damping(np.zeros(3)), v.damping(np.zeros(3)))
    np.testing.assert_allclose(q.damping_terms[:, 4], 2.0 * v.damping_terms[:, 4], rtol=0)


def test_bad_damping_terms_are_one_line_errors():
    for bad, key, words in ((dict(row="w"), "damping_terms[0].row", "u, v, r"),
                            (dict(power=3), "damping_terms", "power must be 1 or 2"),
                            (dict(power=1.0), "damping_terms[0].power", "integer")):
        d = dict(CS2_PUBLISHED, damping_terms=[{**CS2_PUBLISHED["damping_terms"][0], **bad}])
        with pytest.raises(qv.ConfigError) as e:
            vehicle_from_dict(d, source="cs2.toml")
        assert str(e.value).startswith(f"cs2.toml: key '{key}': ") and words in str(e.value), str(e.value)


def test_sweep_identity_serialises_the_new_parameters():
    import json

    from quasivel.studies.sweep_store import _canonical
    from quasivel.model.thrusters import Thruster

    v = qv.load_vehicle("underwater_250")
    doc = _canonical(v)
    assert "thrusters" not in doc and "damping_terms" not in doc and "plane" not in doc  # hashes unchanged
    t = Thruster(position=[0.1, 0, 0], direction=[0, 1, 0], f_min=-1, f_max=1)
    cs2, _ = _load_warned(dict(CS2_PUBLISHED, thrusters=[
        dict(position=[0.5, 0, 0], direction=[0, 1, 0], f_min=-1, f_max=1),
        dict(position=[-0.5, 0.1, 0], direction=[1, 0, 0], f_min=-1, f_max=1),
        dict(position=[-0.5, -0.1, 0], direction=[1, 0, 0], f_min=-1, f_max=1, rate_limit=math.inf)]))
    doc = json.loads(json.dumps(_canonical(cs2)))
    assert len(doc["thrusters"]) == 3 and len(doc["damping_terms"]) == 7
    assert _canonical(cs2.replace(thrusters=cs2.thrusters[:2] + (t,)))["thrusters"] != doc["thrusters"]



def test_the_damping_warning_is_one_line_on_the_command_line(tmp_path):
    from click.testing import CliRunner

    from quasivel.cli import main
    from quasivel.model.dissipativity import DampingWarning

    text = """dof = 3
mass = 23.8
inertia = 1.7096392
added_mass = [2.0, 10.0, 1.0]
linear_damping = [[0.72253, 0.0, 0.0], [0.0, 0.88965, 7.25], [0.0, -0.0313, 1.9]]
quadratic_damping = [1.32742, 36.47287, 0.75]
"""
    path = tmp_path / "cs2.toml"
    path.write_text(text)
    with pytest.warns(DampingWarning, match="cs2.toml: key 'damping': the damping is not dissipative"):
        qv.load_vehicle(str(path))
    r = CliRunner().invoke(main, ["show", str(path)])
    assert r.exit_code == 0, r.output
    warned = [line for line in r.stderr.splitlines() if line.startswith("quasivel: warning: ")]
    assert len(warned) == 1 and "|v|" in warned[0] and "|r|" in warned[0] and "UserWarning" not in r.stderr
