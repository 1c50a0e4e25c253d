"""ROS 2 nodes: lockstep ticks per second, the controller's latency, the simulator's real-time factor.

    .venv/bin/python benchmarks/ros2.py [--ticks 5000]

* lockstep: `quasivel ros2 controller case3 -p trigger:=odometry` and `quasivel ros2 simulator case3
  --lockstep` (h = 1 ms: one RK4 step per tick) and the same for bluerov2_current (h = 0.1 s: ten RK4
  steps, the QP allocation, the sensors); ticks per second from two runs of different length (the
  start-up cancels), against the baseline measured here: the same loop in one process, no ROS
  (PlantStepper + LawLoop);
* latency: a probe node publishes odometry to the controller (trigger = odometry) and times the
  wrench coming back (a round trip, an upper bound of arrival-to-publication), median and p99;
* real-time factor: the simulator of bluerov2_current (sensors on) at --real-time-factor 1000 with a
  controller on odometry: simulated seconds per wall-clock second it reaches.

Runs on this machine's loopback (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, ROS_DOMAIN_ID 97).
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import time

import numpy as np

os.environ.update(ROS_DOMAIN_ID="97", ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
QV = [sys.executable, "-m", "quasivel", "ros2"]


def _controller(name, ns):
    return subprocess.Popen([*QV, "controller", name, "--ros-args", "-r", f"__ns:=/{ns}", "-p", "trigger:=odometry"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def _sim_wall(name, ns, t_final, *extra):
    t0 = time.perf_counter()
    subprocess.run([*QV, "simulator", name, *extra, "--t-final", repr(t_final), "--timeout", "60", "--ros-args",
                    "-r", f"__ns:=/{ns}"], check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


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
        short = _sim_wall(name, f"bench_{name}", 10 * period, "--lockstep")
        long = _sim_wall(name, f"bench_{name}", (ticks + 10) * period, "--lockstep")
    finally:
        ctrl.terminate()
        ctrl.wait(10)
    return ticks / (long - short)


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
    rtt = []
    try:
        t_end = time.monotonic() + 60
        while pub.get_subscription_count() == 0 and time.monotonic() < t_end:
            rclpy.spin_once(node, timeout_sec=0.05)
        for k in range(samples + 50):
            m = messages.state_to_odometry(Odometry(), np.zeros(6), np.zeros(6), "enu_flu", None)
            messages.to_stamp((k + 1) * 1_000_000, m.header.stamp)
            sent = time.perf_counter()
            pub.publish(m)
            deadline = sent + 1.0
            while (k + 1) * 1_000_000 not in got and time.perf_counter() < deadline:
                rclpy.spin_once(node, timeout_sec=0.001)
            if k >= 50 and (k + 1) * 1_000_000 in got:  # the first 50 warm the path
                rtt.append(got[(k + 1) * 1_000_000] - sent)
    finally:
        node.destroy_node()
        rclpy.shutdown()
        ctrl.terminate()
        ctrl.wait(10)
    return np.array(rtt)


def real_time_factor(seconds):
    ctrl = _controller("bluerov2_current", "bench_rtf")
    try:
        short = _sim_wall("bluerov2_current", "bench_rtf", 1.0, "--real-time-factor", "1000")
        long = _sim_wall("bluerov2_current", "bench_rtf", 1.0 + seconds, "--real-time-factor", "1000")
    finally:
        ctrl.terminate()
        ctrl.wait(10)
    return seconds / (long - short)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=5000)
    a = ap.parse_args()
    for name, period, ticks in (("case3", 1e-3, a.ticks), ("bluerov2_current", 0.1, max(a.ticks // 10, 100))):
        base = in_process(name, ticks)
        ros = lockstep(name, ticks, period)
        print(f"lockstep {name:17s}: {ros:7.0f} ticks/s over ROS 2 ({ros * period:.3g}x real time); "
              f"in one process without ROS {base:7.0f} ticks/s; ratio {ros / base:.2f}")
    rtt = latency(2000)
    print(f"controller round trip (odometry -> wrench, {rtt.size} samples): median {np.median(rtt) * 1e3:.3f} ms, "
          f"p99 {np.percentile(rtt, 99) * 1e3:.3f} ms, max {rtt.max() * 1e3:.3f} ms")
    print(f"simulator real-time factor, bluerov2_current with sensors, at --real-time-factor 1000: "
          f"{real_time_factor(20.0):.1f}x")


if __name__ == "__main__":
    main()
