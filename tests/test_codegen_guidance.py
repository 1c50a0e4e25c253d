"""``quasivel codegen`` of a pose reference: the generated guidance (qv_guidance.c), compiled with gcc and
loaded with ctypes, against :class:`~quasivel.guidance.online.GuidanceLoop` (the NumPy reference model and
outer loop, which share no code with the generator); and the C cascade, guidance then law, against the
compiled kernel's logged tau_cmd of ``bluerov2_station_keeping``.
"""

from __future__ import annotations

import ctypes
import subprocess
import zlib

import numpy as np
import pytest
from click.testing import CliRunner

import quasivel as qv
from quasivel.cli import main
from quasivel.codegen import write_c_law
from quasivel.codegen.c_guidance import GUIDANCE_CODES, c_guidance, write_c_guidance
from quasivel.guidance.online import GuidanceLoop
from quasivel.sim.scenarios import scenario_from_dict
from test_codegen import CFLAGS, CLaw, _gcc

RTOL = 1e-12


class CGuidance:
    """The generated guidance compiled into a shared library and loaded with ctypes."""

    def __init__(self, directory, n):
        lib = directory / "libqv_guidance.so"
        res = subprocess.run([_gcc(), *CFLAGS, "-pedantic", str(directory / "qv_guidance.c"), "-o", str(lib), "-lm"],
                             capture_output=True, text=True)
        assert res.returncode == 0, f"gcc failed:\n{res.stderr}"
        self.lib = ctypes.CDLL(str(lib))
        self.n = n
        dp = ctypes.POINTER(ctypes.c_double)
        self.lib.qv_guidance_size.restype = ctypes.c_size_t
        self.lib.qv_guidance_init.argtypes = [ctypes.c_void_p]
        self.lib.qv_guidance_init.restype = None
        self.lib.qv_guidance_step.argtypes = [ctypes.c_void_p, ctypes.c_double, dp, dp, dp, dp]
        self.lib.qv_guidance_step.restype = ctypes.c_int
        self.lib.qv_guidance_set_setpoint.argtypes = [ctypes.c_void_p, dp]
        self.lib.qv_guidance_set_setpoint.restype = ctypes.c_int
        for f in ("qv_guidance_desired_pose", "qv_guidance_state"):
            getattr(self.lib, f).argtypes = [ctypes.c_void_p, dp]
            getattr(self.lib, f).restype = None
        self.state = (ctypes.c_double * (self.lib.qv_guidance_size() // 8 + 1))()
        self.lib.qv_guidance_init(self.state)

    @staticmethod
    def _p(a):
        return a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))

    def step(self, t, eta, nu):
        nu_d, nu_d_dot = np.full(self.n, np.nan), np.full(self.n, np.nan)
        code = self.lib.qv_guidance_step(self.state, float(t), *(self._p(np.ascontiguousarray(a, dtype=float))
                                                                 for a in (eta, nu)), self._p(nu_d), self._p(nu_d_dot))
        return code, nu_d, nu_d_dot

    def set_setpoint(self, pose):
        return self.lib.qv_guidance_set_setpoint(self.state, self._p(np.ascontiguousarray(pose, dtype=float)))

    def desired_pose(self):
        out = np.empty(self.n)
        self.lib.qv_guidance_desired_pose(self.state, self._p(out))
        return out

    def model_state(self):
        out = np.empty(3 * self.n)
        self.lib.qv_guidance_state(self.state, self._p(out))
        return out

    def raw(self) -> bytes:
        return bytes(self.state)


def _build(tmp_path, sc) -> CGuidance:
    write_c_guidance(sc, tmp_path)
    return CGuidance(tmp_path, sc.reference.dof)


def _loop(sc) -> GuidanceLoop:
    """The scenario's GuidanceLoop, built as :class:`quasivel.ros2.law_loop.LawLoop` builds it."""
    dt = float(sc.options.get("dt") or sc.control_period)
    return GuidanceLoop(sc.reference, dt, max(1, round(sc.control_period / dt)), sc.options.get("attitude", "euler"))


def _measurements(rng, sc, ticks, turns=2):
    """Random measurements about the reference's poses: a random walk with noise, the first angles ``turns``
    whole turns away from the target's (the unwrapping), roll and pitch within +-1.2 rad."""
    n = sc.reference.dof
    lin = 3 if n == 6 else 2
    span = np.ptp(sc.reference.poses, axis=0) + 1.0
    eta = sc.reference.poses[0] + np.cumsum(rng.normal(size=(ticks, n)), axis=0) * 0.05 * span
    eta += rng.normal(size=(ticks, n)) * 0.1
    ang = slice(lin, n)
    eta[:, ang] += 2.0 * np.pi * turns
    if n == 6:
        eta[:, 3:5] = np.clip(eta[:, 3:5] - 2.0 * np.pi * turns, -1.2, 1.2)
    nu = rng.normal(size=(ticks, n)) * np.r_[np.full(lin, 0.3), np.full(n - lin, 0.2)]
    return eta, nu


def _side_by_side(g: CGuidance, loop: GuidanceLoop, times, eta, nu):
    """Step both on the measurements; the largest differences of nu_d and nu_d_dot, each over its own scale,
    and of the reference model's state."""
    P, C = [], []
    dx = 0.0
    for t, e, v in zip(times, eta, nu):
        code, a, a_dot = g.step(t, e, v)
        assert code == 0
        b, b_dot = loop.step(t, e, v)
        P.append(np.r_[b, b_dot])
        C.append(np.r_[a, a_dot])
        np.testing.assert_array_equal(g.desired_pose(), loop.desired_pose)  # eta_d: the state, to the bit
        dx = max(dx, np.max(np.abs(g.model_state() - loop.state)) / (1.0 + np.max(np.abs(loop.state))))
    P, C = np.array(P), np.array(C)
    n = g.n
    err = [np.max(np.abs(C[:, s] - P[:, s])) / max(np.max(np.abs(P[:, s])), 1e-300)
           for s in (slice(0, n), slice(n, 2 * n))]
    return err[0], err[1], dx


def _horizontal(kind="waypoints"):
    ref = ({"type": "waypoints", "points": [[0, 0], [3, 0], [3, 2], [-1, 2]], "speed": 0.2} if kind == "waypoints"
           else {"type": "pose", "setpoint": [1.0, -0.5, 3.0]})
    return scenario_from_dict({"name": "h", "vehicle": "cybership2", "dt": 0.01, "control_period": 0.05,
                               "eta0": [0.2, -0.1, -3.0],
                               "controller": {"type": "gvc", "k_D": [10.0] * 3, "k_I": [10.0] * 3,
                                              "Lambda": [1.5] * 3},
                               "reference": ref, "guidance": {"K_p": [0.3, 0.3, 0.8],
                                                              "reference_model": {"omega": [0.2, 0.2, 0.5],
                                                                                  "v_max": 0.15, "a_max": 0.03}}},
                              name="h")


def _vertical():
    return scenario_from_dict({"name": "v", "vehicle": "underwater_250", "plane": "vertical", "dt": 0.001,
                               "control_period": 0.01,
                               "controller": {"type": "gvc", "k_D": [10.0] * 3, "k_I": [10.0] * 3,
                                              "Lambda": [1.5] * 3},
                               "reference": {"type": "pose", "setpoint": [2.0, 1.0, 0.3]},
                               "guidance": {"K_p": [0.4, 0.4, 1.0], "reference_model": {"a_max": 0.02}}},
                              name="v")


CASES = {
    "bluerov2_station_keeping": lambda: qv.load_scenario("bluerov2_station_keeping"),  # 6 DOF, a setpoint
    "bluerov2_lawnmower": lambda: qv.load_scenario("bluerov2_lawnmower"),  # 6 DOF, waypoints: a table
    "rexrov_square": lambda: qv.load_scenario("rexrov_square"),
    "horizontal_waypoints": _horizontal,  # with v_max and a_max both reached
    "horizontal_setpoint": lambda: _horizontal("pose"),
    "vertical_setpoint": _vertical,
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_c_guidance_is_guidance_loop_on_random_measurements(tmp_path, case, capsys):
    """nu_d and nu_d_dot of the C to 1e-12 of their scale at each tick; the reference model's state too."""
    sc = CASES[case]()
    g, loop = _build(tmp_path, sc), _loop(sc)
    rng = np.random.default_rng(zlib.crc32(case.encode()))
    ticks = 1500
    eta, nu = _measurements(rng, sc, ticks)
    period = loop.hold * loop.dt
    # the ticks cover the target's whole table (and past it), with one stamp between two ticks
    times = np.arange(ticks) * max(period, (sc.reference.times[-1] + 20.0) / ticks)
    times[ticks // 2:] += 0.37 * period
    e1, e2, dx = _side_by_side(g, loop, times, eta, nu)
    with capsys.disabled():
        print(f"\n{case}: max |nu_d C - Python| / max |nu_d| = {e1:.2e}, nu_d_dot {e2:.2e}, state {dx:.2e}")
    assert e1 <= RTOL and e2 <= RTOL and dx <= RTOL


def test_station_keeping_cascade_is_the_kernel_s_run(tmp_path, capsys):
    """bluerov2_station_keeping (the DVL-like noise, 10 Hz, allocation, the discrete integrator): at each tick
    the C guidance matches GuidanceLoop on the logged measurement, and the C law chained after it gives the
    kernel's logged tau_cmd."""
    from quasivel.ros2.law_loop import LawLoop
    from quasivel.sim.stepper import PlantStepper

    sc = qv.load_scenario("bluerov2_station_keeping")
    t_final = 60.0
    r = sc.simulate(t_final=t_final)
    write_c_law(sc, tmp_path)
    g, law, loop = _build(tmp_path, sc), CLaw(tmp_path, 6), _loop(sc)
    st, plant_loop = PlantStepper.from_scenario(sc), LawLoop(sc)  # measurements as the kernel's run takes them
    times, eta, nu, gap, scale = [], [], [], 0.0, 0.0
    while st.t < t_final - 1e-9:
        t, (e, v) = st.t, st.measurement()
        times.append(t), eta.append(e), nu.append(v)
        code, nu_d, nu_d_dot = g.step(t, e, v)
        assert code == 0
        code, _ = law.step(e, v, nu_d, nu_d_dot)
        assert code == 0
        i = int(np.argmin(np.abs(r.t - t)))
        assert abs(r.t[i] - t) < 1e-9
        gap = max(gap, np.max(np.abs(law.tau_cmd() - r.tau_cmd[i])))
        scale = max(scale, np.max(np.abs(r.tau_cmd[i])))
        st.advance(f_cmd=plant_loop.step(t, e, v).f_cmd)
    assert len(times) == round(t_final / sc.control_period)
    e1, e2, dx = _side_by_side(CGuidance(tmp_path, 6), loop, times, eta, nu)
    with capsys.disabled():
        print(f"\nstation keeping, {len(times)} ticks: nu_d {e1:.2e}, nu_d_dot {e2:.2e} of their scale; "
              f"C cascade tau_cmd - kernel's {gap / scale:.2e} of max |tau_cmd| = {scale:.4g}")
    assert e1 <= RTOL and e2 <= RTOL and dx <= RTOL
    assert gap <= RTOL * scale


def test_unwrapping_and_start_at_the_first_measurement(tmp_path):
    """The first step starts the model at rest at the measured pose, the target's heading a whole number of
    turns nearer; nu_d at that step is the outer loop's at eta_d = eta."""
    sc = _horizontal("pose")  # target psi = 3.0 rad
    g = _build(tmp_path, sc)
    eta = np.array([0.5, 0.5, -3.0 + 4.0 * np.pi])  # two turns up, and across +-pi from the target
    code, nu_d, _ = g.step(0.0, eta, np.zeros(3))
    assert code == 0
    np.testing.assert_array_equal(g.desired_pose(), eta)
    assert np.all(nu_d == 0.0)  # at rest on the desired pose
    # the model heads for 3.0 - 6 pi (0.28 rad away, the short way), not for 3.0 (12 rad away)
    for k in range(1, 2000):
        g.step(0.05 * k, eta, np.zeros(3))
    assert abs(g.model_state()[2] - (3.0 + 4.0 * np.pi - 2.0 * np.pi)) < 1e-3


@pytest.mark.parametrize("psi0", [0.0, 2.0 * np.pi])
def test_angle_edges_half_turn_ties_and_errors_beyond_pi(tmp_path, psi0):
    """The target's psi is pi and the first measured psi 0 or 2 pi: half a turn exactly, which numpy's round
    takes to the even number of turns (C's round would not); then roll and yaw errors across +-4 pi, which
    the outer loop wraps to [-pi, pi) as numpy's % does."""
    sc = qv.load_scenario("bluerov2_station_keeping")  # setpoint psi = 3.141592653589793
    g, loop = _build(tmp_path, sc), _loop(sc)
    rng = np.random.default_rng(11)
    ticks = 400
    eta = np.tile([0.0, 0.0, 0.0, 0.0, 0.0, psi0], (ticks, 1))
    eta[1:, [3, 5]] += rng.uniform(-4.0 * np.pi, 4.0 * np.pi, size=(ticks - 1, 2))
    eta[1:, 4] = rng.uniform(-1.2, 1.2, size=ticks - 1)
    nu = rng.normal(size=(ticks, 6)) * 0.2
    e1, e2, dx = _side_by_side(g, loop, np.arange(ticks) * 0.1, eta, nu)
    assert e1 <= RTOL and e2 <= RTOL and dx <= RTOL


def test_set_setpoint_is_guidance_loop_s(tmp_path):
    """A new setpoint while running (ROS's goal_pose): the model continues from its state, as GuidanceLoop."""
    sc = qv.load_scenario("bluerov2_lawnmower")
    g, loop = _build(tmp_path, sc), _loop(sc)
    rng = np.random.default_rng(5)
    eta, nu = _measurements(rng, sc, 400)
    times = np.arange(400) * 0.1
    _side_by_side(g, loop, times[:100], eta[:100], nu[:100])
    pose = [4.0, -2.0, 3.0, 0.1, -0.1, -2.5 + 6.0 * np.pi]
    assert g.set_setpoint(np.array(pose)) == 0
    loop.set_setpoint(pose)
    e1, e2, dx = _side_by_side(g, loop, times[100:], eta[100:], nu[100:])
    assert e1 <= RTOL and e2 <= RTOL and dx <= RTOL
    before = g.raw()
    assert g.set_setpoint(np.array([np.nan, 0, 0, 0, 0, 0])) == GUIDANCE_CODES["QV_G_ERR_ETA"]
    assert g.set_setpoint(np.array([2e7, 0, 0, 0, 0, 0])) == GUIDANCE_CODES["QV_G_ERR_ETA"]
    assert g.raw() == before


def test_bad_inputs_and_the_singularity_leave_the_state_unchanged(tmp_path):
    sc = qv.load_scenario("bluerov2_station_keeping")
    g = _build(tmp_path, sc)
    eta, nu = np.array([0.0, 0, 0, 0, 0, np.pi]), np.zeros(6)
    for first in (True, False):
        before = g.raw()
        for t, e, v, code in ((np.nan, eta, nu, "QV_G_ERR_T"), (np.inf, eta, nu, "QV_G_ERR_T"),
                              (0.0, np.r_[eta[:5], np.nan], nu, "QV_G_ERR_ETA"),
                              (0.0, eta, np.r_[nu[:2], -np.inf, nu[3:]], "QV_G_ERR_NU"),
                              (0.0, np.r_[eta[:4], np.pi / 2, eta[5]], nu, "QV_G_ERR_SINGULAR")):
            c, nu_d, nu_d_dot = g.step(t, e, v)
            assert c == GUIDANCE_CODES[code], code
            assert np.all(np.isnan(nu_d)) and np.all(np.isnan(nu_d_dot))  # nothing written
            assert g.raw() == before  # not started by a refused first step
        if first:
            assert g.step(0.0, eta, nu)[0] == 0
    with pytest.raises(ValueError, match="singular"):  # the Python's refusal of the same pitch
        _loop(sc).step(0.0, np.r_[eta[:4], np.pi / 2, eta[5]], nu)


def _quaternion():
    return scenario_from_dict({**_raw("bluerov2_station_keeping"), "simulation": {"attitude": "quaternion"}},
                              name="q")


@pytest.mark.parametrize("case", ["bluerov2_station_keeping", "bluerov2_lawnmower"])
def test_the_quaternion_outer_loop_is_guidance_loop_s_also_at_pitch_90(tmp_path, case, capsys):
    """(G1q)-(G2q) with [simulation] attitude = "quaternion": C == GuidanceLoop(attitude="quaternion") on
    random measurements with the pitch anywhere in [-pi/2, pi/2], pitch +-90 deg exactly among them."""
    sc = scenario_from_dict({**_raw(case), "simulation": {"attitude": "quaternion"}}, name="q")
    gen = c_guidance(sc)
    assert gen.quaternion and "#define QV_G_QUATERNION 1" in gen.header
    g, loop = _build(tmp_path, sc), _loop(sc)
    assert loop.attitude == "quaternion"
    rng = np.random.default_rng(zlib.crc32(case.encode()) + 1)
    ticks = 1500
    eta, nu = _measurements(rng, sc, ticks)
    eta[:, 4] = rng.uniform(-np.pi / 2, np.pi / 2, size=ticks)
    eta[::7, 4] = np.pi / 2
    eta[3::7, 4] = -np.pi / 2
    times = np.arange(ticks) * max(0.1, (sc.reference.times[-1] + 20.0) / ticks)
    e1, e2, dx = _side_by_side(g, loop, times, eta, nu)
    with capsys.disabled():
        print(f"\n{case} (quaternion): nu_d {e1:.2e}, nu_d_dot {e2:.2e} of their scale, state {dx:.2e}")
    assert e1 <= RTOL and e2 <= RTOL and dx <= RTOL


def test_a_velocity_reference_is_refused_in_one_line_and_euler_is_the_default():
    with pytest.raises(qv.ConfigError, match="needs a pose reference") as e:
        c_guidance(qv.load_scenario("case3"))
    assert "\n" not in str(e.value)
    sc = qv.load_scenario("bluerov2_station_keeping")
    assert c_guidance(sc).rows == 1 and c_guidance(qv.load_scenario("bluerov2_lawnmower")).rows > 2
    assert not c_guidance(sc).quaternion and "#define QV_G_QUATERNION 0" in c_guidance(sc).header


def _raw(name):
    import tomllib
    from importlib.resources import files

    return tomllib.loads(files("quasivel.data.scenarios").joinpath(f"{name}.toml").read_text())


def test_cli_writes_the_guidance_for_a_pose_scenario(tmp_path):
    out = tmp_path / "rov"
    r = CliRunner().invoke(main, ["codegen", "bluerov2_station_keeping", "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert sorted(p.name for p in out.iterdir()) == ["qv_guidance.c", "qv_guidance.h", "qv_law.c", "qv_law.h"]
    assert "qv_guidance.c (pose reference, 6 DOF, 10 RK4 steps of 0.01 s per tick)" in r.output
    header = (out / "qv_guidance.h").read_text()
    assert "#define QV_G_PERIOD 0.10000000000000001" in header or "#define QV_G_PERIOD 0.1 " in header
    r = CliRunner().invoke(main, ["codegen", "case3", "--out", str(tmp_path / "vel")])  # a velocity reference
    assert r.exit_code == 0 and not (tmp_path / "vel" / "qv_guidance.h").exists()


def test_docs_guidance_block_is_the_header_and_the_main_loop_compiles(tmp_path):
    """docs/codegen.md's guidance contract (in the header) and its cascade main loop (compiles and links)."""
    import re
    from pathlib import Path

    page = (Path(__file__).parents[1] / "docs" / "codegen.md").read_text()
    contract, loop = re.findall(r"```C\n(.*?)```", page, flags=re.S)
    sc = qv.load_scenario("bluerov2_station_keeping")
    write_c_law(sc, tmp_path)
    h, _ = write_c_guidance(sc, tmp_path)
    header = re.sub(r"\s+", " ", h.read_text())
    for line in contract.strip().splitlines():
        if line.startswith("#define"):
            name, value = line.split()[1:3]
            assert float(re.search(rf"#define {name} (\S+)", header).group(1)) == float(value), name
        elif not line.startswith(" "):
            decl = line.split(";")[0] if "(" not in line or ");" in line else line
            assert re.sub(r"\s+", " ", decl.split("/*")[0].strip()) in header, decl
    (tmp_path / "main.c").write_text(loop)
    objs = []
    for name in ("main.c", "qv_law.c", "qv_guidance.c"):
        obj = tmp_path / (name + ".o")
        res = subprocess.run([_gcc(), "-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror", "-O2", "-c", "-I",
                              str(tmp_path), str(tmp_path / name), "-o", str(obj)], capture_output=True, text=True)
        assert res.returncode == 0, res.stderr
        objs.append(obj)
    nm = subprocess.run(["nm", str(objs[0])], capture_output=True, text=True).stdout
    assert "U qv_guidance_step" in nm and "U qv_law_step" in nm
