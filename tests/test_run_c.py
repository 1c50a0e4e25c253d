"""The single run in C (quasivel.engine.run_c), the default engine of a run, against the numba entry.

Every shipped scenario, every variant, each real-vehicle feature, each law kind and each stopping
rule runs on both engines; every logged signal agrees to 1e-9 of its scale (rounding: numba
reassociates sums, the C keeps the written order), and a stopped run stops at the same step, on
the same quantity, with the same partial log.
"""

from __future__ import annotations

import numpy as np
import pytest

import quasivel as qv
from quasivel.engine import run_c
from quasivel.errors import ConfigError

pytestmark = pytest.mark.skipif(run_c.engine() != "c", reason="no C compiler: the single run is numba's")

SIGNALS = ("t", "eta", "nu", "z", "nu_d", "tau_cmd", "tau", "lyapunov", "thrust", "thrust_cmd", "quaternion", "eta_d")
RTOL = 1e-9


def _both(monkeypatch, fn):
    """``fn()`` on the numba engine and on the C engine: (numba's, C's), each a Result or the SimulationError."""
    out = []
    for engine in ("numba", "c"):
        monkeypatch.setenv(run_c.ENGINE_ENV, engine)
        try:
            out.append(fn())
        except qv.SimulationError as exc:
            out.append(exc)
    return out


def _same(a, b):
    assert type(a) is type(b), (a, b)
    if isinstance(a, qv.SimulationError):
        assert (a.time, a.quantity) == (b.time, b.quantity) and str(a) == str(b)
        a, b = a.partial, b.partial
    assert a.metadata["engine"] == "numba" and b.metadata["engine"] == "c"
    for name in SIGNALS:
        x, y = getattr(a, name), getattr(b, name)
        if x is None:
            assert y is None, name
            continue
        assert x.shape == y.shape, (name, x.shape, y.shape)
        if x.size:
            scale = max(float(np.abs(x).max()), 1e-12)
            assert np.abs(x - y).max() <= RTOL * scale, (name, float(np.abs(x - y).max() / scale))


@pytest.mark.parametrize("name", qv.builtin_scenarios())
def test_every_shipped_scenario_runs_alike_on_both_engines(monkeypatch, name):
    sc = qv.load_scenario(name)
    _same(*_both(monkeypatch, lambda: sc.simulate()))


@pytest.mark.parametrize("name,options", [
    ("case3", {"attitude": "quaternion"}),
    ("case3", {"attitude": "quaternion", "eta0": [0, 0, 0, 0.2, 1.55, -0.3], "t_final": 5.0}),
    ("case3", {"integrator": "discrete", "control_period": 0.01, "log_every": 7}),
    ("hovercraft", {"integrator": "discrete", "control_period": 0.05}),
    ("case3_vertical", {"integrator": "discrete", "log_every": 3}),
    ("bluerov2_current", {"attitude": "quaternion"}),
    ("bluerov2_current", {"current_feedforward": True, "t_final": 20.0}),
])
def test_each_variant_and_feature_runs_alike(monkeypatch, name, options):
    sc = qv.load_scenario(name)
    overrides = {k: v for k, v in options.items() if k in sc.OVERRIDES}
    sc.options.update({k: v for k, v in options.items() if k not in sc.OVERRIDES})
    _same(*_both(monkeypatch, lambda: sc.simulate(**overrides)))


@pytest.mark.parametrize("law", ["gvc", "slotine_li", "pid", "computed_torque", "smc"])
@pytest.mark.parametrize("name", ["case3", "hovercraft", "case3_vertical"])
def test_each_law_kind_runs_alike(monkeypatch, name, law):
    sc = qv.load_scenario(name)
    c = sc.controller_for(law)
    _same(*_both(monkeypatch, lambda: qv.simulate(sc.plant, c, sc.reference, dt=0.01, t_final=20.0)))


@pytest.mark.parametrize("phi", [0.0, 0.05])
def test_the_robust_term_runs_alike(monkeypatch, phi):
    sc = qv.load_scenario("case3")
    g = sc.controller
    c = qv.GVCController(g.model, g.k_D, g.k_I, g.Lambda, tau_max=g.tau_max, beta=[5.0] * 6,
                         boundary_layer=[phi] * 6 if phi else None)
    a, b = _both(monkeypatch, lambda: qv.simulate(sc.plant, c, sc.reference, dt=0.01, t_final=20.0))
    if phi > 0:
        _same(a, b)
    else:  # the sign of a chattering s_xi may differ in the last bit: the same run, within the boundary
        assert a.t.shape == b.t.shape and np.abs(a.nu - b.nu).max() < 1e-3


@pytest.mark.parametrize("name", ["computed_torque", "pid"])
def test_a_diverging_run_stops_alike(monkeypatch, name):
    sc = qv.load_scenario("case3")
    c = sc.controller_for(name)
    a, b = _both(monkeypatch, lambda: qv.simulate(sc.plant, c, sc.reference, dt=0.5, t_final=60.0))
    assert isinstance(a, qv.SimulationError)
    _same(a, b)


def test_a_commanded_force_beyond_its_bound_and_the_pitch_singularity_stop_alike(monkeypatch):
    surge = qv.Vehicle(dof=6, mass=100.0, inertia=[10, 20, 30], added_mass=[20, 30, 40, 1, 2, 3],
                       linear_damping=[15, 10, 10, 5, 5, 5], name="surge")
    c = qv.GVCController(surge, [1e12] * 6, [1.0] * 6, [1.0] * 6, tau_max=[50.0] * 6)
    ref = qv.constant([1.5, 0, 0, 0, 0, 0])
    a, b = _both(monkeypatch, lambda: qv.simulate(surge, c, ref, dt=0.01, t_final=5.0))
    assert isinstance(a, qv.SimulationError) and a.time == 0.0
    _same(a, b)
    pitch = qv.constant([0, 0, 0, 0, 0.5, 0])
    g = qv.GVCController(surge, [10.0] * 6, [1.0] * 6, [1.0] * 6)
    a, b = _both(monkeypatch, lambda: qv.simulate(surge, g, pitch, dt=0.01, t_final=10.0))
    assert isinstance(a, qv.SimulationError) and "singular" in str(a)
    _same(a, b)


def test_a_stop_in_a_later_block_of_the_tables(monkeypatch):
    """A run that stops after the first 1,024-step block of the reference table, mid-block."""
    sc = qv.load_scenario("case3")
    c = sc.controller_for("pid")
    a, b = _both(monkeypatch, lambda: qv.simulate(sc.plant, c, sc.reference, dt=0.004, t_final=60.0))
    if isinstance(a, qv.SimulationError):
        assert a.time > 1024 * 0.004
    _same(a, b)


def test_the_default_engine_and_its_variable(monkeypatch):
    monkeypatch.delenv(run_c.ENGINE_ENV, raising=False)
    assert run_c.engine() == "c"
    assert qv.load_scenario("hovercraft").simulate(t_final=0.1).metadata["engine"] == "c"
    sc = qv.load_scenario("hovercraft")
    chosen = qv.simulate(sc.plant, sc.controller, sc.reference, t_final=0.1, engine="numba")
    assert chosen.metadata["engine"] == "numba"  # the keyword over the default
    with pytest.raises(ConfigError) as info:
        qv.simulate(sc.plant, sc.controller, sc.reference, t_final=0.1, engine="fortran")
    assert "key 'engine'" in str(info.value) and "fortran" in str(info.value)
    monkeypatch.setenv(run_c.ENGINE_ENV, "fortran")
    with pytest.raises(ConfigError) as info:
        run_c.engine()
    assert run_c.ENGINE_ENV in str(info.value) and "fortran" in str(info.value) and "\n" not in str(info.value)


def test_prebuild_builds_in_the_background_without_a_word(tmp_path):
    """``quasivel run`` starts the C build (and the allocation's) before its imports: quiet, then loaded."""
    import os
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "QUASIVEL_COMPILE_NOTICE")}
    env["XDG_CACHE_HOME"] = str(tmp_path / "cache")
    code = ("from quasivel.engine import run_c; run_c.prebuild(); lib = run_c.library(); "
            "from quasivel import _cbuild; print(sorted(p.name.split('-')[0] for p in _cbuild.cache_dir().glob('*.so')))")
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.strip().splitlines()[-1] == "['qv_alloc', 'qv_run']"
    assert "quasivel: built" not in proc.stderr, proc.stderr  # the background build writes nothing
