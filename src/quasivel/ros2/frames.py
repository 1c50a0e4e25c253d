"""ROS's frames and Fossen's, converted once: poses, quaternions, twists, wrenches, thrust directions.

quasivel computes in Fossen's frames (2011, Sec. 2.1): the world is NED (x north, y east, z down)
and the body FRD (x forward, y right, z down); ``eta = [x, y, z, phi, theta, psi]`` with the zyx
Euler angles of ``R_ned_frd``. ROS's REP 103 has the world ENU (x east, y north, z up) and the
body FLU (x forward, y left, z up). The two are related by two constant rotations by pi,

* world: ``p_enu = P p_ned`` with ``P = [[0, 1, 0], [1, 0, 0], [0, 0, -1]]`` (swap x and y, flip z:
  a rotation by pi about the axis ``(1, 1, 0) / sqrt 2``, both frames being right-handed);
* body: ``v_flu = B v_frd`` with ``B = diag(1, -1, -1)`` (a rotation by pi about x);
* attitude: ``R_enu_flu = P R_ned_frd B`` (``P`` and ``B`` are their own inverses).

So a vehicle heading north in NED (``psi = 0``) has ROS yaw ``pi/2``; a surge force stays ``+x``;
a heave-down force ``+Z`` in FRD is ``-z`` in FLU; a positive yaw rate ``r`` in FRD is a negative
``angular.z`` in FLU. Twists and wrenches are body vectors (linear and angular parts both get B,
an axial vector transforms like a polar one under a rotation). ``ned_frd`` (as some marine stacks
publish) passes every quantity unchanged.

In the 3-DOF planes the missing components are zero in ROS's messages: the horizontal plane
``eta = [x, y, psi]``, ``nu = [u, v, r]`` is the 6-DOF pose with ``z = phi = theta = 0``, the vertical
plane ``eta = [x, z, theta]``, ``nu = [u, w, q]`` the one with ``y = phi = psi = 0``.

Quaternions are ROS's ``[x, y, z, w]`` (``geometry_msgs/Quaternion``) and Fossen's scalar-first
``[q_0, q_1, q_2, q_3]`` (:mod:`quasivel.model.attitude`); the attitude map is the quaternion product
``q_P ⊗ q ⊗ q_B``, multiplied out (a few microseconds, where a rotation object costs a hundred).
"""

from __future__ import annotations

import math

import numpy as np

from ..model.attitude import euler_from_quat, quat_from_euler

__all__ = ["CONVENTIONS", "P_WORLD", "B_BODY", "check_convention", "pose_to_ros", "pose_from_ros",
           "quaternion_to_ros", "quaternion_from_ros", "body_to_ros", "body_from_ros", "vector_to_ros",
           "PLANE_INDEX"]

#: The ROS conventions a node can speak: REP 103's (the default) and Fossen's own.
CONVENTIONS = ("enu_flu", "ned_frd")

#: World reflection NED -> ENU (and back: it is its own inverse).
P_WORLD = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
#: Body reflection FRD -> FLU (and back).
B_BODY = np.diag([1.0, -1.0, -1.0])

#: Indices of a plane's (eta, nu) components in the 6-DOF vectors: (position/linear, angle/angular).
PLANE_INDEX = {"horizontal": (0, 1, 5), "vertical": (0, 2, 4)}


def check_convention(convention: str) -> str:
    """``convention`` if it is one of :data:`CONVENTIONS`, else ``ValueError`` naming them.

    Parameters
    ----------
    convention : str
        A name to check.
    """
    if convention not in CONVENTIONS:
        raise ValueError(f"convention must be one of {', '.join(CONVENTIONS)}, got {convention!r}")
    return convention


def _full(v, plane: str | None) -> np.ndarray:
    """A 6-vector from an n-vector of the plane (zeros elsewhere)."""
    v = np.asarray(v, dtype=float)
    if plane is None:
        if v.shape != (6,):
            raise ValueError(f"a 6-DOF vector has 6 entries, got shape {v.shape}")
        return v.copy()
    if v.shape != (3,):
        raise ValueError(f"a {plane}-plane vector has 3 entries, got shape {v.shape}")
    out = np.zeros(6)
    out[list(PLANE_INDEX[plane])] = v
    return out


def _reduced(v6: np.ndarray, plane: str | None) -> np.ndarray:
    return v6 if plane is None else v6[list(PLANE_INDEX[plane])]


def _conjugated(q: np.ndarray) -> np.ndarray:
    """``q_P ⊗ q ⊗ q_B`` of a scalar-first quaternion: the attitude ``P R B`` (its own inverse, up to sign).

    ``q_P = [0, 1/sqrt 2, 1/sqrt 2, 0]`` (pi about (1, 1, 0) / sqrt 2) and ``q_B = [0, 1, 0, 0]`` (pi about
    x), multiplied out: ``[a, b, c, d] -> [-(a + d), -(b + c), c - b, d - a] / sqrt 2``.
    """
    a, b, c, d = q
    return np.array([-(a + d), -(b + c), c - b, d - a]) * _SQRT_HALF


_SQRT_HALF = math.sqrt(0.5)


def _xyzw(q: np.ndarray) -> np.ndarray:
    """ROS's ``[x, y, z, w]`` of a scalar-first quaternion, with ``w >= 0`` (q and -q are one attitude)."""
    if q[0] < 0:
        q = -q
    return np.array([q[1], q[2], q[3], q[0]])


def _scalar_first(q_xyzw) -> np.ndarray:
    """A ROS ``[x, y, z, w]`` as a scalar-first unit quaternion (normalised; ValueError if it is zero)."""
    x, y, z, w = (float(v) for v in q_xyzw)
    norm = math.sqrt(w * w + x * x + y * y + z * z)
    if not norm > 0.0:
        raise ValueError("the orientation is not a rotation: its quaternion is zero")
    return np.array([w, x, y, z]) / norm


def quaternion_to_ros(q_ned_frd, convention: str = "enu_flu") -> np.ndarray:
    """ROS's ``[x, y, z, w]`` of an attitude given as Fossen's unit quaternion ``[q_0, q_1, q_2, q_3]`` (NED/FRD).

    Parameters
    ----------
    q_ned_frd : array_like, shape (4,)
        Unit quaternion ``[q_0, q_1, q_2, q_3]``, body FRD to NED.
    convention : {"enu_flu", "ned_frd"}
        The ROS frames of the message (:data:`CONVENTIONS`).
    """
    check_convention(convention)
    q = np.asarray(q_ned_frd, dtype=float)
    return _xyzw(_conjugated(q) if convention == "enu_flu" else q)


def quaternion_from_ros(q_xyzw, convention: str = "enu_flu") -> np.ndarray:
    """Fossen's ``[q_0, q_1, q_2, q_3]`` (NED/FRD, scalar first, ``q_0 >= 0``) of a ROS ``[x, y, z, w]``.

    Parameters
    ----------
    q_xyzw : array_like, shape (4,)
        ``geometry_msgs/Quaternion`` ``[x, y, z, w]``, body to world.
    convention : {"enu_flu", "ned_frd"}
        The ROS frames of the message (:data:`CONVENTIONS`).
    """
    check_convention(convention)
    q = _scalar_first(q_xyzw)
    q = _conjugated(q) if convention == "enu_flu" else q
    return -q if q[0] < 0 else q


def pose_to_ros(eta, convention: str = "enu_flu", plane: str | None = None) -> tuple[np.ndarray, np.ndarray]:
    """ROS's ``(position, orientation [x, y, z, w])`` of Fossen's ``eta`` (m, rad; NED, zyx Euler angles).

    Parameters
    ----------
    eta : array_like, shape (6,) or (3,)
        ``[x, y, z, phi, theta, psi]``, or a plane's ``[x, y, psi]`` / ``[x, z, theta]``.
    convention : {"enu_flu", "ned_frd"}
    plane : {None, "horizontal", "vertical"}
    """
    check_convention(convention)
    e = _full(eta, plane)
    q = quat_from_euler(e[3], e[4], e[5])
    p = e[:3]
    if convention == "enu_flu":
        p, q = P_WORLD @ p, _conjugated(q)
    return p, _xyzw(q)


def pose_from_ros(position, orientation, convention: str = "enu_flu", plane: str | None = None) -> np.ndarray:
    """Fossen's ``eta`` (NED, zyx Euler angles; a plane's 3 components) of a ROS pose.

    The angles come from :func:`quasivel.model.attitude.euler_from_quat` (well defined at +-90 deg pitch).

    Parameters
    ----------
    position : array_like, shape (3,)
        ``geometry_msgs/Point`` (m) in the world frame of ``convention``.
    orientation : array_like, shape (4,)
        ``geometry_msgs/Quaternion`` ``[x, y, z, w]`` (body to world); normalised here.
    convention : {"enu_flu", "ned_frd"}
        The ROS frames of the message (:data:`CONVENTIONS`).
    plane : {None, "horizontal", "vertical"}
        The 3-DOF plane, or None for 6 DOF.
    """
    check_convention(convention)
    p = np.asarray(position, dtype=float)
    q = _scalar_first(orientation)
    if convention == "enu_flu":
        p, q = P_WORLD @ p, _conjugated(q)
    return _reduced(np.concatenate([p, euler_from_quat(q)]), plane)


def body_to_ros(v, convention: str = "enu_flu", plane: str | None = None) -> tuple[np.ndarray, np.ndarray]:
    """ROS's ``(linear, angular)`` of a body 6-vector in FRD: a twist ``nu`` or a wrench ``tau``.

    ``nu = [u, v, w, p, q, r]`` (m/s, rad/s) or ``tau = [X, Y, Z, K, M, N]`` (N, N m); a plane's
    three components. Both halves get :data:`B_BODY` in ``enu_flu``.

    Parameters
    ----------
    v : array_like, shape (6,) or (3,)
        The body vector in FRD.
    convention : {"enu_flu", "ned_frd"}
        The ROS frames of the message (:data:`CONVENTIONS`).
    plane : {None, "horizontal", "vertical"}
        The 3-DOF plane, or None for 6 DOF.
    """
    check_convention(convention)
    v6 = _full(v, plane)
    lin, ang = v6[:3], v6[3:]
    if convention == "enu_flu":
        lin, ang = B_BODY @ lin, B_BODY @ ang
    return lin, ang


def body_from_ros(linear, angular, convention: str = "enu_flu", plane: str | None = None) -> np.ndarray:
    """The FRD body vector (``nu`` or ``tau``; a plane's 3 components) of a ROS twist or wrench.

    Parameters
    ----------
    linear, angular : array_like, shape (3,)
        The message's two halves (``Twist`` or ``Wrench``).
    convention : {"enu_flu", "ned_frd"}
        The ROS frames of the message (:data:`CONVENTIONS`).
    plane : {None, "horizontal", "vertical"}
        The 3-DOF plane, or None for 6 DOF.
    """
    check_convention(convention)
    lin, ang = np.asarray(linear, dtype=float), np.asarray(angular, dtype=float)
    if convention == "enu_flu":
        lin, ang = B_BODY @ lin, B_BODY @ ang
    return _reduced(np.concatenate([lin, ang]), plane)


def vector_to_ros(v, convention: str = "enu_flu") -> np.ndarray:
    """A body 3-vector (a thruster's position or direction) from FRD to the convention's body frame.

    Parameters
    ----------
    v : array_like, shape (3,)
        A body vector in FRD.
    convention : {"enu_flu", "ned_frd"}
        The ROS frames.
    """
    check_convention(convention)
    v = np.asarray(v, dtype=float)
    return B_BODY @ v if convention == "enu_flu" else v.copy()
