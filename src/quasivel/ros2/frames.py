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

Quaternions are ROS's ``[x, y, z, w]`` (``geometry_msgs/Quaternion``); the rotation matrices are
:class:`scipy.spatial.transform.Rotation`'s.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial.transform import Rotation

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
    """``convention`` if it is one of :data:`CONVENTIONS`, else ``ValueError`` naming them."""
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


def _R_ned_frd(phi: float, theta: float, psi: float) -> np.ndarray:
    """Fossen's ``R_b^n`` of the zyx Euler angles (2011, eq. 2.18)."""
    return Rotation.from_euler("ZYX", [psi, theta, phi]).as_matrix()


def _euler(R: np.ndarray) -> np.ndarray:
    """``[phi, theta, psi]`` of a rotation matrix (Fossen 2011, eq. 2.61 without the singularity guard)."""
    phi = math.atan2(R[2, 1], R[2, 2])
    theta = -math.asin(max(-1.0, min(1.0, R[2, 0])))
    psi = math.atan2(R[1, 0], R[0, 0])
    return np.array([phi, theta, psi])


def quaternion_to_ros(q_ned_frd, convention: str = "enu_flu") -> np.ndarray:
    """ROS's ``[x, y, z, w]`` of an attitude given as Fossen's unit quaternion ``[q_0, q_1, q_2, q_3]`` (NED/FRD)."""
    check_convention(convention)
    q = np.asarray(q_ned_frd, dtype=float)
    R = Rotation.from_quat([q[1], q[2], q[3], q[0]]).as_matrix()
    if convention == "enu_flu":
        R = P_WORLD @ R @ B_BODY
    return _canonical(Rotation.from_matrix(R).as_quat())


def quaternion_from_ros(q_xyzw, convention: str = "enu_flu") -> np.ndarray:
    """Fossen's ``[q_0, q_1, q_2, q_3]`` (NED/FRD, scalar first) of a ROS ``[x, y, z, w]``."""
    check_convention(convention)
    R = Rotation.from_quat(np.asarray(q_xyzw, dtype=float)).as_matrix()
    if convention == "enu_flu":
        R = P_WORLD @ R @ B_BODY
    x, y, z, w = _canonical(Rotation.from_matrix(R).as_quat())
    return np.array([w, x, y, z])


def _canonical(q: np.ndarray) -> np.ndarray:
    """The quaternion with ``w >= 0`` (q and -q are the same attitude)."""
    return -q if q[3] < 0 else q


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
    R = _R_ned_frd(*e[3:6])
    p = e[:3]
    if convention == "enu_flu":
        p, R = P_WORLD @ p, P_WORLD @ R @ B_BODY
    return p, _canonical(Rotation.from_matrix(R).as_quat())


def pose_from_ros(position, orientation, convention: str = "enu_flu", plane: str | None = None) -> np.ndarray:
    """Fossen's ``eta`` (NED, zyx Euler angles; a plane's 3 components) of a ROS pose.

    Parameters
    ----------
    position : array_like, shape (3,)
        ``geometry_msgs/Point`` (m) in the world frame of ``convention``.
    orientation : array_like, shape (4,)
        ``geometry_msgs/Quaternion`` ``[x, y, z, w]`` (body to world); normalised here.
    """
    check_convention(convention)
    p = np.asarray(position, dtype=float)
    R = Rotation.from_quat(np.asarray(orientation, dtype=float)).as_matrix()
    if convention == "enu_flu":
        p, R = P_WORLD @ p, P_WORLD @ R @ B_BODY
    return _reduced(np.concatenate([p, _euler(R)]), plane)


def body_to_ros(v, convention: str = "enu_flu", plane: str | None = None) -> tuple[np.ndarray, np.ndarray]:
    """ROS's ``(linear, angular)`` of a body 6-vector in FRD: a twist ``nu`` or a wrench ``tau``.

    ``nu = [u, v, w, p, q, r]`` (m/s, rad/s) or ``tau = [X, Y, Z, K, M, N]`` (N, N m); a plane's
    three components. Both halves get :data:`B_BODY` in ``enu_flu``.
    """
    check_convention(convention)
    v6 = _full(v, plane)
    lin, ang = v6[:3], v6[3:]
    if convention == "enu_flu":
        lin, ang = B_BODY @ lin, B_BODY @ ang
    return lin, ang


def body_from_ros(linear, angular, convention: str = "enu_flu", plane: str | None = None) -> np.ndarray:
    """The FRD body vector (``nu`` or ``tau``; a plane's 3 components) of a ROS twist or wrench."""
    check_convention(convention)
    lin, ang = np.asarray(linear, dtype=float), np.asarray(angular, dtype=float)
    if convention == "enu_flu":
        lin, ang = B_BODY @ lin, B_BODY @ ang
    return _reduced(np.concatenate([lin, ang]), plane)


def vector_to_ros(v, convention: str = "enu_flu") -> np.ndarray:
    """A body 3-vector (a thruster's position or direction) from FRD to the convention's body frame."""
    check_convention(convention)
    v = np.asarray(v, dtype=float)
    return B_BODY @ v if convention == "enu_flu" else v.copy()
