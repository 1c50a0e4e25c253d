"""ROS 2 nodes: lockstep ticks per second, the controller's latency, the simulator's real-time factor.

    .venv/bin/python benchmarks/ros2.py [--ticks 5000]

* baseline: bare rclpy, two processes, an Odometry out and an empty WrenchStamped back, nothing
  computed: the most round trips per second this machine's DDS allows (a lockstep tick is one);
* lockstep: `quasivel ros2 controller case3 -p trigger:=odometry` and `quasivel ros2 simulator case3
  --lockstep` (h = 1 ms: one RK4 step per tick) and the same for bluerov2_current (h = 0.1 s: ten RK4
  steps, the QP allocation, the sensors); ticks per second as the simulator reports them for its
  loop (first tick to last, start-up excluded), against the baseline measured here: the same loop in
  one process, no ROS (PlantStepper + LawLoop);
* latency: a probe node publishes odometry to the controller (trigger = odometry) and times the
  wrench coming back (a round trip, an upper bound of arrival-to-publication), median and p99;
* real-time factor: the simulator of bluerov2_current (sensors, thrusters, current) asked for
  --real-time-factor 1000 with no controller (zero thrust): simulated seconds per wall-clock second it
  reaches. (With a controller at that factor every command comes a tick late, which this scenario's
  gains do not tolerate.)

Runs on this machine's loopback (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, ROS_DOMAIN_ID 97).
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import time

import numpy as np

os.environ.update(ROS_DOMAIN_ID="97", ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
QV = [sys.executable, "-m", "quasivel", "ros2"]


def _controller(name, ns):
    return subprocess.Popen([*QV, "controller", name, "--ros-args", "-r", f"__ns:=/{ns}", "-p", "trigger:=odometry"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def _sim_rate(name, ns, t_final, *extra):
    """(ticks/s, real-time factor) the simulator reports for its loop (from the first tick to the last)."""
    p = subprocess.run([*QV, "simulator", name, *extra, "--t-final", repr(t_final), "--timeout", "60", "--ros-args",
                        "-r", f"__ns:=/{ns}"], check=True, capture_output=True, text=True)
    m = re.search(r"([0-9.]+) ticks/s, real-time factor ([0-9.e+]+)", p.stderr + p.stdout)
    return float(m.group(1)), float(m.group(2))


def _echo():
    """The far end of :func:`ping_pong`: answer each Odometry with an empty WrenchStamped."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from geometry_msgs.msg import WrenchStamped
    from nav_msgs.msg import Odometry

    rclpy.init()
    node = rclpy.create_node("echo", namespace="/bench_pp")
    pub = node.create_publisher(WrenchStamped, "wrench", 10)
    node.create_subscription(Odometry, "odometry", lambda m: pub.publish(WrenchStamped()), 10)
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    ex.spin()


def ping_pong(n):
    """Round trips per second of bare rclpy between two processes (an Odometry out, a WrenchStamped back,
    nothing computed): the ceiling of a lockstep loop on this machine's DDS."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from geometry_msgs.msg import WrenchStamped
    from nav_msgs.msg import Odometry

    echo = subprocess.Popen([sys.executable, __file__, "--echo"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    rclpy.init()
    node = rclpy.create_node("ping", namespace="/bench_pp")
    got = [0]
    node.create_subscription(WrenchStamped, "wrench", lambda m: got.__setitem__(0, got[0] + 1), 10)
    pub = node.create_publisher(Odometry, "odometry", 10)
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    try:
        t_end = time.monotonic() + 60
        while (pub.get_subscription_count() == 0 or got[0] == 0) and time.monotonic() < t_end:
            pub.publish(Odometry())
            ex.spin_once(timeout_sec=0.05)
        t0 = time.perf_counter()
        for _ in range(n):
            c = got[0]
            pub.publish(Odometry())
            while got[0] == c:
                ex.spin_once(timeout_sec=1.0)
        return n / (time.perf_counter() - t0)
    finally:
        node.destroy_node()
        rclpy.shutdown()
        echo.terminate()
        echo.wait(10)


def in_process(name, ticks):
    import quasivel as qv
    from quasivel.ros2.law_loop import LawLoop
    from quasivel.sim.stepper import PlantStepper

    sc = qv.load_scenario(name)
    st, loop = PlantStepper.from_scenario(sc), LawLoop(sc)
    t0 = time.perf_counter()
    for _ in range(ticks):
        cmd = loop.step(st.t, *st.measurement())
        st.advance(tau=cmd.tau, f_cmd=cmd.f_cmd)
    return ticks / (time.perf_counter() - t0)


def lockstep(name, ticks, period):
    ctrl = _controller(name, f"bench_{name}")
    try:
        return _sim_rate(name, f"bench_{name}", ticks * period, "--lockstep")[0]
    finally:
        ctrl.terminate()
        ctrl.wait(10)


def latency(samples):
    import rclpy
    from geometry_msgs.msg import WrenchStamped
    from nav_msgs.msg import Odometry

    from quasivel.ros2 import messages

    ctrl = _controller("case3", "bench_lat")
    rclpy.init()
    node = rclpy.create_node("probe", namespace="/bench_lat")
    got = {}
    node.create_subscription(WrenchStamped, "wrench", lambda m: got.setdefault(messages.stamp_ns(m.header.stamp),
                                                                                time.perf_counter()), 10)
    pub = node.create_publisher(Odometry, "odometry", 10)
    from rclpy.executors import SingleThreadedExecutor

    ex = SingleThreadedExecutor()
    ex.add_node(node)
    rtt = []
    try:
        t_end = time.monotonic() + 60
        while pub.get_subscription_count() == 0 and time.monotonic() < t_end:
            ex.spin_once(timeout_sec=0.05)
        for k in range(samples + 50):
            m = messages.state_to_odometry(Odometry(), np.zeros(6), np.zeros(6), "enu_flu", None)
            messages.to_stamp((k + 1) * 1_000_000, m.header.stamp)
            sent = time.perf_counter()
            pub.publish(m)
            deadline = sent + 1.0
            while (k + 1) * 1_000_000 not in got and time.perf_counter() < deadline:
                ex.spin_once(timeout_sec=0.001)
            if k >= 50 and (k + 1) * 1_000_000 in got:  # the first 50 warm the path
                rtt.append(got[(k + 1) * 1_000_000] - sent)
    finally:
        node.destroy_node()
        rclpy.shutdown()
        ctrl.terminate()
        ctrl.wait(10)
    return np.array(rtt)


def real_time_factor(seconds):
    """The simulator alone (no controller: zero thrust, the vehicle drifts in the current), asked for 1000x."""
    p = subprocess.run([*QV, "simulator", "bluerov2_current", "--real-time-factor", "1000", "--t-final", repr(seconds),
                        "--timeout", "1", "--ros-args", "-r", "__ns:=/bench_rtf"], check=True, capture_output=True,
                       text=True)
    return float(re.search(r"real-time factor ([0-9.e+]+)", p.stderr + p.stdout).group(1))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=5000)
    ap.add_argument("--echo", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.echo:
        return _echo()
    pp = ping_pong(3000)
    print(f"bare rclpy round trip between two processes (Odometry out, WrenchStamped back): {pp:7.0f} per s, "
          f"the ceiling of a lockstep loop here")
    for name, period, ticks in (("case3", 1e-3, a.ticks), ("bluerov2_current", 0.1, max(a.ticks // 10, 100))):
        base = in_process(name, ticks)
        ros = lockstep(name, ticks, period)
        print(f"lockstep {name:17s}: {ros:7.0f} ticks/s over ROS 2 ({ros * period:.3g}x real time); "
              f"in one process without ROS {base:7.0f} ticks/s (ratio {ros / base:.2f}); "
              f"against the bare round trip {ros / pp:.2f}")
    rtt = latency(2000)
    print(f"controller round trip (odometry -> wrench, {rtt.size} samples): median {np.median(rtt) * 1e3:.3f} ms, "
          f"p99 {np.percentile(rtt, 99) * 1e3:.3f} ms, max {rtt.max() * 1e3:.3f} ms")
    print(f"simulator real-time factor, bluerov2_current with sensors, alone, asked for 1000x: "
          f"{real_time_factor(20.0):.1f}x")


if __name__ == "__main__":
    main()
