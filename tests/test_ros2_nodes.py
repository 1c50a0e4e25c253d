"""The ROS 2 nodes as users start them: `quasivel ros2 controller|simulator` in their own processes.

Traffic stays on this machine (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST), in a ROS_DOMAIN_ID of this
test process, and in a namespace of each test; every wait is bounded.
"""

import csv
import itertools
import math
import os
import subprocess
import sys
import time

import numpy as np
import pytest

import quasivel as qv
from quasivel.sim.simulate import simulate_closed_loop

DOMAIN = str(10 + os.getpid() % 90)
_count = itertools.count()


def _env():
    env = os.environ.copy()
    env.update(ROS_DOMAIN_ID=DOMAIN, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")
    return env


def _ns():
    return f"qv{os.getpid()}_{next(_count)}"


def _cmd(node, scenario, ns, *options, params=()):
    args = [sys.executable, "-m", "quasivel", "ros2", node, scenario, *options, "--ros-args", "-r", f"__ns:=/{ns}"]
    for p in params:
        args += ["-p", p]
    return args


def _start(node, scenario, ns, *options, params=()):
    return subprocess.Popen(_cmd(node, scenario, ns, *options, params=params), env=_env(), stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)


def _stop(proc):
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(10)
    return proc.stdout.read() if proc.stdout else ""


def _read_csv(path):
    with open(path) as f:
        rows = list(csv.reader(f))
    return rows[0], np.array(rows[1:], dtype=float)


def _kernel_rows(name, t_final):
    sc = qv.load_scenario(name)
    res = simulate_closed_loop(sc.plant, sc.controller, sc.reference,
                               **{**sc.options, "integrator": "discrete", "t_final": t_final})
    hold = round(sc.control_period / sc.options["dt"])
    return sc, res, np.column_stack([res.t, res.eta, res.nu])[::hold]


@pytest.mark.parametrize("convention", ["enu_flu", "ned_frd"])
@pytest.mark.parametrize("name", ["case3", "bluerov2_current"])
def test_lockstep_closed_loop_equals_quasivel_run(name, convention, tmp_path):
    """Controller (trigger = odometry) and simulator in lockstep over 20 s == the compiled run, discrete z."""
    ns, out = _ns(), tmp_path / "sim.csv"
    ctrl = _start("controller", name, ns, params=["trigger:=odometry", f"convention:={convention}"])
    try:
        sim = subprocess.run(_cmd("simulator", name, ns, "--lockstep", "--t-final", "20", "--timeout", "60",
                                  "--out", str(out), params=[f"convention:={convention}"]),
                             env=_env(), capture_output=True, text=True, timeout=600)
    finally:
        log = _stop(ctrl)
    assert sim.returncode == 0, sim.stderr + log
    _, rows = _read_csv(out)
    sc, _, ref = _kernel_rows(name, 20.0)
    assert rows.shape == ref.shape
    n = sc.plant.dof
    scale = np.concatenate([[1.0], np.full(n, np.abs(ref[:, 1 : n + 1]).max()), np.full(n, np.abs(ref[:, n + 1 :]).max())])
    err = np.abs(rows - ref) / scale
    print(f"{name} {convention}: largest difference from quasivel run {err.max():.3g} of the scale")
    assert err.max() <= 1e-9


@pytest.mark.parametrize("name", ["rexrov_square", "bluerov2_station_keeping"])
def test_lockstep_with_a_pose_reference_equals_quasivel_run(name, tmp_path):
    """The outer loop and the reference model in the controller node (GuidanceLoop) == the compiled cascade."""
    test_lockstep_closed_loop_equals_quasivel_run(name, "enu_flu", tmp_path)


def test_goal_pose_and_path_reach_the_guidance(tmp_path):
    """A goal_pose and a path, in ENU, become the NED setpoint and waypoints of the node's outer loop."""
    ns = _ns()
    ctrl = _start("controller", "bluerov2_station_keeping", ns)
    probe = Probe(ns)
    try:
        from geometry_msgs.msg import PoseStamped
        from nav_msgs.msg import Path

        goal_pub = probe.node.create_publisher(PoseStamped, "goal_pose", 10)
        path_pub = probe.node.create_publisher(Path, "path", 10)
        assert probe.until(lambda: len(probe.wrench) > 3, 60, publish=probe.odometry), "no wrench"
        goal = PoseStamped()
        goal.pose.position.x, goal.pose.position.y, goal.pose.position.z = 2.0, 1.0, -3.0  # ENU: east, north, up
        goal.pose.orientation.w = 1.0  # ROS yaw 0 = facing east = NED psi pi/2
        path = Path()
        for east, north in ((0.0, 0.0), (0.0, 5.0), (3.0, 5.0)):
            p = PoseStamped()
            p.pose.position.x, p.pose.position.y, p.pose.position.z = east, north, -2.0
            p.pose.orientation.w = 1.0
            path.poses.append(p)
        probe.spin(1.0, publish=lambda: (probe.odometry(), goal_pub.publish(goal)), every=0.2)
        probe.spin(1.0, publish=lambda: (probe.odometry(), path_pub.publish(path)), every=0.2)
        bad = Path()
        bad.poses.append(path.poses[0])
        probe.spin(0.6, publish=lambda: (probe.odometry(), path_pub.publish(bad)), every=0.2)
        alive = ctrl.poll() is None
    finally:
        probe.close()
        log = _stop(ctrl)
    assert alive, log
    assert "goal_pose: holding [1.0, 2.0, 3.0, 0.0, -0.0, 1.5708]" in log or \
        "goal_pose: holding [1.0, 2.0, 3.0, 0.0, 0.0, 1.5708]" in log, log
    assert "path: 3 waypoints at 0.2 m/s" in log, log
    assert "path not used: a path needs at least 2 poses, got 1" in log, log


def test_lockstep_without_a_controller_is_a_one_line_error():
    sim = subprocess.run(_cmd("simulator", "case3", _ns(), "--lockstep", "--timeout", "2"), env=_env(),
                         capture_output=True, text=True, timeout=120)
    assert sim.returncode != 0
    assert "Traceback" not in sim.stderr
    assert "no controller subscribed to odometry within --timeout 2 s" in sim.stderr


def test_real_time_mode_converges_like_lockstep(tmp_path):
    """Simulator at 4x real time, the controller answering each odometry: RMS error over the last 5 s
    within 2x the lockstep (= compiled) run's."""
    name, ns, out = "bluerov2_current", _ns(), tmp_path / "rt.csv"
    ctrl = _start("controller", name, ns, params=["trigger:=odometry"])
    try:
        time.sleep(1.0)
        sim = subprocess.run(_cmd("simulator", name, ns, "--real-time-factor", "4", "--t-final", "20",
                                  "--out", str(out)), env=_env(), capture_output=True, text=True, timeout=300)
    finally:
        log = _stop(ctrl)
    assert sim.returncode == 0, sim.stderr + log
    _, rows = _read_csv(out)
    sc, res, ref = _kernel_rows(name, 20.0)
    nu_d = sc.reference(rows[:, 0])
    last = rows[:, 0] >= 15.0 - 1e-9
    rms_rt = np.sqrt(np.mean((nu_d[last] - rows[last, 7:]) ** 2))
    last_k = ref[:, 0] >= 15.0 - 1e-9
    rms_ls = np.sqrt(np.mean((sc.reference(ref[last_k, 0]) - ref[last_k, 7:]) ** 2))
    print(f"real time: RMS {rms_rt:.4g}, lockstep {rms_ls:.4g}")
    assert rms_rt <= 2.0 * rms_ls


# ----------------------------------------------------------------------------- faults, with a probe node here
class Probe:
    """A node in this process: publishes odometry, records wrench and diagnostics, calls services."""

    def __init__(self, ns):
        os.environ.update(ROS_DOMAIN_ID=DOMAIN, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import WrenchStamped
        from nav_msgs.msg import Odometry

        self.rclpy, self.Odometry = rclpy, Odometry
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx)
        self.node = rclpy.create_node("probe", namespace=f"/{ns}", context=self.ctx)
        self.executor = rclpy.executors.SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)
        self.pub = self.node.create_publisher(Odometry, "odometry", 10)
        self.wrench, self.diag = [], []
        self.node.create_subscription(WrenchStamped, "wrench", self.wrench.append, 50)
        self.node.create_subscription(DiagnosticArray, "diagnostics", self.diag.append, 50)

    def odometry(self, eta=(0, 0, 0, 0, 0, math.pi), nu=(0.1, 0, 0, 0, 0, 0), nan=False):
        from quasivel.ros2 import messages

        m = messages.state_to_odometry(self.Odometry(), np.array(eta, float), np.array(nu, float), "enu_flu", None)
        if nan:
            m.twist.twist.linear.x = float("nan")
        m.header.stamp = self.node.get_clock().now().to_msg()
        self.pub.publish(m)

    def spin(self, seconds, publish=None, every=0.05):
        end, nxt = time.monotonic() + seconds, 0.0
        while time.monotonic() < end:
            if publish and time.monotonic() >= nxt:
                publish()
                nxt = time.monotonic() + every
            self.executor.spin_once(timeout_sec=0.01)

    def until(self, what, seconds, publish=None):
        """Spin until ``what()`` is true (at most ``seconds``); returns whether it became true."""
        end, nxt = time.monotonic() + seconds, 0.0
        while time.monotonic() < end:
            if what():
                return True
            if publish and time.monotonic() >= nxt:
                publish()
                nxt = time.monotonic() + 0.05
            self.executor.spin_once(timeout_sec=0.01)
        return what()

    def call(self, srv_type, name, request, seconds=20):
        cli = self.node.create_client(srv_type, name)
        assert cli.wait_for_service(timeout_sec=seconds), f"service {name} not there"
        fut = cli.call_async(request)
        self.executor.spin_until_future_complete(fut, timeout_sec=seconds)
        assert fut.done(), f"service {name} did not answer"
        return fut.result()

    def last_status(self):
        return self.diag[-1].status[0] if self.diag else None

    def close(self):
        self.node.destroy_node()
        self.rclpy.shutdown(context=self.ctx)


def _level(status):
    return status.level[0] if isinstance(status.level, (bytes, bytearray)) else int(status.level)


@pytest.fixture
def controller_and_probe():
    ns = _ns()
    ctrl = _start("controller", "bluerov2_current", ns)
    probe = Probe(ns)
    yield ctrl, probe, ns
    probe.close()
    _stop(ctrl)


def test_controller_faults_stale_and_nan_odometry(controller_and_probe):
    ctrl, probe, _ = controller_and_probe
    ok = lambda: probe.last_status() is not None and _level(probe.last_status()) == 0  # noqa: E731
    assert probe.until(ok, 60, publish=probe.odometry), "no OK diagnostic with good odometry"
    probe.wrench.clear()
    probe.spin(0.5, publish=probe.odometry)
    assert any(abs(w.wrench.force.x) > 0 for w in probe.wrench)
    # a non-finite field: not used, zero wrench, ERROR naming it; the node stays up
    probe.diag.clear()
    nan = lambda: probe.odometry(nan=True)  # noqa: E731
    error = lambda: probe.last_status() is not None and _level(probe.last_status()) == 2  # noqa: E731
    assert probe.until(error, 10, publish=nan)
    assert "non-finite" in probe.last_status().message
    probe.wrench.clear()
    probe.spin(0.4, publish=nan)
    assert probe.wrench and all(w.wrench.force.x == 0.0 and w.wrench.torque.z == 0.0 for w in probe.wrench[-2:])
    # good odometry again: it recovers
    probe.diag.clear()
    assert probe.until(ok, 10, publish=probe.odometry)
    # odometry stops: stale after odometry_timeout (5 periods = 0.5 s), zero wrench, ERROR
    probe.diag.clear()
    stale = lambda: error() and "stale" in probe.last_status().message  # noqa: E731
    assert probe.until(stale, 10)
    probe.wrench.clear()
    probe.spin(0.3)
    assert probe.wrench and all(w.wrench.force.x == 0.0 for w in probe.wrench)
    assert ctrl.poll() is None, "the controller died"


def test_controller_parameters_are_checked_and_the_integrator_resets(controller_and_probe):
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import GetParameters, SetParameters
    from std_srvs.srv import Trigger

    ctrl, probe, ns = controller_and_probe
    node = f"/{ns}/quasivel_controller"

    def set_(name, values):
        v = ParameterValue(type=ParameterType.PARAMETER_DOUBLE_ARRAY, double_array_value=values)
        return probe.call(SetParameters, f"{node}/set_parameters",
                          SetParameters.Request(parameters=[Parameter(name=name, value=v)])).results[0]

    def get(name):
        return list(probe.call(GetParameters, f"{node}/get_parameters",
                               GetParameters.Request(names=[name])).values[0].double_array_value)

    old = get("Lambda")
    bad = set_("Lambda", [0.0, 1.0, 1.0, 2.0, 2.0, 2.0])
    assert not bad.successful and "Lambda" in bad.reason
    assert get("Lambda") == old
    bad = set_("k_D", [1.0, 2.0])
    assert not bad.successful and "6" in bad.reason
    good = set_("k_D", [25.0, 25.0, 35.0, 3.0, 2.5, 4.0])
    assert good.successful, good.reason
    assert get("k_D") == [25.0, 25.0, 35.0, 3.0, 2.5, 4.0]
    assert ctrl.poll() is None, _stop(ctrl)
    res = probe.call(Trigger, f"/{ns}/reset_integrator", Trigger.Request())
    assert res.success and "z = 0" in res.message


def test_simulator_killed_and_restarted_the_controller_recovers(controller_and_probe):
    ctrl, probe, ns = controller_and_probe
    ok = lambda: probe.last_status() is not None and _level(probe.last_status()) == 0  # noqa: E731
    sim = _start("simulator", "bluerov2_current", ns)
    try:
        assert probe.until(ok, 60), "no OK diagnostic with the simulator running"
        sim.kill()
        sim.wait(10)
        probe.diag.clear()
        stale = lambda: (probe.last_status() is not None and _level(probe.last_status()) == 2  # noqa: E731
                         and "stale" in probe.last_status().message)
        assert probe.until(stale, 10)
        sim = _start("simulator", "bluerov2_current", ns)
        probe.diag.clear()
        assert probe.until(ok, 60), "the controller did not recover when the simulator came back"
        assert ctrl.poll() is None
    finally:
        _stop(sim)


def test_ros2_without_rclpy_says_what_to_install(tmp_path):
    """quasivel ros2 in an environment without rclpy: one line naming the extra."""
    blocker = tmp_path / "rclpy"
    blocker.mkdir()
    (blocker / "__init__.py").write_text("raise ImportError('No module named rclpy')\n")
    env = {**_env(), "PYTHONPATH": f"{tmp_path}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    p = subprocess.run([sys.executable, "-m", "quasivel", "ros2", "controller", "case3"], env=env,
                       capture_output=True, text=True, timeout=120)
    assert p.returncode != 0
    assert "Traceback" not in p.stderr
    assert "pip install 'quasivel[ros2]'" in p.stderr and len(p.stderr.strip().splitlines()) == 1
