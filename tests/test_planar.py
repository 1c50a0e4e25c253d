"""The vertical plane and the restriction of a 6-DOF vehicle to a plane (issue 8, point 5).

The restriction's M, C(nu) nu, D(nu) nu, g(eta) and J(eta) nu must equal the 6-DOF ones with the
other velocities (and angles) zero; the vertical-plane C is the 6-DOF C at v = p = r = 0, which is
the NEGATIVE of the horizontal 3-DOF formula.
"""

import math

import numpy as np
import pytest

from quasivel.errors import ConfigError
from quasivel.model.kinematics import J, J_vertical
from quasivel.model.thrusters import Thruster
from quasivel.model.vehicle import Vehicle, coriolis_matrix
from quasivel.model.vehicle_file import vehicle_from_dict

PLANES = {"horizontal": [0, 1, 5], "vertical": [0, 2, 4]}


def _random_6dof(seed):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(6, 6))
    I = rng.normal(size=(3, 3))
    L = rng.normal(size=(6, 6))
    terms = [[1, 1, 5, 1, 0.8], [1, 5, 5, 1, 0.3], [5, 1, 1, 1, -0.1], [0, 0, 0, 2, 5.9],  # in the plane u, v, r
             [2, 2, 4, 1, 0.7], [4, 2, 2, 2, 0.2],  # in u, w, q
             [1, 1, 3, 1, 0.5], [3, 3, 1, 2, 0.4]]  # involve p: in no plane
    ts = []
    for _ in range(8):
        d = rng.normal(size=3)
        ts.append(Thruster(position=rng.normal(size=3) * 0.3, direction=d / np.linalg.norm(d), f_min=-40, f_max=50))
    return Vehicle(dof=6, mass=13.5 + rng.uniform(), inertia=I @ I.T + np.eye(3), added_mass=A @ A.T + 6 * np.eye(6),
                   linear_damping=L @ L.T + np.eye(6), quadratic_damping=np.abs(rng.normal(size=(6, 6))),
                   r_g=rng.normal(size=3) * 0.05, r_b=rng.normal(size=3) * 0.05, weight=130.0, buoyancy=134.0,
                   tau_max=np.full(6, 80.0), damping_terms=terms, thrusters=tuple(ts))


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("plane", ["horizontal", "vertical"])
def test_planar_restriction_equals_6dof_with_the_other_velocities_zero(plane, seed):
    v6 = _random_6dof(seed)
    idx = PLANES[plane]
    v3 = v6.planar(plane)
    assert v3.dof == 3 and v3.plane == plane
    assert v3.labels == tuple(("u", "v", "w", "p", "q", "r")[i] for i in idx)
    np.testing.assert_allclose(v3.M, v6.M[np.ix_(idx, idx)], rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(v3.M_RB, v6.M_RB[np.ix_(idx, idx)], rtol=1e-13, atol=1e-13)
    np.testing.assert_array_equal(v3.tau_max, v6.tau_max[idx])
    rng = np.random.default_rng(10 + seed)
    for _ in range(25):
        nu3 = rng.normal(size=3) * 1.5
        nu6 = np.zeros(6)
        nu6[idx] = nu3
        # C(nu) nu and the matrix itself (the vertical form is the negative of the horizontal formula)
        np.testing.assert_allclose(v3.coriolis(nu3) @ nu3, (v6.coriolis(nu6) @ nu6)[idx], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(v3.coriolis(nu3), v6.coriolis(nu6)[np.ix_(idx, idx)], rtol=1e-12, atol=1e-12)
        # D(nu) nu, damping terms included (those in p or outside the plane vanish there)
        np.testing.assert_allclose(v3.damping(nu3) @ nu3, (v6.damping(nu6) @ nu6)[idx], rtol=1e-12, atol=1e-12)
        # g(eta) and J(eta) nu with roll and the other angle zero
        eta3 = rng.normal(size=3)
        eta6 = np.zeros(6)
        eta6[idx] = eta3
        np.testing.assert_allclose(v3.restoring(eta3), v6.restoring(eta6)[idx], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(v3.J(eta3) @ nu3, (J(eta6) @ nu6)[idx], rtol=1e-12, atol=1e-12)
        # ... and the 6-DOF rates outside the plane stay zero for the kinematics
        out = np.setdiff1d(np.arange(6), idx)
        np.testing.assert_allclose((J(eta6) @ nu6)[out], 0.0, atol=1e-12)
    # only the damping terms with i, j, k all in the plane are kept
    kept = {"horizontal": 4, "vertical": 3}[plane]  # X_uuu lies in both planes
    assert v3.damping_terms.shape == (kept, 5)


def test_vertical_coriolis_is_minus_the_horizontal_formula():
    rng = np.random.default_rng(3)
    A = rng.normal(size=(3, 3))
    M = A @ A.T + 3 * np.eye(3)
    nu = rng.normal(size=3)
    a = M @ nu
    horizontal = np.array([[0, 0, -a[1]], [0, 0, a[0]], [a[1], -a[0], 0]])
    np.testing.assert_allclose(coriolis_matrix(M, nu, "horizontal"), horizontal, rtol=1e-15)
    np.testing.assert_allclose(coriolis_matrix(M, nu, "vertical"), -horizontal, rtol=1e-15)
    C = coriolis_matrix(M, nu, "vertical")
    np.testing.assert_allclose(C, -C.T, atol=0)


def test_vertical_kinematics_are_the_issue_formulas():
    for theta in (-3.0, -math.pi / 2, 0.3, math.pi / 2, 2.5):  # no singularity in the plane
        u, w, q = 0.7, -0.2, 0.1
        xd, zd, thd = J_vertical([1.0, 2.0, theta]) @ [u, w, q]
        assert xd == pytest.approx(u * math.cos(theta) + w * math.sin(theta), abs=1e-15)
        assert zd == pytest.approx(-u * math.sin(theta) + w * math.cos(theta), abs=1e-15)
        assert thd == q
        np.testing.assert_array_equal(J([1.0, 2.0, theta], plane="vertical"), J_vertical([1.0, 2.0, theta]))
    np.testing.assert_array_equal(J([0.0, 0.0, 0.4]), J([0.0, 0.0, 0.4], plane="horizontal"))


def _vertical_file(**extra):
    d = dict(dof=3, plane="vertical", mass=13.5, inertia=0.23, added_mass=[6.36, 18.68, 0.135],
             linear_damping=[13.7, 33.0, 0.8], quadratic_damping=[141.0, 190.0, 0.47], r_g=[0.0, 0.0, 0.02],
             r_b=[0.0, 0.0, -0.01], weight=132.4, buoyancy=133.0)
    d.update(extra)
    return d


def test_a_vertical_plane_file_loads_with_restoring_forces():
    v = vehicle_from_dict(_vertical_file(), source="rov_vertical.toml")
    assert v.plane == "vertical" and v.labels == ("u", "w", "q") and v.eta_labels == ("x", "z", "theta")
    m, zg, xg = 13.5, 0.02, 0.0
    # M_RB rows/cols (u, w, q) of Fossen (2011) eq. 3.44:
    # [[m, 0, m z_g], [0, m, -m x_g], [m z_g, -m x_g, I_y + m (x_g^2 + z_g^2)]]
    np.testing.assert_allclose(v.M_RB, [[m, 0, m * zg], [0, m, -m * xg], [m * zg, -m * xg, 0.23 + m * zg**2]],
                               rtol=1e-14)
    th = 0.4
    W, B = 132.4, 133.0
    np.testing.assert_allclose(v.restoring([0.0, 1.0, th]),
                               [(W - B) * math.sin(th), -(W - B) * math.cos(th),
                                (zg * W + 0.01 * B) * math.sin(th)], rtol=1e-14)
    # a planted sign error in g_q would break the energy balance: g is a gradient, the restoring moment
    # pulls a bottom-heavy vehicle back to theta = 0
    assert v.restoring([0.0, 0.0, 0.2])[2] > 0 > v.restoring([0.0, 0.0, -0.2])[2]


@pytest.mark.parametrize("extra, key, words", [
    (dict(plane="oblique"), "plane", "horizontal"),
    (dict(dof=6, inertia=[1.0, 1.0, 1.0], added_mass=[1.0] * 6, linear_damping=[1.0] * 6,
          quadratic_damping=None), "plane", "dof = 3"),
    (dict(plane=3), "plane", "string"),
])
def test_bad_plane_is_a_one_line_error(extra, key, words):
    d = _vertical_file(**extra)
    d = {k: v for k, v in d.items() if v is not None}
    with pytest.raises(ConfigError) as e:
        vehicle_from_dict(d, source="rov_vertical.toml")
    assert str(e.value).startswith(f"rov_vertical.toml: key '{key}': ") and words in str(e.value)


def test_planar_of_a_3dof_vehicle():
    v = vehicle_from_dict(_vertical_file(), source="x.toml")
    assert v.planar("vertical") is v
    with pytest.raises(ConfigError):
        v.planar("horizontal")
    with pytest.raises(ConfigError):
        _random_6dof(0).planar("diagonal")


def test_horizontal_default_and_unchanged_3dof_behaviour():
    d = _vertical_file()
    del d["plane"]
    v = vehicle_from_dict(d, source="x.toml")
    assert v.plane == "horizontal" and v.labels == ("u", "v", "r") and v.eta_labels == ("x", "y", "psi")
    np.testing.assert_array_equal(v.restoring([0.0, 0.0, 0.4]), 0.0)


@pytest.mark.parametrize("plane", ["horizontal", "vertical"])
def test_a_vehicle_symmetric_about_the_plane_moves_in_it_as_its_restriction(plane):
    """With M, D and the damping terms block-diagonal between the plane's velocities and the others
    (z_g = 0 for the horizontal plane; y_g = y_b = 0 for the vertical plane), the 6-DOF accelerations
    in the plane are the planar model's, with a current in the plane too (Fossen 2011, eq. 10.1)."""
    idx = PLANES[plane]
    rng = np.random.default_rng(21)
    mask = np.zeros((6, 6), dtype=bool)
    mask[np.ix_(idx, idx)] = True
    out = [i for i in range(6) if i not in idx]
    mask[np.ix_(out, out)] = True
    A, L = rng.normal(size=(2, 6, 6))
    M_A = np.where(mask, A @ A.T, 0.0) + 6 * np.eye(6)
    D = np.where(mask, L @ L.T, 0.0) + np.eye(6)
    r_g = np.array([0.04, 0.0, 0.03]) if plane == "vertical" else np.array([0.04, -0.02, 0.0])
    r_b = np.array([0.01, 0.0, -0.02]) if plane == "vertical" else np.zeros(3)
    v6 = Vehicle(dof=6, mass=20.0, inertia=np.diag([1.0, 2.0, 3.0]), added_mass=M_A, linear_damping=D,
                 quadratic_damping=np.diag(np.abs(rng.normal(size=6))), r_g=r_g, r_b=r_b, buoyancy=200.0,
                 damping_terms=[[idx[0], idx[1], idx[2], 1, 0.4], [idx[2], idx[2], idx[1], 2, 0.3]])
    v3 = v6.planar(plane)
    for _ in range(10):
        eta3, nu3, tau3, c3, cd3 = rng.normal(size=(5, 3))
        c3[2] = cd3[2] = 0.0  # an irrotational current
        eta6, nu6, tau6, c6, cd6 = np.zeros((5, 6))
        for x6, x3 in ((eta6, eta3), (nu6, nu3), (tau6, tau3), (c6, c3), (cd6, cd3)):
            x6[idx] = x3
        np.testing.assert_allclose(v3.acceleration(eta3, nu3, tau3), v6.acceleration(eta6, nu6, tau6)[idx],
                                   rtol=1e-11, atol=1e-11)
        np.testing.assert_allclose(v3.acceleration(eta3, nu3, tau3, c3, cd3),
                                   v6.acceleration(eta6, nu6, tau6, c6, cd6)[idx], rtol=1e-11, atol=1e-11)


def test_vertical_plane_names_in_stop_messages_and_iosystems():
    """A vertical-plane run names its components u, w, q (x, z, theta; X, Z, M), not the horizontal plane's."""
    from quasivel.interop.control import plant_iosystem, signal_names
    from quasivel.sim.limits import quantity_name

    assert quantity_name(3, 4, "vertical") == "nu[1] (w)"
    assert quantity_name(3, 4) == "nu[1] (v)"
    assert quantity_name(3, 2, "vertical") == "eta[2] (theta)"
    assert quantity_name(3, 11, "vertical") == "tau_cmd[2] (M)"
    names = signal_names(3, "vertical")
    assert names["eta"] == ["x", "z", "theta"] and names["tau"] == ["X", "Z", "M"]
    sys_ = plant_iosystem(vehicle_from_dict(_vertical_file(), source="rov_vertical.toml"))
    assert [sys_.input_labels[i] for i in range(3)] == ["X", "Z", "M"]
