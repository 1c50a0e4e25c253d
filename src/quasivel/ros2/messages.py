"""ROS 2 messages to and from quasivel's vectors, in one of the two conventions (:mod:`.frames`).

Imported by the nodes only: it needs ``rclpy`` and the message packages (:func:`require_rclpy`
says what to install when they are missing).
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import QuasivelError
from . import frames

__all__ = ["require_rclpy", "INSTALL_HINT", "stamp_ns", "to_stamp", "odometry_to_state", "state_to_odometry",
           "wrench_msg", "wrench_to_tau", "twist_to_nu", "accel_to_nu_dot", "plane_of"]

#: The one line ``quasivel ros2`` prints when ROS 2's Python client library is missing.
INSTALL_HINT = ("ROS 2's Python client library is not installed: pip install 'quasivel[ros2]' "
                "(ROS 2 Jazzy's rclpy and message packages from PyPI, no ROS installation needed)")


class MissingROS(QuasivelError):
    """``rclpy`` or a message package is not importable."""


def require_rclpy():
    """Import ``rclpy`` and the message packages the nodes use, or raise :class:`MissingROS` saying what to install."""
    try:
        import rclpy  # noqa: F401
        import diagnostic_msgs.msg  # noqa: F401
        import geometry_msgs.msg  # noqa: F401
        import nav_msgs.msg  # noqa: F401
        import rosgraph_msgs.msg  # noqa: F401
        import std_msgs.msg  # noqa: F401
        import std_srvs.srv  # noqa: F401
    except ImportError as exc:
        raise MissingROS(f"{INSTALL_HINT} ({exc})") from None
    return rclpy


def plane_of(vehicle) -> str | None:
    """None for a 6-DOF vehicle, else its plane ("horizontal" by default for 3 DOF).

    Parameters
    ----------
    vehicle : Vehicle
        The vehicle.
    """
    if vehicle.dof == 6:
        return None
    return getattr(vehicle, "plane", None) or "horizontal"


# ----------------------------------------------------------------------------- time
def stamp_ns(stamp) -> int:
    """A ``builtin_interfaces/Time`` as integer nanoseconds.

    Parameters
    ----------
    stamp : builtin_interfaces.msg.Time
        A header's stamp.
    """
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def to_stamp(ns: int, stamp=None):
    """Integer nanoseconds into a ``builtin_interfaces/Time`` (a new one, or ``stamp`` filled in).

    Parameters
    ----------
    ns : int
        Nanoseconds.
    stamp : builtin_interfaces.msg.Time, optional
        The stamp to fill in; default a new one.
    """
    if stamp is None:
        from builtin_interfaces.msg import Time

        stamp = Time()
    stamp.sec, stamp.nanosec = divmod(int(ns), 1_000_000_000)
    return stamp


# ----------------------------------------------------------------------------- odometry
def odometry_to_state(msg, convention: str, plane: str | None) -> tuple[np.ndarray, np.ndarray]:
    """``(eta, nu)`` in Fossen's frames from a ``nav_msgs/Odometry`` (pose in the world frame, twist in the body frame, REP 105).

    Raises
    ------
    ValueError
        A non-finite field, or an orientation that is not a unit quaternion (to 1e-3).

    Parameters
    ----------
    msg : nav_msgs.msg.Odometry
        The message.
    convention : {"enu_flu", "ned_frd"}
        The ROS frames of the message (:data:`quasivel.ros2.frames.CONVENTIONS`).
    plane : {None, "horizontal", "vertical"}
        The 3-DOF plane, or None for 6 DOF.
    """
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    lin, ang = msg.twist.twist.linear, msg.twist.twist.angular
    pos = (p.x, p.y, p.z)
    quat = (q.x, q.y, q.z, q.w)
    vel = (lin.x, lin.y, lin.z, ang.x, ang.y, ang.z)
    for what, values in (("pose.position", pos), ("pose.orientation", quat), ("twist", vel)):
        if not all(math.isfinite(v) for v in values):
            raise ValueError(f"odometry {what} holds a non-finite number")
    if abs(math.sqrt(sum(v * v for v in quat)) - 1.0) > 1e-3:
        raise ValueError("odometry pose.orientation is not a unit quaternion")
    eta = frames.pose_from_ros(pos, quat, convention, plane)
    nu = frames.body_from_ros(vel[:3], vel[3:], convention, plane)
    return eta, nu


def state_to_odometry(msg, eta, nu, convention: str, plane: str | None, quaternion=None):
    """Fill a ``nav_msgs/Odometry`` with Fossen's ``eta`` (or, 6 DOF, its position and the attitude
    quaternion ``[q_0..q_3]``) and ``nu``.

    Parameters
    ----------
    msg : nav_msgs.msg.Odometry
        The message to fill in (returned).
    eta, nu : ndarray, shape (n,)
        Pose (NED, Euler angles) and body velocity (FRD).
    convention : {"enu_flu", "ned_frd"}
        The ROS frames of the message (:data:`quasivel.ros2.frames.CONVENTIONS`).
    plane : {None, "horizontal", "vertical"}
        The 3-DOF plane, or None for 6 DOF.
    quaternion : ndarray, shape (4,), optional
        The attitude as Fossen's quaternion (6 DOF, quaternion attitude), used in place of eta's angles.
    """
    if quaternion is not None:
        pos = frames.P_WORLD @ np.asarray(eta[:3]) if convention == "enu_flu" else np.asarray(eta[:3])
        quat = frames.quaternion_to_ros(quaternion, convention)
    else:
        pos, quat = frames.pose_to_ros(eta, convention, plane)
    lin, ang = frames.body_to_ros(nu, convention, plane)
    P, Q = msg.pose.pose.position, msg.pose.pose.orientation
    P.x, P.y, P.z = (float(v) for v in pos)
    Q.x, Q.y, Q.z, Q.w = (float(v) for v in quat)
    L, A = msg.twist.twist.linear, msg.twist.twist.angular
    L.x, L.y, L.z = (float(v) for v in lin)
    A.x, A.y, A.z = (float(v) for v in ang)
    return msg


# ----------------------------------------------------------------------------- twists, accelerations, wrenches
def _body(values, what: str, convention: str, plane: str | None) -> np.ndarray:
    """The FRD body vector of a message's ``(x, y, z)`` linear and angular halves; ValueError naming ``what``."""
    if not all(math.isfinite(x) for x in values):
        raise ValueError(f"{what} holds a non-finite number")
    return frames.body_from_ros(values[:3], values[3:], convention, plane)


def _six(linear, angular) -> tuple[float, ...]:
    return (linear.x, linear.y, linear.z, angular.x, angular.y, angular.z)


def twist_to_nu(msg, convention: str, plane: str | None) -> np.ndarray:
    """nu_d from a ``geometry_msgs/TwistStamped`` (body frame); ValueError if a field is not finite.

    Parameters
    ----------
    msg : geometry_msgs.msg.TwistStamped
        The message.
    convention : {"enu_flu", "ned_frd"}
        The ROS frames of the message (:data:`quasivel.ros2.frames.CONVENTIONS`).
    plane : {None, "horizontal", "vertical"}
        The 3-DOF plane, or None for 6 DOF.
    """
    return _body(_six(msg.twist.linear, msg.twist.angular), "cmd_vel", convention, plane)


def accel_to_nu_dot(msg, convention: str, plane: str | None) -> np.ndarray:
    """nu_d_dot from a ``geometry_msgs/AccelStamped`` (body frame).

    Parameters
    ----------
    msg : geometry_msgs.msg.AccelStamped
        The message.
    convention : {"enu_flu", "ned_frd"}
        The ROS frames of the message (:data:`quasivel.ros2.frames.CONVENTIONS`).
    plane : {None, "horizontal", "vertical"}
        The 3-DOF plane, or None for 6 DOF.
    """
    return _body(_six(msg.accel.linear, msg.accel.angular), "cmd_accel", convention, plane)


def wrench_msg(msg, tau, convention: str, plane: str | None):
    """Fill a ``geometry_msgs/WrenchStamped`` with tau (N, N m; FRD) in the convention's body frame.

    Parameters
    ----------
    msg : geometry_msgs.msg.WrenchStamped
        The message to fill in (returned).
    tau : ndarray, shape (n,)
        Generalized force (N, N m), FRD.
    convention : {"enu_flu", "ned_frd"}
        The ROS frames of the message (:data:`quasivel.ros2.frames.CONVENTIONS`).
    plane : {None, "horizontal", "vertical"}
        The 3-DOF plane, or None for 6 DOF.
    """
    f, m = frames.body_to_ros(tau, convention, plane)
    msg.wrench.force.x, msg.wrench.force.y, msg.wrench.force.z = (float(v) for v in f)
    msg.wrench.torque.x, msg.wrench.torque.y, msg.wrench.torque.z = (float(v) for v in m)
    return msg


def wrench_to_tau(msg, convention: str, plane: str | None) -> np.ndarray:
    """tau (FRD) of a ``geometry_msgs/WrenchStamped``; ValueError if a field is not finite.

    Parameters
    ----------
    msg : geometry_msgs.msg.WrenchStamped
        The message.
    convention : {"enu_flu", "ned_frd"}
        The ROS frames of the message (:data:`quasivel.ros2.frames.CONVENTIONS`).
    plane : {None, "horizontal", "vertical"}
        The 3-DOF plane, or None for 6 DOF.
    """
    return _body(_six(msg.wrench.force, msg.wrench.torque), "wrench", convention, plane)
