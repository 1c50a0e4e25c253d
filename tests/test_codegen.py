"""``quasivel codegen``: the generated C law, compiled with gcc and loaded with ctypes, against the Python law.

Two oracles per step, on long random sequences: the controller's NumPy ``__call__`` (the literal
(13), (38) or the baseline's formula; it shares no code with the packing the C is generated
from) with the discrete integrator ``z_{k+1} = z_k + h gate nu~`` written here, and
:class:`~quasivel.control.RealTimeLaw` (the compiled kernel's law) with the same integrator.
"""

from __future__ import annotations

import ctypes
import re
import shutil
import subprocess
import zlib

import numpy as np
import pytest
from click.testing import CliRunner

import quasivel as qv
from quasivel.cli import main
from quasivel.codegen import c_law, control_period, write_c_law
from quasivel.codegen.c_law import RESULT_CODES
from quasivel.codegen.c_literals import c_double
from quasivel.control import PIDController
from quasivel.sim.scenarios import scenario_from_dict

KINDS = ("gvc", "slotine_li", "pid", "computed_torque", "smc")
CFLAGS = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-O2", "-shared", "-fPIC"]
STEPS = 2000
RTOL = 1e-12

_TAU_MAX = {6: [150.0, 150.0, 150.0, 20.0, 20.0, 20.0], 3: [4.0, 4.0, 1.0]}


def _gcc() -> str:
    gcc = shutil.which("gcc")
    if gcc is None:  # CI runs on a machine with gcc: a missing compiler is a failure, not a skip
        pytest.fail("gcc not found on PATH: the generated C law cannot be compiled (install gcc, "
                    "e.g. apt-get install gcc)")
    return gcc


def _scenario(dof: int, *, saturate=False, beta=None, phi=None, dt=1e-3, control_period=None):
    n = dof
    ctrl = {"type": "gvc", "k_D": [10.0] * n, "k_I": [10.0] * n, "Lambda": [1.5] * n}
    if saturate:
        ctrl["tau_max"] = _TAU_MAX[dof]
    if beta is not None:
        ctrl["beta"] = [beta] * n
    if phi is not None:
        ctrl["boundary_layer"] = [phi] * n
    data = {"name": f"t{dof}", "vehicle": "underwater_250" if dof == 6 else "cybership2", "dt": dt,
            "controller": ctrl,
            # a PID with a derivative term, so that its memory (the previous error) matters
            "controllers": {"pid": {"K_P": [40.0] * n, "K_I": [20.0] * n, "K_D": [0.05] * n}}}
    if control_period is not None:
        data["control_period"] = control_period
    return scenario_from_dict(data, name=f"t{dof}")


class CLaw:
    """The generated law compiled into a shared library and loaded with ctypes."""

    def __init__(self, directory, n):
        gcc = _gcc()
        lib = directory / "libqv_law.so"
        res = subprocess.run([gcc, *CFLAGS, str(directory / "qv_law.c"), "-o", str(lib), "-lm"],
                             capture_output=True, text=True)
        assert res.returncode == 0, f"gcc failed:\n{res.stderr}"
        self.lib = ctypes.CDLL(str(lib))
        self.n = n
        dp = ctypes.POINTER(ctypes.c_double)
        self.lib.qv_law_size.restype = ctypes.c_size_t
        self.lib.qv_law_size.argtypes = []
        self.lib.qv_law_init.argtypes = [ctypes.c_void_p]
        self.lib.qv_law_init.restype = None
        self.lib.qv_law_step.argtypes = [ctypes.c_void_p, dp, dp, dp, dp, dp]
        self.lib.qv_law_step.restype = ctypes.c_int
        for f in ("qv_law_z", "qv_law_tau_cmd"):
            getattr(self.lib, f).argtypes = [ctypes.c_void_p, dp]
            getattr(self.lib, f).restype = None
        self.state = (ctypes.c_double * (self.lib.qv_law_size() // 8 + 1))()
        self.lib.qv_law_init(self.state)

    @staticmethod
    def _p(a):
        return a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))

    def step(self, eta, nu, nu_d, nu_d_dot, tau=None):
        tau = np.empty(self.n) if tau is None else tau
        code = self.lib.qv_law_step(self.state, *(self._p(np.ascontiguousarray(a, dtype=float))
                                                  for a in (eta, nu, nu_d, nu_d_dot)), self._p(tau))
        return code, tau

    def z(self):
        z = np.empty(self.n)
        self.lib.qv_law_z(self.state, self._p(z))
        return z

    def tau_cmd(self):
        t = np.empty(self.n)
        self.lib.qv_law_tau_cmd(self.state, self._p(t))
        return t

    def raw(self) -> bytes:
        return bytes(self.state)


def _build(tmp_path, sc, controller=None) -> CLaw:
    write_c_law(sc, tmp_path, controller)
    return CLaw(tmp_path, sc.plant.dof)


def _inputs(rng, n, steps):
    """Random but continuous-looking inputs: random walks plus noise, pitch kept away from +-90 deg."""
    lin = 3 if n == 6 else 2
    scale = np.r_[np.full(lin, 0.5), np.full(n - lin, 0.2)]
    walk = lambda: np.cumsum(rng.normal(size=(steps, n)), axis=0) * 0.02 * scale  # noqa: E731
    nu = walk() + rng.normal(size=(steps, n)) * scale
    nu_d = walk() + rng.normal(size=(steps, n)) * scale
    nu_d_dot = rng.normal(size=(steps, n)) * scale
    eta = rng.normal(size=(steps, n)) * 5.0
    if n == 6:
        eta[:, 3:5] = rng.uniform(-1.2, 1.2, size=(steps, 2))
    return eta, nu, nu_d, nu_d_dot


def _compare(law: CLaw, sc, ctrl_name, rng, steps=STEPS):
    """Step C, the NumPy law and RealTimeLaw together; returns the largest relative differences."""
    ctrl = sc.controller if ctrl_name is None else sc.controller_for(ctrl_name)
    n, h = sc.plant.dof, control_period(sc)
    rt = qv.RealTimeLaw(ctrl, period=h)
    z_np, z_rt = np.zeros(n), np.zeros(n)
    e_prev = None
    worst = {"numpy": 0.0, "realtime": 0.0, "z": 0.0}
    held = 0
    saturated = 0
    for k, (eta, nu, nu_d, nu_d_dot) in enumerate(zip(*_inputs(rng, n, steps))):
        code, tau_c = law.step(eta, nu, nu_d, nu_d_dot)
        assert code == 0, f"step {k}: code {code}"
        # the NumPy law and the discrete integrator of (14), gated by a PID's anti-windup
        if isinstance(ctrl, PIDController):
            sig = ctrl(eta, nu, z_np, nu_d, nu_d_dot, e_prev=e_prev, h=h)
            gate = sig.terms["gate"]
            e_prev = nu_d - nu
        else:
            sig = ctrl(eta, nu, z_np, nu_d, nu_d_dot)
            gate = np.ones(n)
        held += int(np.sum(gate == 0))
        saturated += int(np.any(sig.tau != sig.tau_cmd))
        scale = max(float(np.max(np.abs(sig.tau_cmd))), 1.0)
        worst["numpy"] = max(worst["numpy"], float(np.max(np.abs(tau_c - sig.tau))) / scale)
        assert np.max(np.abs(law.tau_cmd() - sig.tau_cmd)) <= RTOL * scale, f"step {k}: tau_cmd"
        tau_rt = rt(np.concatenate([eta, nu, z_rt]), nu_d, nu_d_dot)
        worst["realtime"] = max(worst["realtime"], float(np.max(np.abs(tau_c - tau_rt))) / scale)
        z_rt = z_rt + h * (rt.gate * (nu_d - nu))
        z_np = z_np + h * (gate * (nu_d - nu))
        zc = law.z()
        worst["z"] = max(worst["z"], float(np.max(np.abs(zc - z_np))) / max(float(np.max(np.abs(z_np))), h))
        assert worst["numpy"] <= RTOL and worst["realtime"] <= RTOL and worst["z"] <= RTOL, (k, worst)
    return worst, held, saturated


CASES = ([(kind, dof, sat, None, None) for kind in KINDS for dof in (6, 3) for sat in (False, True)]
         + [(kind, dof, True, 2.0, 0.05) for kind in ("gvc", "slotine_li") for dof in (6, 3)]
         + [(kind, dof, False, 2.0, 0.0) for kind in ("gvc", "slotine_li") for dof in (6, 3)])


@pytest.mark.parametrize("kind,dof,saturate,beta,phi", CASES,
                         ids=[f"{k}-{d}dof-{'sat' if s else 'nosat'}" + (f"-beta-phi{p:g}" if b else "")
                              for k, d, s, b, p in CASES])
def test_c_law_matches_python_step_by_step(tmp_path, kind, dof, saturate, beta, phi):
    sc = _scenario(dof, saturate=saturate, beta=beta, phi=phi)
    gen = c_law(sc, kind)
    assert gen.controller == kind and gen.n == dof
    assert gen.saturated == saturate
    assert gen.robust == (beta is not None and kind in ("gvc", "slotine_li"))
    law = _build(tmp_path, sc, kind)
    seed = zlib.crc32(f"{kind}-{dof}-{saturate}-{beta}-{phi}".encode())  # the same sequence in every process
    worst, held, saturated = _compare(law, sc, kind, np.random.default_rng(seed))
    assert max(worst.values()) <= RTOL
    if saturate:
        assert saturated > STEPS // 10, "the sequence must exercise the saturation"
    if kind == "pid" and saturate:
        assert held > 0, "the sequence must exercise the anti-windup gate"


def test_control_period_and_header_constants(tmp_path):
    sc = _scenario(6, dt=2e-3, control_period=0.01)
    assert control_period(sc) == qv.RealTimeLaw.from_scenario(sc).period == 0.01
    assert control_period(_scenario(3, dt=2e-3)) == qv.RealTimeLaw.from_scenario(_scenario(3, dt=2e-3)).period
    h, _ = write_c_law(sc, tmp_path)
    text = h.read_text()
    assert re.search(r"#define QV_N 6\b", text)
    assert float(re.search(r"#define QV_PERIOD (\S+)", text).group(1)) == 0.01
    for name, code in RESULT_CODES.items():
        assert re.search(rf"#define {name}\s+{code}\b", text)
    # the period is the one the law uses: a PID's derivative term divides by it
    worst, _, _ = _compare(_build(tmp_path, sc, "pid"), sc, "pid", np.random.default_rng(5), steps=300)
    assert worst["numpy"] <= RTOL


def test_size_init_and_memory(tmp_path):
    sc = _scenario(6, saturate=True)
    law = _build(tmp_path, sc, "pid")
    assert law.lib.qv_law_size() == 8 * (3 * 6 + 1)
    ctypes.memset(law.state, 0xFF, law.lib.qv_law_size())  # garbage (NaN) everywhere
    law.lib.qv_law_init(law.state)
    assert np.all(law.z() == 0) and np.all(law.tau_cmd() == 0)
    rng = np.random.default_rng(3)
    eta, nu, nu_d, nu_d_dot = _inputs(rng, 6, 50)
    first = law.step(eta[0], nu[0], nu_d[0], nu_d_dot[0])[1].copy()
    for k in range(1, 50):
        law.step(eta[k], nu[k], nu_d[k], nu_d_dot[k])
    assert np.any(law.z() != 0)
    law.lib.qv_law_init(law.state)  # z and the PID's memory cleared: the first step again
    assert np.all(law.z() == 0)
    again = law.step(eta[0], nu[0], nu_d[0], nu_d_dot[0])[1]
    assert np.array_equal(again, first)
    # the memory is kept between steps: the next step's derivative term uses this step's error
    z1 = law.z()
    other = law.step(eta[0], nu[0], nu_d[0] + 0.1, nu_d_dot[0])[1]
    pid = sc.controller_for("pid")
    expect = pid(eta[0], nu[0], z1, nu_d[0] + 0.1, nu_d_dot[0], e_prev=nu_d[0] - nu[0], h=1e-3).tau
    assert np.allclose(other, expect, rtol=1e-12, atol=0) and not np.allclose(other, first)


@pytest.mark.parametrize("kind", ["gvc", "pid"])
def test_nonfinite_input_leaves_state_unchanged(tmp_path, kind):
    sc = _scenario(6, saturate=True, beta=1.0, phi=0.1)
    law = _build(tmp_path, sc, kind)
    rng = np.random.default_rng(11)
    eta, nu, nu_d, nu_d_dot = _inputs(rng, 6, 20)
    for k in range(10):
        assert law.step(eta[k], nu[k], nu_d[k], nu_d_dot[k])[0] == 0
    before = law.raw()
    args = [eta[10], nu[10], nu_d[10], nu_d_dot[10]]
    for a, name in enumerate(("QV_ERR_ETA", "QV_ERR_NU", "QV_ERR_NU_D", "QV_ERR_NU_D_DOT")):
        for bad in (np.nan, np.inf, -np.inf):
            bad_args = [x.copy() for x in args]
            bad_args[a][int(rng.integers(6))] = bad
            tau = np.full(6, 123.0)
            code, _ = law.step(*bad_args, tau=tau)
            assert code == RESULT_CODES[name] != 0
            assert law.raw() == before, f"state changed by a non-finite {name}"
            assert np.all(tau == 123.0)
    # finite inputs whose force overflows: a non-zero code, the state unchanged
    code, _ = law.step(args[0], np.full(6, 1e308), args[2], args[3])
    assert code == RESULT_CODES["QV_ERR_RESULT"] and law.raw() == before
    # and the next good step is the step the interrupted sequence would have taken
    ref = _build(tmp_path / "ref", sc, kind)
    for k in range(10):
        ref.step(eta[k], nu[k], nu_d[k], nu_d_dot[k])
    assert np.array_equal(law.step(*args)[1], ref.step(*args)[1])


def test_tau_may_alias_an_input(tmp_path):
    sc = _scenario(6)
    a, b = _build(tmp_path / "a", sc), _build(tmp_path / "b", sc)
    eta, nu, nu_d, nu_d_dot = (x[0] for x in _inputs(np.random.default_rng(2), 6, 1))
    _, tau = a.step(eta, nu, nu_d, nu_d_dot)
    buf = nu.copy()
    b.step(eta, buf, nu_d, nu_d_dot, tau=buf)  # tau written over nu
    assert np.array_equal(buf, tau)


def test_c_double_reads_back_exactly():
    rng = np.random.default_rng(0)
    xs = np.concatenate([rng.normal(size=200) * 10.0 ** rng.integers(-300, 300, 200), [0.1, 1.0, 5e-324, 1e308]])
    for x in xs:
        assert float(c_double(x)) == x
    assert c_double(-0.0) == "-0.0" and c_double(np.inf) == "HUGE_VAL" and c_double(-np.inf) == "-HUGE_VAL"
    with pytest.raises(qv.QuasivelError):
        c_double(np.nan)


def test_cli_codegen_case3_compiles_and_agrees(tmp_path):
    out = tmp_path / "c"
    r = CliRunner().invoke(main, ["codegen", "case3", "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert "qv_law.h" in r.output and (out / "qv_law.h").is_file()
    law = CLaw(out, 6)
    worst, _, _ = _compare(law, qv.load_scenario("case3"), None, np.random.default_rng(9))
    assert max(worst.values()) <= RTOL


def test_cli_codegen_bad_scenario_is_one_line(tmp_path):
    r = CliRunner().invoke(main, ["codegen", str(tmp_path / "nosuch.toml"), "--out", str(tmp_path / "o")])
    assert r.exit_code == 2
    assert r.output.count("\n") == 1 and r.output.startswith("quasivel: error:") and "nosuch.toml" in r.output
    bad = tmp_path / "bad.toml"
    bad.write_text('vehicle = "underwater_250"\n[controller]\ntype = "gvc"\nk_D = 10\nk_I = 10\nLambda = -1\n')
    r = CliRunner().invoke(main, ["codegen", str(bad), "--out", str(tmp_path / "o")])
    assert r.exit_code == 2 and r.output.count("\n") == 1
    assert "bad.toml" in r.output and "controller.Lambda" in r.output and "Traceback" not in r.output
    assert not (tmp_path / "o").exists()


def test_docs_contract_is_the_header_and_the_main_loop_compiles(tmp_path):
    from pathlib import Path

    page = (Path(__file__).parents[1] / "docs" / "codegen.md").read_text()
    contract, loop = re.findall(r"```c\n(.*?)```", page, flags=re.S)
    h, c = write_c_law(qv.load_scenario("case3"), tmp_path)
    header = h.read_text()
    squash = lambda t: re.sub(r"\s+", " ", t)  # noqa: E731
    for line in contract.strip().splitlines():
        if line.startswith("#define"):  # the values are case3's
            name, value = line.split()[1:3]
            assert float(re.search(rf"#define {name} (\S+)", header).group(1)) == float(value)
        elif not line.startswith(" "):
            decl = line.split(";")[0] if "(" not in line or ");" in line else line
            assert squash(decl.split("/*")[0].strip()) in squash(header), decl
    (tmp_path / "main.c").write_text(loop)
    res = subprocess.run([_gcc(), "-std=c99", "-Wall", "-Wextra", "-Werror", "-O2", "-c", "-I", str(tmp_path),
                          str(tmp_path / "main.c"), "-o", str(tmp_path / "main.o")], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr


def test_cli_codegen_other_controller(tmp_path):
    r = CliRunner().invoke(main, ["codegen", "case3", "--controller", "smc", "--out", str(tmp_path / "s")])
    assert r.exit_code == 0, r.output
    header = (tmp_path / "s" / "qv_law.h").read_text()
    assert '#define QV_LAW_NAME "smc"' in header and "static const int qv_kind = QV_SMC;" in (
        tmp_path / "s" / "qv_law.c").read_text()
    # a scenario whose own law is a PID has no GVC gains to match: one line naming the file and the table
    pid = tmp_path / "pid.toml"
    pid.write_text('vehicle = "cybership2"\n[controller]\ntype = "pid"\nK_P = 10\nK_I = 1\n')
    r = CliRunner().invoke(main, ["codegen", str(pid), "--controller", "gvc", "--out", str(tmp_path / "g")])
    assert r.exit_code == 2 and r.output.count("\n") == 1
    assert "pid.toml" in r.output and "[controllers.gvc]" in r.output
