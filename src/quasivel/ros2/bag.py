"""rosbag2 files (MCAP) in and out, with ``rosbags`` (pure Python: no ROS needed).

:func:`write_bag` writes a run as a vehicle would have recorded it: ``/odometry``
(``nav_msgs/Odometry``), ``/cmd_vel`` (``geometry_msgs/TwistStamped``, nu_d), ``/wrench``
(``geometry_msgs/WrenchStamped``, the law's saturated tau) and, with thrusters, ``/thrusters``
(``std_msgs/Float64MultiArray``, the commanded thrust, N), one message per logged sample, in one of the
two conventions of :mod:`.frames`. :func:`read_bag` reads odometry and cmd_vel back, checked: a
missing topic, a non-finite value or a stamp out of order is a :class:`~quasivel.errors.ArgumentError`
naming the bag, the topic and the sample.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import ArgumentError, QuasivelError
from . import frames

__all__ = ["write_bag", "read_bag", "Recording", "TOPICS", "typestore"]

#: The topics :func:`write_bag` writes: name -> message type.
TOPICS = {"/odometry": "nav_msgs/msg/Odometry", "/cmd_vel": "geometry_msgs/msg/TwistStamped",
          "/wrench": "geometry_msgs/msg/WrenchStamped", "/thrusters": "std_msgs/msg/Float64MultiArray"}


def typestore():
    """rosbags' message types of ROS 2 Jazzy; a one-line error saying what to install without rosbags."""
    try:
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise QuasivelError("rosbag2 files need rosbags: pip install 'quasivel[ros2]'") from None
    return get_typestore(Stores.ROS2_JAZZY)


def _header(ts, ns: int, frame_id: str):
    T = ts.types
    sec, nanosec = divmod(int(ns), 1_000_000_000)
    return T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec),
                                    frame_id=frame_id)


def _vec3(ts, v):
    return ts.types["geometry_msgs/msg/Vector3"](x=float(v[0]), y=float(v[1]), z=float(v[2]))


def write_bag(result, path, *, convention: str = "enu_flu", plane: str | None = None, tau_max=None,
              world_frame: str = "world", body_frame: str = "base_link") -> Path:
    """Write a :class:`~quasivel.sim.result.Result` as a rosbag2 (MCAP) directory ``path``.

    Parameters
    ----------
    result : Result
        The run: ``t``, ``eta`` (Euler angles), ``nu``, ``nu_d``, ``tau_cmd``; ``thrust_cmd`` with thrusters.
    path : str or Path
        The bag directory to create (it must not exist).
    convention : {"enu_flu", "ned_frd"}
    plane : {None, "horizontal", "vertical"}
        The run's plane (3 DOF).
    tau_max : array_like, optional
        The law's saturation: ``/wrench`` is ``tau_cmd`` clipped to it, what the controller node publishes.
    world_frame, body_frame : str
        ``header.frame_id`` of the odometry and ``child_frame_id`` (and the body frame of the twists and wrenches).
    """
    from rosbags.rosbag2 import StoragePlugin, Writer

    frames.check_convention(convention)
    ts = typestore()
    T = ts.types
    path = Path(path)
    tau = np.asarray(result.tau_cmd, dtype=float)
    if tau_max is not None:
        tau = np.clip(tau, -np.asarray(tau_max), np.asarray(tau_max))
    thrust = getattr(result, "thrust_cmd", None)
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conns = {name: w.add_connection(name, msgtype, typestore=ts) for name, msgtype in TOPICS.items()
                 if name != "/thrusters" or thrust is not None}
        for k, t in enumerate(np.asarray(result.t, dtype=float)):
            ns = round(t * 1e9)
            p, q = frames.pose_to_ros(result.eta[k], convention, plane)
            lin, ang = frames.body_to_ros(result.nu[k], convention, plane)
            pose = T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=p[0], y=p[1], z=p[2]),
                                               orientation=T["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2],
                                                                                              w=q[3]))
            odom = T["nav_msgs/msg/Odometry"](
                header=_header(ts, ns, world_frame), child_frame_id=body_frame,
                pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
                twist=T["geometry_msgs/msg/TwistWithCovariance"](
                    twist=T["geometry_msgs/msg/Twist"](linear=_vec3(ts, lin), angular=_vec3(ts, ang)),
                    covariance=np.zeros(36)))
            lin_d, ang_d = frames.body_to_ros(result.nu_d[k], convention, plane)
            cmd = T["geometry_msgs/msg/TwistStamped"](
                header=_header(ts, ns, body_frame),
                twist=T["geometry_msgs/msg/Twist"](linear=_vec3(ts, lin_d), angular=_vec3(ts, ang_d)))
            f, m = frames.body_to_ros(tau[k], convention, plane)
            wrench = T["geometry_msgs/msg/WrenchStamped"](
                header=_header(ts, ns, body_frame),
                wrench=T["geometry_msgs/msg/Wrench"](force=_vec3(ts, f), torque=_vec3(ts, m)))
            for name, msg in (("/odometry", odom), ("/cmd_vel", cmd), ("/wrench", wrench)):
                w.write(conns[name], ns, ts.serialize_cdr(msg, TOPICS[name]))
            if thrust is not None:
                layout = T["std_msgs/msg/MultiArrayLayout"](dim=[], data_offset=0)
                arr = T["std_msgs/msg/Float64MultiArray"](layout=layout, data=np.asarray(thrust[k], dtype=float))
                w.write(conns["/thrusters"], ns, ts.serialize_cdr(arr, TOPICS["/thrusters"]))
    return path


@dataclass(frozen=True)
class Recording:
    """Odometry and desired velocity read from a bag, in Fossen's frames.

    Attributes
    ----------
    t : ndarray, shape (K,)
        The odometry's header stamps (s), increasing.
    eta, nu : ndarray, shape (K, n)
        Pose (NED, Euler angles) and body velocity (FRD).
    cmd_t : ndarray, shape (J,)
        The cmd_vel stamps (s); empty when the bag has no cmd_vel.
    nu_d : ndarray, shape (J, n)
        The desired velocities.
    gaps : list of (float, float)
        ``(t, dt)`` of each odometry interval longer than twice the median.
    """

    t: np.ndarray
    eta: np.ndarray
    nu: np.ndarray
    cmd_t: np.ndarray
    nu_d: np.ndarray
    gaps: list


def _check_finite(bag, topic, k, stamp, values):
    if not all(math.isfinite(v) for v in values):
        raise ArgumentError(f"{bag}: topic {topic}: message {k} (t = {stamp:.9g} s) holds a non-finite number")


def read_bag(path, *, odometry: str = "/odometry", cmd_vel: str | None = "/cmd_vel", convention: str = "enu_flu",
             plane: str | None = None) -> Recording:
    """Read odometry (and cmd_vel) from a rosbag2 (sqlite3 or MCAP), checked.

    Parameters
    ----------
    path : str or Path
        The bag directory (or its ``.mcap`` / ``.db3`` file's directory).
    odometry, cmd_vel : str
        Topic names; ``cmd_vel = None`` reads no desired velocity.
    convention : {"enu_flu", "ned_frd"}
    plane : {None, "horizontal", "vertical"}

    Raises
    ------
    ArgumentError
        Naming the bag: not a bag, a topic missing or of another type (the topics it has are listed), no
        messages, a non-finite value, stamps that go backwards.
    """
    from rosbags.rosbag2 import Reader

    frames.check_convention(convention)
    path = Path(path)
    if not path.exists():
        raise ArgumentError(f"{path}: no such bag")
    ts = typestore()
    try:
        reader = Reader(path.parent if path.is_file() else path)
        reader.open()
    except Exception as exc:  # noqa: BLE001 - rosbags raises its own errors for a broken or foreign file
        raise ArgumentError(f"{path}: not a readable rosbag2: {exc}") from None
    try:
        have = {c.topic: c.msgtype for c in reader.connections}
        listing = ", ".join(f"{k} ({v})" for k, v in sorted(have.items())) or "none"

        def connections(topic, msgtype):
            if topic not in have:
                raise ArgumentError(f"{path}: no topic {topic}; the bag has {listing}")
            if have[topic] != msgtype:
                raise ArgumentError(f"{path}: topic {topic} is {have[topic]}, not {msgtype}")
            return [c for c in reader.connections if c.topic == topic]

        t, eta, nu = [], [], []
        for k, (conn, _, raw) in enumerate(reader.messages(connections=connections(odometry, TOPICS["/odometry"]))):
            m = ts.deserialize_cdr(raw, conn.msgtype)
            stamp = m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec
            p, q = m.pose.pose.position, m.pose.pose.orientation
            lin, ang = m.twist.twist.linear, m.twist.twist.angular
            values = (p.x, p.y, p.z, q.x, q.y, q.z, q.w, lin.x, lin.y, lin.z, ang.x, ang.y, ang.z)
            _check_finite(path, odometry, k, stamp, values)
            if t and stamp <= t[-1]:
                raise ArgumentError(f"{path}: topic {odometry}: message {k} has stamp {stamp:.9g} s, not after the "
                                    f"one before ({t[-1]:.9g} s): stamps out of order")
            t.append(stamp)
            eta.append(frames.pose_from_ros(values[:3], values[3:7], convention, plane))
            nu.append(frames.body_from_ros(values[7:10], values[10:], convention, plane))
        if not t:
            raise ArgumentError(f"{path}: topic {odometry} has no messages")
        cmd_t, nu_d = [], []
        if cmd_vel is not None:
            for k, (conn, _, raw) in enumerate(reader.messages(connections=connections(cmd_vel, TOPICS["/cmd_vel"]))):
                m = ts.deserialize_cdr(raw, conn.msgtype)
                stamp = m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec
                lin, ang = m.twist.linear, m.twist.angular
                values = (lin.x, lin.y, lin.z, ang.x, ang.y, ang.z)
                _check_finite(path, cmd_vel, k, stamp, values)
                if cmd_t and stamp < cmd_t[-1]:
                    raise ArgumentError(f"{path}: topic {cmd_vel}: message {k} has stamp {stamp:.9g} s, before the "
                                        f"one before ({cmd_t[-1]:.9g} s): stamps out of order")
                cmd_t.append(stamp)
                nu_d.append(frames.body_from_ros(values[:3], values[3:], convention, plane))
    finally:
        reader.close()
    t = np.array(t)
    d = np.diff(t)
    gaps = []
    if d.size:
        med = float(np.median(d))
        gaps = [(float(t[i]), float(d[i])) for i in np.flatnonzero(d > 2.0 * med)]
    n = len(eta[0])
    return Recording(t=t, eta=np.array(eta), nu=np.array(nu), cmd_t=np.array(cmd_t),
                     nu_d=np.array(nu_d).reshape(-1, n), gaps=gaps)
