"""``quasivel codegen`` with thrust allocation: the generated C's thrust against the package's two allocations.

The C law of a scenario with ``[actuators] allocation = true`` is compiled with gcc and stepped
through ctypes on long random sequences (tests/test_codegen.py's helpers). Per step, its tau is
compared with the controller's NumPy law (the discrete integrator written here), and its thrust
``qv_law_thrust`` with :func:`quasivel.allocate` of that tau (NumPy, ``numpy.linalg.lstsq``: it
shares no code with the C, which transcribes the compiled kernel) and with the compiled kernel's
``allocate_qp`` / ``allocate_pinv``. The inputs are scaled per step over 3.2 decades so that the
sequences (z restarted every RESET steps) hold attainable tau with every thruster inside its bounds, attainable tau with some
thrusters on a bound, and unattainable tau.
"""

from __future__ import annotations

import ctypes
import zlib

import numpy as np
import pytest
from click.testing import CliRunner
from helpers import builtin_dict
from test_codegen import CLaw, _inputs

import quasivel as qv
from quasivel.cli import main
from quasivel.codegen import c_law, control_period, write_c_law
from quasivel.codegen.c_alloc import K_MAX
from quasivel.model.allocation_kernel import allocate_pinv, allocate_qp
from quasivel.sim.scenarios import scenario_from_dict

STEPS = 3000
RESET = 40
RTOL = 1e-12


def _variant(name, method=None, weights=None, tau_max=None):
    data = builtin_dict("scenarios", name)
    if method is not None:
        data["actuators"]["method"] = method
    if weights is not None:
        data["actuators"]["weights"] = list(weights)
    if tau_max is not None:
        data["controller"]["tau_max"] = list(tau_max)
    return scenario_from_dict(data, name=name)


class AllocLaw(CLaw):
    """The compiled law with ``qv_law_thrust`` bound."""

    def __init__(self, directory, n):
        super().__init__(directory, n)
        self.lib.qv_law_thrust.argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_double)]
        self.lib.qv_law_thrust.restype = ctypes.c_int

    def thrust(self, k):
        f = np.full(max(k, 1), 123.0)
        count = self.lib.qv_law_thrust(self.state, self._p(f))
        return count, f[:k]


def _build(tmp_path, sc) -> AllocLaw:
    write_c_law(sc, tmp_path)
    return AllocLaw(tmp_path, sc.plant.dof)


def _act(sc):
    ths = sc.plant.thrusters
    w = sc.options["actuators"].weights
    k = len(ths)
    return (np.ascontiguousarray(sc.plant.thruster_matrix, dtype=float), np.array([t.f_min for t in ths]),
            np.array([t.f_max for t in ths]), np.ones(k) if w is None else np.array(w, dtype=float))


CASES = {
    "bluerov2-qp": dict(name="bluerov2_current"),
    "bluerov2-pinv": dict(name="bluerov2_current", method="pinv"),
    "bluerov2-qp-weights-taumax": dict(name="bluerov2_current", weights=[1, 2, 0.5, 1, 3, 1, 0.25, 1],
                                       tau_max=[60, 60, 80, 6, 6, 8]),
    "hovercraft-qp": dict(name="hovercraft"),
    "hovercraft-pinv": dict(name="hovercraft", method="pinv"),
    "hovercraft-qp-weights": dict(name="hovercraft", weights=[1.0, 4.0, 0.5]),
}


@pytest.mark.parametrize("case", list(CASES))
def test_c_allocation_matches_allocate_and_the_kernel(tmp_path, case):
    sc = _variant(**CASES[case])
    method = sc.options["actuators"].method
    gen = c_law(sc)
    T, f_min, f_max, w = _act(sc)
    n, k = T.shape
    assert gen.k == k and gen.allocation == method
    law = _build(tmp_path, sc)
    assert law.lib.qv_law_size() == 8 * (3 * n + 1 + k)
    ctrl, h = sc.controller, control_period(sc)
    rng = np.random.default_rng(zlib.crc32(case.encode()))
    eta, nu, nu_d, nu_d_dot = _inputs(rng, n, STEPS)
    gain = 10.0 ** rng.uniform(-2.5, 0.7, size=(STEPS, 1))  # small to far beyond what the thrusters make
    nu, nu_d, nu_d_dot = nu * gain, nu_d * gain, nu_d_dot * gain
    kernel = allocate_pinv if method == "pinv" else allocate_qp
    scale = float(np.max(np.maximum(np.abs(f_min), np.abs(f_max))))
    z = np.zeros(n)
    worst = {"tau": 0.0, "allocate": 0.0, "kernel": 0.0}
    kinds = {"inside": 0, "on a bound": 0, "unattainable": 0}
    clipped = 0
    for i in range(STEPS):
        code, tau = law.step(eta[i], nu[i], nu_d[i], nu_d_dot[i])
        assert code == 0, f"step {i}: code {code}"
        sig = ctrl(eta[i], nu[i], z, nu_d[i], nu_d_dot[i])
        z = z + h * (nu_d[i] - nu[i])
        clipped += int(np.any(sig.tau != sig.tau_cmd))
        worst["tau"] = max(worst["tau"], float(np.max(np.abs(tau - sig.tau))) / max(float(np.max(np.abs(sig.tau))), 1.0))
        count, f = law.thrust(k)
        assert count == k
        f_np = qv.allocate(T, tau, f_min, f_max, weights=w, method=method)
        f_k = np.empty(k)
        status = kernel(T, tau, f_min, f_max, w, f_k)
        worst["allocate"] = max(worst["allocate"], float(np.max(np.abs(f - f_np))) / scale)
        worst["kernel"] = max(worst["kernel"], float(np.max(np.abs(f - f_k))) / scale)
        assert max(worst.values()) <= RTOL, (i, worst, f, f_np, f_k)
        assert np.all(f >= f_min) and np.all(f <= f_max)
        on_bound = bool(np.any((f == f_min) | (f == f_max)))
        kinds["unattainable" if status else ("on a bound" if on_bound else "inside")] += 1
        if i % RESET == RESET - 1:  # z restarts now and then, or the random walk's integral dominates tau
            law.lib.qv_law_init(law.state)
            z = np.zeros(n)
    # the sequence exercises each regime of the allocation (and of the law's saturation); with a
    # square T (the hovercraft) or the clipped pseudo-inverse, T f = tau with a thruster on a bound
    # happens only by chance
    print(f"{case}: largest |f_C - f| / max|f bound|: allocate {worst['allocate']:.1e}, kernel "
          f"{worst['kernel']:.1e}; tau {worst['tau']:.1e}; regimes {kinds}")
    if method == "pinv" or k == n:
        del kinds["on a bound"]
    assert min(kinds.values()) >= STEPS // 40, kinds
    if "taumax" in case:
        assert clipped >= STEPS // 20, "the law's saturation must be exercised (the allocated tau is the clipped one)"


def test_thrust_without_allocation_returns_zero_and_writes_nothing(tmp_path):
    sc = qv.load_scenario("case3")
    gen = c_law(sc)
    assert gen.k == 0 and gen.allocation is None
    assert "#define QV_K 0" in gen.header and "#define QV_ALLOCATION 0" in gen.header
    law = _build(tmp_path, sc)
    assert law.lib.qv_law_size() == 8 * (3 * 6 + 1)
    law.step(*(x[0] for x in _inputs(np.random.default_rng(1), 6, 1)))
    count, f = law.thrust(0)
    f = np.full(4, 7.0)
    assert law.lib.qv_law_thrust(law.state, law._p(f)) == 0 and np.all(f == 7.0)
    # allocation = false in a scenario with thrusters: the law ends at tau
    data = builtin_dict("scenarios", "hovercraft")
    data["actuators"]["allocation"] = False
    assert c_law(scenario_from_dict(data, name="h")).k == 0


def test_init_clears_thrust_and_bad_input_keeps_it(tmp_path):
    sc = qv.load_scenario("hovercraft")
    law = _build(tmp_path / "a", sc)
    ctypes.memset(law.state, 0xFF, law.lib.qv_law_size())
    law.lib.qv_law_init(law.state)
    assert np.all(law.thrust(3)[1] == 0.0)
    rng = np.random.default_rng(4)
    eta, nu, nu_d, nu_d_dot = _inputs(rng, 3, 5)
    for i in range(4):
        assert law.step(eta[i], nu[i], nu_d[i], nu_d_dot[i])[0] == 0
    before, f_before = law.raw(), law.thrust(3)[1].copy()
    assert np.any(f_before != 0.0)
    bad = nu[4].copy()
    bad[1] = np.nan
    assert law.step(eta[4], bad, nu_d[4], nu_d_dot[4])[0] != 0
    assert law.raw() == before and np.array_equal(law.thrust(3)[1], f_before)


def test_too_many_thrusters_is_one_line(tmp_path):
    data = builtin_dict("scenarios", "hovercraft")
    fan = {"position": [0.0, 0.0, 0.0], "direction": [1.0, 0.0, 0.0], "f_min": -1.0, "f_max": 1.0}
    data["plant"] = {"thrusters": [dict(fan, position=[0.0, 0.01 * j, 0.0], direction=[1.0 - j % 2, j % 2, 0.0])
                                   for j in range(K_MAX + 1)]}
    path = tmp_path / "many.toml"
    import tomli_w

    path.write_text(tomli_w.dumps(data))
    r = CliRunner().invoke(main, ["codegen", str(path), "--out", str(tmp_path / "o")])
    assert r.exit_code == 2 and r.output.count("\n") == 1, r.output
    assert "many.toml" in r.output and f"at most {K_MAX}" in r.output and "Traceback" not in r.output


def test_cli_codegen_bluerov2_current_allocates(tmp_path):
    r = CliRunner().invoke(main, ["codegen", "bluerov2_current", "--out", str(tmp_path)])
    assert r.exit_code == 0, r.output
    assert "8 thrusters" in r.output and "qp" in r.output
    header = (tmp_path / "qv_law.h").read_text()
    assert "#define QV_K 8" in header and "#define QV_ALLOCATION 1" in header
    assert "int    qv_law_thrust(const qv_law *s, double *f);" in header


def test_docs_main_loop_compiles_with_allocation(tmp_path):
    """docs/codegen.md's main loop, against the header of a scenario with allocation (test_codegen: without)."""
    import re
    import subprocess
    from pathlib import Path

    from test_codegen import _gcc

    page = (Path(__file__).parents[1] / "docs" / "codegen.md").read_text()
    loop = re.findall(r"```c\n(.*?)```", page, flags=re.S)[1]
    assert "qv_law_thrust(law, f)" in loop
    write_c_law(qv.load_scenario("bluerov2_current"), tmp_path)
    (tmp_path / "main.c").write_text(loop)
    objs = []
    for name in ("main.c", "qv_law.c"):
        obj = tmp_path / (name + ".o")
        res = subprocess.run([_gcc(), "-std=c99", "-Wall", "-Wextra", "-Werror", "-O2", "-c", "-I", str(tmp_path),
                              str(tmp_path / name), "-o", str(obj)], capture_output=True, text=True)
        assert res.returncode == 0, res.stderr
        objs.append(obj)
    nm = subprocess.run(["nm", str(objs[0])], capture_output=True, text=True).stdout
    assert "U qv_law_thrust" in nm and "U send_thrust" in nm  # the allocation branch was compiled in
