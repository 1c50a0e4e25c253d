"""Goals for the guidance layer from ROS messages: ``goal_pose`` and ``path`` (pose references).

* ``goal_pose`` (``geometry_msgs/PoseStamped``, world frame): a new setpoint
  (:meth:`quasivel.guidance.online.GuidanceLoop.set_setpoint`);
* ``path`` (``nav_msgs/Path``): its poses become waypoints followed at ``path_speed`` from now on
  (:meth:`~quasivel.guidance.online.GuidanceLoop.set_path`), the heading along the path.

Both are converted to Fossen's frames (:func:`quasivel.ros2.frames.pose_from_ros`). A message with a
non-finite field or an orientation that is not a unit quaternion raises ValueError (the node logs it
and keeps its goal).
"""

from __future__ import annotations

import numpy as np

from . import frames

__all__ = ["pose_of", "goal_to_eta", "path_to_points"]


def pose_of(pose, convention: str, plane: str | None) -> np.ndarray:
    """``eta`` (NED, Euler angles; a plane's 3 components) of a ``geometry_msgs/Pose``.

    Parameters
    ----------
    pose : geometry_msgs.msg.Pose
        The pose (world frame of ``convention``).
    convention : {"enu_flu", "ned_frd"}
        The ROS frames.
    plane : {None, "horizontal", "vertical"}
        The 3-DOF plane, or None for 6 DOF.
    """
    p, q = pose.position, pose.orientation
    position = np.array([p.x, p.y, p.z], dtype=float)
    orientation = np.array([q.x, q.y, q.z, q.w], dtype=float)
    if not (np.all(np.isfinite(position)) and np.all(np.isfinite(orientation))):
        raise ValueError("the pose has a non-finite field")
    if abs(np.linalg.norm(orientation) - 1.0) > 1e-3:
        raise ValueError(f"the orientation is not a unit quaternion (norm {np.linalg.norm(orientation):.4g})")
    return frames.pose_from_ros(position, orientation, convention, plane)


def goal_to_eta(msg, convention: str, plane: str | None) -> np.ndarray:
    """The setpoint of a ``geometry_msgs/PoseStamped`` (m, rad; NED, as eta).

    Parameters
    ----------
    msg : geometry_msgs.msg.PoseStamped
        The goal.
    convention : {"enu_flu", "ned_frd"}
        The ROS frames.
    plane : {None, "horizontal", "vertical"}
        The 3-DOF plane, or None for 6 DOF.
    """
    return pose_of(msg.pose, convention, plane)


def path_to_points(msg, convention: str, plane: str | None) -> np.ndarray:
    """Waypoints of a ``nav_msgs/Path`` in the rows :func:`quasivel.guidance.references.waypoints` takes.

    6 DOF ``[x, y, z, psi]``, horizontal ``[x, y, psi]``, vertical ``[x, z]``.

    Parameters
    ----------
    msg : nav_msgs.msg.Path
        The path (at least two poses).
    convention : {"enu_flu", "ned_frd"}
        The ROS frames.
    plane : {None, "horizontal", "vertical"}
        The 3-DOF plane, or None for 6 DOF.
    """
    etas = np.array([pose_of(p.pose, convention, plane) for p in msg.poses], dtype=float)
    if etas.shape[0] < 2:
        raise ValueError(f"a path needs at least 2 poses, got {etas.shape[0]}")
    if plane is None:
        return etas[:, [0, 1, 2, 5]]
    if plane == "vertical":
        return etas[:, [0, 1]]
    return etas
