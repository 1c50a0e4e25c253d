"""The node ``quasivel_simulator``: a scenario's plant on ROS 2 topics (docs/ros2.md).

The plant is :class:`quasivel.sim.stepper.PlantStepper` (current, thrusters with their dynamics,
sensors with their noise, bias and delay). Out: ``odometry`` (``nav_msgs/Odometry``, the sensor
model's measurement, once per control period), ``odometry/truth`` (the true state) and ``/clock``
(``rosgraph_msgs/Clock``, the simulated time). In: ``thrusters`` (``std_msgs/Float64MultiArray``, N)
for a vehicle with allocation, else ``wrench`` (``geometry_msgs/WrenchStamped``); with allocation
a ``wrench`` is allocated here when no thruster command came.

* lockstep: publish the odometry of tick k stamped ``t_k = k h`` (and ``/clock`` at ``t_k``), wait for
  the command stamped ``t_k`` (``WrenchStamped``'s header; a ``thrusters`` message after the
  odometry of tick k counts for tick k), hold it over ``[t_k, t_k + h)``, advance. A controller that
  does not answer within ``timeout`` seconds stops the simulator with a one-line error.
* real time (``real_time_factor`` X): a wall-clock timer at ``h / X``; the last command is held, zero
  after ``command_timeout`` simulated seconds without one.
"""

from __future__ import annotations

import csv
import math
import time

import numpy as np

from ..errors import ConfigError, QuasivelError, SimulationError
from ..sim.stepper import PlantStepper
from . import frames, messages

__all__ = ["SimulatorNode", "spin_simulator", "PARAMETERS"]

#: The node's parameters: name -> (default, description).
PARAMETERS = {
    "convention": ("enu_flu", "frames of the messages: 'enu_flu' (REP 103) or 'ned_frd' (Fossen)"),
    "world_frame": ("world", "header.frame_id of odometry"),
    "body_frame": ("base_link", "child_frame_id of odometry"),
    "command_timeout": (None, "real time: hold the last command this long (simulated s), then zero; default 5 periods"),
}


class ControllerTimeout(QuasivelError):
    """In lockstep, no command came for a tick within the timeout."""


class SimulatorNode:
    """The ``quasivel_simulator`` node of a scenario (run with :func:`spin_simulator`)."""

    def __init__(self, scenario, *, lockstep: bool, real_time_factor: float = 1.0, timeout: float = 10.0,
                 t_final: float | None = None, out: str | None = None):
        messages.require_rclpy()
        from rclpy.node import Node
        from rcl_interfaces.msg import ParameterDescriptor
        from geometry_msgs.msg import WrenchStamped
        from nav_msgs.msg import Odometry
        from rosgraph_msgs.msg import Clock
        from std_msgs.msg import Float64MultiArray

        for key, value in (("--real-time-factor", real_time_factor), ("--timeout", timeout)):
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(f"must be a finite number > 0, got {value!r}", source=key)
        self.scenario = scenario
        self.stepper = PlantStepper.from_scenario(scenario)
        self.plane = messages.plane_of(scenario.plant)
        self.lockstep, self.rtf, self.timeout = lockstep, float(real_time_factor), float(timeout)
        self.t_final = t_final
        self.node = Node("quasivel_simulator")
        self.executor = _executor()
        self.executor.add_node(self.node)
        for name, (default, description) in PARAMETERS.items():
            if name == "command_timeout":
                default = 5.0 * self.stepper.period
            self.node.declare_parameter(name, default, ParameterDescriptor(description=description))
        get = lambda name: self.node.get_parameter(name).value  # noqa: E731
        self.convention = frames.check_convention(get("convention")) if get("convention") in frames.CONVENTIONS \
            else self._bad("convention", get("convention"))
        self.world_frame, self.body_frame = get("world_frame"), get("body_frame")
        self.command_timeout = float(get("command_timeout"))
        self._Odometry, self._Clock = Odometry, Clock
        self.pub_odom = self.node.create_publisher(Odometry, "odometry", 10)
        self.pub_truth = self.node.create_publisher(Odometry, "odometry/truth", 10)
        self.pub_clock = self.node.create_publisher(Clock, "/clock", 10)
        self._subs = [self.node.create_subscription(WrenchStamped, "wrench", self._on_wrench, 10)]
        if self.stepper.allocation:
            self._subs.append(self.node.create_subscription(Float64MultiArray, "thrusters", self._on_thrusters, 10))
        self._period_ns = round(self.stepper.period * 1e9)
        # the last wrench: (its stamp, tau, the simulated time it arrived at); the last thrusters message:
        # (the tick whose odometry it followed, the stamp of the wrench before it, f_cmd, its arrival time)
        self._wrench = self._thrust = None
        self._tick_sent, self._sent_ns = -1, 0
        self._writer = self._file = None
        if out:
            self._file = open(out, "w", newline="")
            self._writer = csv.writer(self._file)
            n = scenario.plant.dof
            names = _state_names(n, self.plane)
            self._writer.writerow(["t", *names])

    def _spin(self, timeout_sec):
        """One round of callbacks on the node's own executor (``rclpy.spin_once`` would add and remove the
        node on the global one at every call, a third of a lockstep tick)."""
        self.executor.spin_once(timeout_sec=timeout_sec)

    def _bad(self, name, value):
        raise ConfigError(f"must be one of {', '.join(frames.CONVENTIONS)}, got {value!r}", source="--ros-args",
                          key=name)

    # ------------------------------------------------------------------ inputs
    def _on_wrench(self, msg):
        try:
            tau = messages.wrench_to_tau(msg, self.convention, self.plane)
        except ValueError as exc:
            self.node.get_logger().error(f"{exc}: ignored")
            return
        self._wrench = (messages.stamp_ns(msg.header.stamp), tau, self._sent_ns)

    def _on_thrusters(self, msg):
        f = np.array(msg.data, dtype=float)
        if f.shape != self.stepper.f.shape or not np.all(np.isfinite(f)):
            self.node.get_logger().error(f"thrusters: need {self.stepper.f.size} finite numbers (N), got "
                                         f"{len(msg.data)}: ignored")
            return
        self._thrust = (self._tick_sent, None if self._wrench is None else self._wrench[0], f, self._sent_ns)

    # ------------------------------------------------------------------ outputs
    def _publish_state(self):
        st = self.stepper
        t_ns = st.tick * self._period_ns
        eta, nu = st.truth()
        if self._writer is not None:
            self._writer.writerow([repr(st.t), *(repr(float(v)) for v in eta), *(repr(float(v)) for v in nu)])
        for pub, state, q in ((self.pub_truth, None, st.quaternion), (self.pub_odom, st.measurement(), None)):
            if pub is self.pub_truth and pub.get_subscription_count() == 0:
                continue  # a publish costs a third of a millisecond here even with no one listening
            e, v = (eta, nu) if state is None else state
            msg = self._Odometry()
            messages.to_stamp(t_ns, msg.header.stamp)
            msg.header.frame_id, msg.child_frame_id = self.world_frame, self.body_frame
            pub.publish(messages.state_to_odometry(msg, e, v, self.convention, self.plane, q))
        self._tick_sent, self._sent_ns = st.tick, t_ns
        if self.pub_clock.get_subscription_count():  # after the odometry: a node on simulated time sees it first
            clock = self._Clock()
            messages.to_stamp(t_ns, clock.clock)
            self.pub_clock.publish(clock)
        return t_ns

    def _command_for(self, tick, t_ns):
        """The command of this tick if it has come: ("f", f_cmd) or ("tau", tau), else None."""
        th = self._thrust
        if self.stepper.allocation and th is not None and th[0] == tick and th[1] in (None, t_ns):
            return ("f", th[2])
        if self.stepper.allocation and self._subs[1].get_publisher_count() > 0:
            return None  # a controller that sends thrust commands: wait for them, not for its wrench
        if self._wrench is not None and self._wrench[0] == t_ns:
            return ("tau", self._wrench[1])
        return None

    def _apply(self, cmd):
        kind, value = cmd
        if kind == "f":
            self.stepper.advance(f_cmd=value)
        else:
            self.stepper.advance(tau=value)

    def _done(self):
        return self.t_final is not None and self.stepper.t >= self.t_final - 0.5 * self.stepper.dt

    # ------------------------------------------------------------------ the loops
    def run_lockstep(self, rclpy):
        """Tick by tick until ``t_final`` (or forever); raises ControllerTimeout when no command comes.

        Parameters
        ----------
        rclpy : module
            The imported ``rclpy`` (its context is initialised).
        """
        st = self.stepper
        self._wait_for_controller(rclpy)
        while rclpy.ok():
            tick = st.tick
            t_ns = self._publish_state()
            if self._done():
                break
            deadline = time.monotonic() + self.timeout
            resend = time.monotonic() + 0.5
            cmd = None
            while cmd is None:
                self._spin(timeout_sec=0.05)
                cmd = self._command_for(tick, t_ns)
                now = time.monotonic()
                if cmd is None and now > deadline:
                    raise ControllerTimeout(
                        f"lockstep: no command for t = {t_ns * 1e-9:g} s within --timeout {self.timeout:g} s: is "
                        f"quasivel_controller running with trigger = odometry on the same topics and ROS_DOMAIN_ID?")
                if cmd is None and now > resend:  # a message lost at start-up: the controller answers a repeat alike
                    self._publish_state()
                    resend = now + 0.5
            self._apply(cmd)

    def _connected(self) -> bool:
        """A controller is subscribed to our odometry and we to its commands (both directions matched)."""
        return self.pub_odom.get_subscription_count() > 0 and any(s.get_publisher_count() > 0 for s in self._subs)

    def _wait_for_controller(self, rclpy, required=True):
        deadline = time.monotonic() + self.timeout
        while rclpy.ok() and not self._connected():
            if time.monotonic() > deadline:
                if not required:
                    self.node.get_logger().warning(f"no controller connected within --timeout {self.timeout:g} s: "
                                                   "starting anyway, with zero command")
                    return
                raise ControllerTimeout(f"lockstep: no controller subscribed to odometry within --timeout "
                                        f"{self.timeout:g} s (same ROS_DOMAIN_ID and topics?)")
            self._spin(timeout_sec=0.05)

    def run_real_time(self, rclpy):
        """A wall-clock timer at h / X; the last command held, zero after ``command_timeout``.

        Parameters
        ----------
        rclpy : module
            The imported ``rclpy`` (its context is initialised).
        """
        st = self.stepper
        zero = ("f", np.zeros_like(st.f)) if st.allocation else ("tau", np.zeros(st.n))

        wall = st.period / self.rtf

        def tick():
            tick_k = st.tick
            t_ns = self._publish_state()
            if self._done():
                raise _Finished
            # a controller that answers within half a (wall-clock) period gets its command applied at t_k,
            # as in lockstep; a slower one's last command is held
            give_up = time.monotonic() + 0.5 * wall
            while self._command_for(tick_k, t_ns) is None and time.monotonic() < give_up:
                self._spin(timeout_sec=max(0.0, min(0.002, give_up - time.monotonic())))
            cmd = self._command_for(tick_k, t_ns)
            if cmd is None:  # late: the last command held, zero once it is older than command_timeout
                self.late += 1
                cmd, at = zero, None
                if st.allocation and self._thrust is not None:
                    cmd, at = ("f", self._thrust[2]), self._thrust[3]
                elif self._wrench is not None:
                    cmd, at = ("tau", self._wrench[1]), self._wrench[2]
                if at is None or (t_ns - at) * 1e-9 > self.command_timeout:
                    cmd = zero
            self._apply(cmd)

        self.late = 0
        self._wait_for_controller(rclpy, required=False)  # the clock starts when a controller is there
        period = st.period / self.rtf
        next_t = time.monotonic()
        try:
            while rclpy.ok():
                tick()
                next_t += period
                while True:
                    left = next_t - time.monotonic()
                    self._spin(timeout_sec=max(left, 0.0))
                    if left <= 0:
                        break
        except _Finished:
            pass
        if self.late:
            self.node.get_logger().warning(f"{self.late} of {st.tick} ticks without their own command within half a "
                                           "period: the last one was held")

    def close(self):
        if self._file is not None:
            self._file.close()


def _executor():
    """A single-threaded executor of the node's own (``rclpy.spin_once`` would add and remove the node on
    the global executor at every call)."""
    from rclpy.executors import SingleThreadedExecutor

    return SingleThreadedExecutor()


class _Finished(Exception):
    pass


def _state_names(n, plane):
    if plane is None:
        return ["x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r"]
    if plane == "horizontal":
        return ["x", "y", "psi", "u", "v", "r"]
    return ["x", "z", "theta", "u", "w", "q"]


def spin_simulator(scenario, *, lockstep=False, real_time_factor=1.0, timeout=10.0, t_final=None, out=None,
                   ros_args=()) -> int:
    """Run the node (lockstep or real time) until ``t_final``, Ctrl-C or ROS's shutdown; returns 0.

    Parameters
    ----------
    scenario : Scenario
        Whose plant runs.
    lockstep : bool
        Tick by tick with the controller (else real time).
    real_time_factor : float
        Simulated seconds per wall-clock second, in real time.
    timeout : float
        Seconds to wait for a controller (and, in lockstep, for each command).
    t_final : float, optional
        Stop after this much simulated time; default never.
    out : str, optional
        A CSV file for the true state at every tick.
    ros_args : sequence of str
        ROS's arguments, from ``--ros-args`` on.
    """
    rclpy = messages.require_rclpy()
    rclpy.init(args=["quasivel_simulator", *ros_args])
    sim = None
    try:
        sim = SimulatorNode(scenario, lockstep=lockstep, real_time_factor=real_time_factor, timeout=timeout,
                            t_final=t_final, out=out)
        mode = "lockstep" if lockstep else f"real time x{real_time_factor:g}"
        sim.node.get_logger().info(f"{scenario.name}: {scenario.plant.name}, {mode}, h = {sim.stepper.period:g} s, "
                                   f"convention = {sim.convention}")
        t0 = time.perf_counter()
        tick0 = sim.stepper.tick
        try:
            if lockstep:
                sim.run_lockstep(rclpy)
            else:
                sim.run_real_time(rclpy)
        finally:
            wall = time.perf_counter() - t0
            ticks = sim.stepper.tick - tick0
            if ticks and rclpy.ok():
                sim.node.get_logger().info(
                    f"{ticks} ticks, {sim.stepper.t:g} s simulated in {wall:.3f} s: {ticks / wall:.0f} ticks/s, "
                    f"real-time factor {sim.stepper.t / wall:.3g}")
    except KeyboardInterrupt:
        pass
    except SimulationError:
        raise
    finally:
        if sim is not None:
            sim.close()
        if rclpy.ok():
            rclpy.shutdown()
    return 0
