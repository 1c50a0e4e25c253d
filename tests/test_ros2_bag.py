"""rosbag2 out (`quasivel run --format bag`) and in (`quasivel replay`), with hostile bags."""

import json
import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pytest

from quasivel.ros2.bag import read_bag, write_bag

QV = [sys.executable, "-m", "quasivel"]
TRACKING = ("iae", "rms_last_10s", "max_abs_error_after_5s", "max_abs_error_after_10s")


def _qv(*args):
    return subprocess.run([*QV, *args], capture_output=True, text=True, timeout=600)


@pytest.mark.parametrize("name,extra,convention", [("bluerov2_current", [], "enu_flu"),
                                                   ("case3_vertical", ["--t-final", "5"], "ned_frd")])
def test_a_bag_written_by_run_and_replayed_reproduces_the_metrics(tmp_path, name, extra, convention):
    run = _qv("run", name, "--out", str(tmp_path / "run"), "--format", "csv,bag", "--no-plots",
              "--convention", convention, *extra)
    assert run.returncode == 0, run.stderr
    bag = tmp_path / "run" / "trajectory.bag"
    assert (bag / "metadata.yaml").is_file() and list(bag.glob("*.mcap"))
    rep = _qv("replay", str(bag), "--scenario", name, "--out", str(tmp_path / "replay"), "--convention", convention)
    assert rep.returncode == 0, rep.stderr
    a = json.loads((tmp_path / "run" / "summary.json").read_text())
    b = json.loads((tmp_path / "replay" / "summary.json").read_text())
    assert a["axes"].keys() == b["axes"].keys()
    for axis in a["axes"]:
        for key in TRACKING:
            if a["axes"][axis][key] is None:  # a window the run is too short for
                assert b["axes"][axis][key] is None
                continue
            assert b["axes"][axis][key] == pytest.approx(a["axes"][axis][key], rel=1e-12, abs=1e-15), (axis, key)
    for f in ("trajectory.csv", "report.html", "velocity_errors.png"):
        assert (tmp_path / "replay" / f).is_file()


def _fake(t, eta=None, nu=None):
    t = np.asarray(t, dtype=float)
    K = t.size
    return SimpleNamespace(t=t, eta=np.zeros((K, 6)) if eta is None else eta, nu=np.zeros((K, 6)) if nu is None else nu,
                           nu_d=np.zeros((K, 6)), tau_cmd=np.zeros((K, 6)), thrust_cmd=None)


def _backwards_bag(path):
    """Odometry received in order whose header stamps go back (0, 0.1, 0.05, 0.2 s), as a clock jump records it."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    from quasivel.ros2.bag import typestore

    ts = typestore()
    T = ts.types
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        c = w.add_connection("/odometry", "nav_msgs/msg/Odometry", typestore=ts)
        for k, stamp in enumerate([0.0, 0.1, 0.05, 0.2]):
            sec, ns = divmod(round(stamp * 1e9), 10**9)
            m = T["nav_msgs/msg/Odometry"](
                header=T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=sec, nanosec=ns), frame_id="w"),
                child_frame_id="b",
                pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=T["geometry_msgs/msg/Pose"](
                    position=T["geometry_msgs/msg/Point"](x=0.0, y=0.0, z=0.0),
                    orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)), covariance=np.zeros(36)),
                twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=T["geometry_msgs/msg/Twist"](
                    linear=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
                    angular=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)), covariance=np.zeros(36)))
            w.write(c, k * 100_000_000, ts.serialize_cdr(m, "nav_msgs/msg/Odometry"))


def test_hostile_bags_get_one_line_errors(tmp_path):
    _backwards_bag(tmp_path / "backwards")
    nu = np.zeros((3, 6))
    nu[1, 2] = np.nan
    write_bag(_fake([0.0, 0.1, 0.2], nu=nu), tmp_path / "nan")
    write_bag(_fake([0.0, 0.1, 0.2, 0.3, 1.3, 1.4, 1.5]), tmp_path / "gaps")
    cases = {
        "backwards": "stamps out of order",
        "nan": "message 1 (t = 0.1 s) holds a non-finite number",
        "missing": "no such bag",
    }
    for bag, message in cases.items():
        p = _qv("replay", str(tmp_path / bag), "--scenario", "case3", "--out", str(tmp_path / f"o_{bag}"),
                *(["--cmd-vel", "none"] if bag == "backwards" else []))
        assert p.returncode != 0 and "Traceback" not in p.stderr, p.stderr
        assert message in p.stderr and len(p.stderr.strip().splitlines()) == 1, p.stderr
    p = _qv("replay", str(tmp_path / "gaps"), "--scenario", "case3", "--out", str(tmp_path / "o_topic"),
            "--odometry", "/bluerov2/odom")
    assert p.returncode != 0 and "no topic /bluerov2/odom; the bag has /cmd_vel" in p.stderr, p.stderr
    p = _qv("replay", str(tmp_path / "gaps"), "--scenario", "case3", "--out", str(tmp_path / "o_gaps"), "--no-plots")
    assert p.returncode == 0, p.stderr
    assert "1 gap(s) in /odometry" in p.stderr and "the longest 1 s at t = 0.3 s" in p.stderr
    not_a_bag = tmp_path / "file.txt"
    not_a_bag.write_text("hello")
    p = _qv("replay", str(not_a_bag), "--scenario", "case3", "--out", str(tmp_path / "o_file"))
    assert p.returncode != 0 and "not a readable rosbag2" in p.stderr and "Traceback" not in p.stderr


def test_read_bag_gives_back_what_was_written(tmp_path):
    rng = np.random.default_rng(3)
    eta = np.column_stack([rng.normal(size=(20, 3)), rng.uniform(-1, 1, (20, 3))])
    nu = rng.normal(size=(20, 6))
    fake = _fake(np.arange(20) * 0.1, eta=eta, nu=nu)
    for convention in ("enu_flu", "ned_frd"):
        write_bag(fake, tmp_path / convention, convention=convention)
        rec = read_bag(tmp_path / convention, convention=convention)
        np.testing.assert_allclose(rec.t, fake.t, atol=1e-9)
        np.testing.assert_allclose(rec.eta, eta, atol=1e-14)
        np.testing.assert_array_equal(rec.nu, nu)
