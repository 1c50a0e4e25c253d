"""The node ``quasivel_controller``: a scenario's compiled law on ROS 2 topics (docs/ros2.md).

Topics (relative, so that a namespace or ``-r`` moves them):

* in: ``odometry`` (``nav_msgs/Odometry``), ``cmd_vel`` (``geometry_msgs/TwistStamped``, nu_d; without it
  the scenario's reference), ``cmd_accel`` (``geometry_msgs/AccelStamped``, nu_d_dot; without it the
  difference of the last two ``cmd_vel``);
* in, with a pose reference (:mod:`quasivel.guidance`): ``goal_pose`` (``geometry_msgs/PoseStamped``, a new
  setpoint) and ``path`` (``nav_msgs/Path``, waypoints followed at ``path_speed``), :mod:`quasivel.ros2.goals`;
* out: ``wrench`` (``geometry_msgs/WrenchStamped``, body frame), ``thrusters``
  (``std_msgs/Float64MultiArray``, N, in the order of ``[[thrusters]]``; with allocation), ``diagnostics``
  (``diagnostic_msgs/DiagnosticArray``);
* service ``reset_integrator`` (``std_srvs/Trigger``).

The tick is :class:`quasivel.ros2.law_loop.LawLoop`'s. With ``trigger = odometry`` each odometry
message gives one command stamped with its stamp and the reference at that stamp (a message
with the stamp of the last one gets the same command again, nothing integrated twice); with
``trigger = timer`` a timer at the period uses the last odometry. Bad odometry (stale, or a
non-finite field) is not used: the node publishes zero (or holds, ``on_fault = hold``) with an
ERROR diagnostic, and recovers with the next good message.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..errors import ConfigError
from . import frames, messages
from .law_loop import LawLoop

__all__ = ["ControllerNode", "PARAMETERS", "spin_controller"]

#: The node's parameters other than the gains: name -> (default, description). The gains are
#: added per controller (``_gain_fields``); docs/ros2.md lists them all.
PARAMETERS = {
    "trigger": ("timer", "when to compute: 'timer' (at the period) or 'odometry' (one command per odometry message)"),
    "convention": ("enu_flu", "frames of the messages: 'enu_flu' (REP 103) or 'ned_frd' (Fossen)"),
    "period": (None, "control period h (s), > 0; default the scenario's control_period"),
    "odometry_timeout": (None, "odometry older than this (s) is stale; default 5 periods"),
    "on_fault": ("zero", "what to publish on stale or bad odometry: 'zero' or 'hold' (the last command)"),
    "frame_id": ("base_link", "header.frame_id of wrench (the body frame)"),
    "diagnostics_period": (1.0, "publish diagnostics this often (s), and at once when their level changes"),
    "path_speed": (0.2, "speed (m/s) along a path received on 'path' (a scenario with a pose reference), > 0"),
}

_GAIN_PARAM = {"boundary_layer": "phi"}  # a controller field -> its ROS parameter name

#: The gain parameters (double arrays, one entry per DOF), by controller: checked by the controller's own
#: constructor when set (a refused value keeps the old one).
GAIN_DOCS = {
    "k_D, k_I, Lambda": "GVC and Slotine-Li: the gains of (13)-(17), each > 0",
    "beta, phi": "GVC and Slotine-Li: the robust term of (37) and its boundary layer, each >= 0; `[]` for none",
    "K_P, K_I (, K_D)": "pid, computed_torque: their gain vectors (`quasivel show` / docs/scenarios.md)",
    "Lambda, K, phi": "smc: the sliding surface, the switching gain and the boundary layer",
}


def _gain_fields(controller) -> list[str]:
    from ..control.base import LawController

    if isinstance(controller, LawController):
        return ["k_D", "k_I", "Lambda", "beta", "boundary_layer"]
    return list(controller.GAINS)


class ControllerNode:
    """The ``quasivel_controller`` node of a scenario (build with :func:`spin_controller`)."""

    def __init__(self, scenario, controller: str | None = None, *, args=None):
        rclpy = messages.require_rclpy()
        from rclpy.node import Node
        from rcl_interfaces.msg import SetParametersResult
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import AccelStamped, TwistStamped, WrenchStamped
        from nav_msgs.msg import Odometry
        from std_msgs.msg import Float64MultiArray
        from std_srvs.srv import Trigger

        self._rclpy, self._SetParametersResult = rclpy, SetParametersResult
        self.loop = LawLoop(scenario, controller)
        self.scenario, self.plane = scenario, messages.plane_of(scenario.plant)
        self.node = Node("quasivel_controller")
        self._WrenchStamped, self._Float64MultiArray, self._DiagnosticArray = WrenchStamped, Float64MultiArray, DiagnosticArray
        n = self.loop.n
        self._timer = None
        self._diag_level, self._diag_at = None, 0
        for name, (default, description) in PARAMETERS.items():
            if name == "period":
                default = self.loop.period
            elif name == "odometry_timeout":
                default = 5.0 * self.loop.period
            self._declare(name, default, description)
        for field in _gain_fields(self.loop.law.controller):
            value = getattr(self.loop.law.controller, field)
            self._declare(_GAIN_PARAM.get(field, field), [] if value is None else [float(v) for v in value],
                          f"gain {field} of {self.loop.law.controller.name}, one per DOF ([] for none)", dynamic=True)
        self._read_parameters()
        given = {name: p.value for name, p in self.node.get_parameters_by_prefix("").items()
                 if name != "use_sim_time"}
        reason = self._check(given, quiet=True)  # the values given with -p name:=value, checked as a change is
        if reason:
            raise ConfigError(reason, source="--ros-args", key=None)
        self.node.add_on_set_parameters_callback(self._on_set_parameters)

        self.pub_wrench = self.node.create_publisher(WrenchStamped, "wrench", 10)
        self.pub_thrusters = self.node.create_publisher(Float64MultiArray, "thrusters", 10) if self.loop.allocation else None
        self.pub_diag = self.node.create_publisher(DiagnosticArray, "diagnostics", 10)
        self.node.create_subscription(Odometry, "odometry", self._on_odometry, 10)
        self.node.create_subscription(TwistStamped, "cmd_vel", self._on_cmd_vel, 10)
        self.node.create_subscription(AccelStamped, "cmd_accel", self._on_cmd_accel, 10)
        self.node.create_service(Trigger, "reset_integrator", self._on_reset)
        if self.loop.guidance is not None:
            from geometry_msgs.msg import PoseStamped
            from nav_msgs.msg import Path

            self.node.create_subscription(PoseStamped, "goal_pose", self._on_goal_pose, 10)
            self.node.create_subscription(Path, "path", self._on_path, 10)

        self._odom = None          # (stamp_ns, eta, nu, arrival_ns) of the last good odometry
        self._last_stamp = None    # stamp of the last odometry a command was computed for (trigger = odometry)
        self._last = None          # (tau, f_cmd) last published
        self._cmd_vel = None       # (stamp_ns, nu_d); self._cmd_vel_prev the one before
        self._cmd_vel_prev = None
        self._cmd_accel = None
        self._fault = None
        self._tau0 = np.zeros(n)
        self._start_timer()

    # ------------------------------------------------------------------ parameters
    def _declare(self, name, default, description, dynamic=False):
        from rcl_interfaces.msg import ParameterDescriptor

        self.node.declare_parameter(name, default, ParameterDescriptor(description=description,
                                                                       dynamic_typing=dynamic))

    def _read_parameters(self):
        get = lambda name: self.node.get_parameter(name).value  # noqa: E731
        self.trigger, self.convention = get("trigger"), get("convention")
        self.timeout, self.on_fault, self.frame_id = get("odometry_timeout"), get("on_fault"), get("frame_id")
        self.diagnostics_period = get("diagnostics_period")

    def _on_set_parameters(self, params):
        """Check every new value before any is taken: a bad one is refused with its reason, the old kept."""
        changes = {p.name: p.value for p in params}
        try:
            reason = self._check(changes)
        except Exception as exc:  # noqa: BLE001 - any failure refuses the change, never kills the node
            reason = str(exc)
        if reason:
            self.node.get_logger().error(f"parameter refused: {reason}")
            return self._SetParametersResult(successful=False, reason=reason)
        return self._SetParametersResult(successful=True)

    def _check(self, changes, quiet=False) -> str | None:
        ctrl = self.loop.law.controller
        gains, period = {}, self.loop.period
        for name, value in changes.items():
            if name == "trigger" and value not in ("timer", "odometry"):
                return f"trigger must be 'timer' or 'odometry', got {value!r}"
            if name == "convention" and value not in frames.CONVENTIONS:
                return f"convention must be one of {', '.join(frames.CONVENTIONS)}, got {value!r}"
            if name == "on_fault" and value not in ("zero", "hold"):
                return f"on_fault must be 'zero' or 'hold', got {value!r}"
            if name in ("period", "odometry_timeout", "diagnostics_period", "path_speed"):
                if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
                    return f"{name} must be a finite number > 0 ({'m/s' if name == 'path_speed' else 's'}), got {value!r}"
                if name == "period":
                    period = float(value)
            field = {v: k for k, v in _GAIN_PARAM.items()}.get(name, name)
            if field in _gain_fields(ctrl):
                if isinstance(value, (str, bool, int, float)) or value is None:
                    return f"{name} must be a list of {self.loop.n} numbers, one per DOF, got {value!r}"
                if len(value) == 0:
                    if field in ("k_D", "k_I", "Lambda") or field in getattr(ctrl, "GAINS", ()):
                        return f"{name} must be a list of {self.loop.n} numbers, one per DOF, got []"
                    gains[field] = None
                else:
                    gains[field] = np.array([float(v) for v in value])
        if gains or period != self.loop.period:
            new = dataclasses.replace(ctrl, **gains) if gains else ctrl  # the controller's own checks
            self._apply(new, period)
        for name, attr in (("trigger", "trigger"), ("convention", "convention"), ("odometry_timeout", "timeout"),
                           ("on_fault", "on_fault"), ("frame_id", "frame_id"),
                           ("diagnostics_period", "diagnostics_period")):
            if name in changes:
                setattr(self, attr, changes[name])
        if "trigger" in changes or "period" in changes:
            self._start_timer()
        if not quiet:
            self.node.get_logger().info("parameters set: " + ", ".join(f"{k} = {v}" for k, v in changes.items()))
        return None

    def _apply(self, controller, period):
        from ..control import RealTimeLaw

        law = RealTimeLaw(controller, period=period)  # raises with the controller's reason; the old law stays
        self.loop.law, self.loop.period = law, law.period
        if self.loop.guidance is not None:  # the reference model steps over the new period
            self.loop.guidance.hold = max(1, round(law.period / self.loop.guidance.dt))

    def _start_timer(self):
        if self._timer is not None:
            self.node.destroy_timer(self._timer)
            self._timer = None
        if self.trigger == "timer":
            self._timer = self.node.create_timer(self.loop.period, self._on_timer)

    # ------------------------------------------------------------------ inputs
    def _on_odometry(self, msg):
        now = self.node.get_clock().now().nanoseconds
        stamp = messages.stamp_ns(msg.header.stamp)
        try:
            eta, nu = messages.odometry_to_state(msg, self.convention, self.plane)
        except ValueError as exc:
            self._odom = None
            self._publish_fault(stamp, str(exc))
            return
        self._odom = (stamp, eta, nu, now)
        if self.trigger == "odometry":
            if stamp == self._last_stamp and self._last is not None:  # the same tick again: the same command
                self._publish(stamp, *self._last)
                return
            self._tick(stamp, eta, nu)

    def _on_cmd_vel(self, msg):
        try:
            nu_d = messages.twist_to_nu(msg, self.convention, self.plane)
        except ValueError as exc:
            self.node.get_logger().error(str(exc))
            return
        self._cmd_vel_prev, self._cmd_vel = self._cmd_vel, (messages.stamp_ns(msg.header.stamp), nu_d)

    def _on_cmd_accel(self, msg):
        try:
            self._cmd_accel = messages.accel_to_nu_dot(msg, self.convention, self.plane)
        except ValueError as exc:
            self.node.get_logger().error(str(exc))

    def _on_goal_pose(self, msg):
        from .goals import goal_to_eta

        try:
            eta = goal_to_eta(msg, self.convention, self.plane)
        except ValueError as exc:
            self.node.get_logger().error(f"goal_pose not used: {exc}")
            return
        self.loop.guidance.set_setpoint(eta)
        self.node.get_logger().info(f"goal_pose: holding {np.round(eta, 4).tolist()} (NED, as eta)")

    def _on_path(self, msg):
        from ..errors import ConfigError as _ConfigError
        from .goals import path_to_points

        try:
            points = path_to_points(msg, self.convention, self.plane)
            self.loop.guidance.set_path(points, float(self.node.get_parameter("path_speed").value),
                                        self.node.get_clock().now().nanoseconds * 1e-9)
        except (ValueError, _ConfigError) as exc:
            self.node.get_logger().error(f"path not used: {exc}")
            return
        self.node.get_logger().info(f"path: {len(points)} waypoints at {self.node.get_parameter('path_speed').value} m/s")

    def _on_reset(self, request, response):
        self.loop.reset_integrator()
        response.success, response.message = True, "integrator reset: z = 0"
        return response

    def _on_timer(self):
        now = self.node.get_clock().now().nanoseconds
        if self._odom is None:
            self._publish_fault(now, "no odometry yet" if self._fault is None else self._fault)
            return
        stamp, eta, nu, arrival = self._odom
        age = (now - arrival) * 1e-9
        if age > self.timeout:
            self._publish_fault(now, f"odometry is stale: the last one arrived {age:.3g} s ago "
                                     f"(odometry_timeout {self.timeout:g} s)", age=age)
            return
        self._tick(now, eta, nu, age=age)

    # ------------------------------------------------------------------ the tick
    def _desired(self, t_ns):
        if self._cmd_vel is None:
            return None, None
        s1, v1 = self._cmd_vel
        if self._cmd_accel is not None:
            return v1, self._cmd_accel
        if self._cmd_vel_prev is not None and s1 > self._cmd_vel_prev[0]:
            s0, v0 = self._cmd_vel_prev
            return v1, (v1 - v0) / ((s1 - s0) * 1e-9)
        return v1, np.zeros_like(v1)

    def _tick(self, t_ns, eta, nu, age=0.0):
        nu_d, nu_d_dot = self._desired(t_ns)
        try:
            cmd = self.loop.step(t_ns * 1e-9, eta, nu, nu_d, nu_d_dot)
        except Exception as exc:  # noqa: BLE001 - a bad input never kills the node
            self._publish_fault(t_ns, f"law not evaluated: {exc}")
            return
        self._fault = None
        self._last_stamp = t_ns
        self._last = (cmd.tau.copy(), None if cmd.f_cmd is None else cmd.f_cmd.copy())
        self._publish(t_ns, *self._last)
        self._diagnose(t_ns, 0, "ok", cmd=cmd, age=age)

    def _publish(self, t_ns, tau, f_cmd):
        w = self._WrenchStamped()
        messages.to_stamp(t_ns, w.header.stamp)
        w.header.frame_id = self.frame_id
        self.pub_wrench.publish(messages.wrench_msg(w, tau, self.convention, self.plane))
        if self.pub_thrusters is not None and f_cmd is not None:
            m = self._Float64MultiArray()
            m.data = [float(v) for v in f_cmd]
            self.pub_thrusters.publish(m)

    def _publish_fault(self, t_ns, reason, age=None):
        if reason != self._fault:
            self.node.get_logger().error(reason)
        self._fault = reason
        if self.on_fault == "hold" and self._last is not None:
            self._publish(t_ns, *self._last)
        else:
            k = len(self.loop.f_min) if self.loop.allocation else 0
            self._publish(t_ns, self._tau0, np.zeros(k) if k else None)
        self._diagnose(t_ns, 2, reason, age=age)

    def _diagnose(self, t_ns, level, message, cmd=None, age=None):
        now = self.node.get_clock().now().nanoseconds
        key = (level, message if level else None)  # a new level, or a new fault, at once
        if key == self._diag_level and (now - self._diag_at) * 1e-9 < self.diagnostics_period:
            return
        self._diag_level, self._diag_at = key, now
        from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

        arr = self._DiagnosticArray()
        messages.to_stamp(t_ns, arr.header.stamp)
        st = DiagnosticStatus(level=bytes([level]), name="quasivel_controller", message=message,
                              hardware_id=self.scenario.plant.name)
        values = [("trigger", self.trigger), ("controller", self.loop.law.controller.name)]
        if age is not None:
            values.append(("odometry_age", f"{age:.6g}"))
        if cmd is not None:
            tau_max = self.loop.law.controller.tau_max
            sat = 0.0 if tau_max is None else float(np.mean(np.abs(cmd.tau_cmd) > tau_max))
            values += [("saturation", f"{sat:.6g}"), ("lyapunov", f"{cmd.lyapunov:.9g}"),
                       ("z", " ".join(f"{v:.9g}" for v in self.loop.z))]
        st.values = [KeyValue(key=k, value=v) for k, v in values]
        arr.status = [st]
        self.pub_diag.publish(arr)


def spin_controller(scenario, controller: str | None = None, ros_args=()) -> int:
    """Run the node until interrupted (Ctrl-C) or ROS shuts down; returns the exit code.

    Parameters
    ----------
    scenario : Scenario
        Whose law runs.
    controller : str, optional
        Another controller of the scenario (``"pid"``, ...).
    ros_args : sequence of str
        ROS's arguments, from ``--ros-args`` on.
    """
    rclpy = messages.require_rclpy()
    rclpy.init(args=["quasivel_controller", *ros_args])
    try:
        node = ControllerNode(scenario, controller)
        node.node.get_logger().info(
            f"{scenario.name}: {node.loop.law.controller.name} at {1.0 / node.loop.period:g} Hz, trigger = "
            f"{node.trigger}, convention = {node.convention}")
        rclpy.spin(node.node)
    except KeyboardInterrupt:
        pass
    except rclpy.executors.ExternalShutdownException:
        pass
    finally:
        if rclpy.ok():
            rclpy.shutdown()
    return 0
