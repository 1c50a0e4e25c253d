"""quasivel.ros2.frames: REP 103 (ENU world, FLU body) against Fossen's NED/FRD, written out by hand."""

import math

import numpy as np
import pytest

from quasivel.model.attitude import quat_from_euler
from quasivel.ros2 import frames as F

rng = np.random.default_rng(7)


def _yaw(q_xyzw):
    x, y, z, w = q_xyzw
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def test_heading_north_in_ned_is_ros_yaw_pi_over_2():
    p, q = F.pose_to_ros([1.0, 2.0, 3.0, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(p, [2.0, 1.0, -3.0], atol=0)  # east, north, up
    assert _yaw(q) == pytest.approx(math.pi / 2, abs=1e-15)
    _, q_east = F.pose_to_ros([0, 0, 0, 0, 0, math.pi / 2])  # heading east: ROS yaw 0
    assert _yaw(q_east) == pytest.approx(0.0, abs=1e-15)


def test_forces_and_rates_by_hand():
    lin, ang = F.body_to_ros([10.0, 0, 0, 0, 0, 0])  # surge stays +x
    np.testing.assert_array_equal(lin, [10.0, 0, 0])
    lin, _ = F.body_to_ros([0, 0, 5.0, 0, 0, 0])  # heave down (FRD +Z) is FLU -z
    np.testing.assert_array_equal(lin, [0, 0, -5.0])
    _, ang = F.body_to_ros([0, 0, 0, 0, 0, 0.3])  # positive yaw rate in FRD is negative in FLU
    np.testing.assert_array_equal(ang, [0, 0, -0.3])
    lin, _ = F.body_to_ros([0, 1.0, 0, 0, 0, 0])  # sway to starboard is -y (left is +y)
    np.testing.assert_array_equal(lin, [0, -1.0, 0])
    np.testing.assert_array_equal(F.vector_to_ros([0.1, 0.2, 0.3]), [0.1, -0.2, -0.3])  # a thruster's position


@pytest.mark.parametrize("convention", F.CONVENTIONS)
def test_round_trips_6dof(convention):
    for _ in range(200):
        eta = np.concatenate([rng.normal(0, 10, 3), rng.uniform(-3, 3, 1), rng.uniform(-1.5, 1.5, 1),
                              rng.uniform(-3, 3, 1)])
        back = F.pose_from_ros(*F.pose_to_ros(eta, convention), convention)
        np.testing.assert_allclose(back, eta, rtol=0, atol=2e-15 * max(1.0, np.abs(eta).max()))
        nu = rng.normal(size=6)
        np.testing.assert_allclose(F.body_from_ros(*F.body_to_ros(nu, convention), convention), nu, rtol=0, atol=0)
        q = quat_from_euler(*eta[3:])
        q_back = F.quaternion_from_ros(F.quaternion_to_ros(q, convention), convention)
        np.testing.assert_allclose(q_back * np.sign(q_back[0] * q[0]), q, atol=1e-15)


@pytest.mark.parametrize("plane,names", [("horizontal", (0, 1, 5)), ("vertical", (0, 2, 4))])
def test_planes(plane, names):
    for _ in range(50):
        eta = rng.uniform(-1.2, 1.2, 3)
        p, q = F.pose_to_ros(eta, plane=plane)
        full = np.zeros(6)
        full[list(names)] = eta
        p6, q6 = F.pose_to_ros(full)
        np.testing.assert_allclose(p, p6, atol=0)
        np.testing.assert_allclose(q, q6, atol=0)
        np.testing.assert_allclose(F.pose_from_ros(p, q, plane=plane), eta, atol=2e-15)
        nu = rng.normal(size=3)
        np.testing.assert_array_equal(F.body_from_ros(*F.body_to_ros(nu, plane=plane), plane=plane), nu)
    lin, ang = F.body_to_ros([1.0, 2.0, 3.0], plane="horizontal")  # [u, v, r]
    np.testing.assert_array_equal(lin, [1.0, -2.0, 0.0])
    np.testing.assert_array_equal(ang, [0.0, 0.0, -3.0])
    lin, ang = F.body_to_ros([1.0, 2.0, 3.0], plane="vertical")  # [u, w, q]
    np.testing.assert_array_equal(lin, [1.0, 0.0, -2.0])
    np.testing.assert_array_equal(ang, [0.0, -3.0, 0.0])


def test_ned_frd_passes_everything_unchanged():
    eta = np.array([1.0, -2.0, 3.0, 0.1, -0.2, 0.3])
    p, q = F.pose_to_ros(eta, "ned_frd")
    np.testing.assert_array_equal(p, eta[:3])
    q_f = quat_from_euler(*eta[3:])
    np.testing.assert_allclose([q[3], q[0], q[1], q[2]], q_f * np.sign(q_f[0]), atol=1e-16)


def test_unknown_convention_is_refused():
    with pytest.raises(ValueError, match="enu_flu, ned_frd"):
        F.pose_to_ros(np.zeros(6), "enu")
