"""The batch engine and the real-time law give the same numbers as the reference paths."""

import numpy as np
import pytest

import quasivel as qv
from quasivel.sim import metrics
from quasivel.errors import ConfigError

SC3 = qv.load_scenario("case3")


def _plants(scenario, k, seed=0):
    rng = np.random.default_rng(seed)
    return [scenario.plant.scaled(mass=rng.uniform(0.8, 1.2), added_mass=rng.uniform(0.7, 1.3),
                                  linear_damping=rng.uniform(0.5, 1.5)) for _ in range(k)]


def _same(a, b, engine):
    """Bit for bit on the scalar engine against the numba single run (the same compiled computation); on the
    vectorized one (its own sin/cos, no reassociation) against the default single run in C, within 1e-11 of the
    largest entry, the size of what a 1-ulp change of a mass does."""
    if engine == "scalar":
        return np.array_equal(a, b)
    return np.allclose(a, b, rtol=1e-11, atol=1e-11 * np.max(np.abs(b)))


@pytest.mark.parametrize("engine", ["scalar", "auto"])
@pytest.mark.parametrize("name", ["case1", "case3"])
def test_each_batch_run_is_the_single_run(name, engine, request):
    if engine == "scalar":
        request.getfixturevalue("numba_single_run")
    sc = qv.load_scenario(name)
    plants = _plants(sc, 5)
    dt, T = 0.01, 12.0
    b = qv.simulate_batch(sc, plants, dt=dt, t_final=T, chunk=2, engine=engine)
    assert list(b.status) == ["ok"] * 5 and np.all(b.steps == round(T / dt))
    for i, p in enumerate(plants):
        r = qv.simulate(p, sc.controller, sc.reference, dt=dt, t_final=T)
        assert _same(b.final_state[i], np.concatenate([r.eta[-1], r.nu[-1], r.z[-1]]), engine)
        s = metrics.summary(r)
        for key in ("iae", "rms_last_10s", "max_abs_error_after_5s", "max_abs_error_after_10s", "max_abs_tau",
                    "saturated_fraction"):
            ref = np.array([s["axes"][lab][key] for lab in r.labels])
            assert np.allclose(b.metrics[key][i], ref, rtol=1e-12, atol=1e-15), key
        assert np.all(np.isnan(b.metrics["max_abs_error_after_20s"][i]))  # horizon shorter than 20 s
        assert b.metrics["final_lyapunov"][i] == pytest.approx(r.lyapunov[-1], rel=1e-12)
        assert np.allclose(b.metrics["ise"][i], metrics.ise(r), rtol=1e-12)
        assert _same(b.metrics["final_error"][i], r.error[-1], engine)


@pytest.mark.parametrize("engine", ["scalar", "auto"])
def test_batch_over_controllers_and_3dof(engine, request):
    if engine == "scalar":
        request.getfixturevalue("numba_single_run")
    v = qv.load_vehicle("cybership2")
    gains = [qv.GVCController(v, [k, k, k / 2], [5, 5, 2], [1, 1, 1]) for k in (5.0, 10.0, 20.0)]
    ref = qv.paper39(3)
    b = qv.simulate_batch(controllers=gains, plants=[v] * 3, reference=ref, dt=0.02, t_final=10.0, engine=engine)
    for i, c in enumerate(gains):
        r = qv.simulate(v, c, ref, dt=0.02, t_final=10.0)
        assert _same(b.final_state[i], np.concatenate([r.eta[-1], r.nu[-1], r.z[-1]]), engine)
    # higher gains track better
    assert b.metrics["iae"][0, 0] > b.metrics["iae"][2, 0]


def test_batch_reports_diverged_runs_without_losing_the_others():
    bad = qv.GVCController(SC3.plant, [1e7] * 6, [1e7] * 6, [50.0] * 6)
    b = qv.simulate_batch(SC3, [SC3.plant] * 3, controllers=[SC3.controller, bad, SC3.controller],
                          dt=0.05, t_final=5.0)
    assert list(b.status) == ["ok", "diverged", "ok"]
    assert np.all(np.isnan(b.metrics["iae"][1])) and np.all(np.isfinite(b.metrics["iae"][0]))
    assert b.run(0)["status"] == "ok" and len(b.run(0)["iae"]) == 6
    with pytest.raises(qv.ConfigError, match="controllers"):
        qv.simulate_batch(SC3, [SC3.plant] * 2, controllers=[SC3.controller] * 3)


def test_real_time_law_matches_the_controller():
    rng = np.random.default_rng(5)
    for name in qv.builtin_vehicles():
        v = qv.load_vehicle(name)
        n = v.dof
        c = qv.GVCController(v, rng.uniform(1, 50, n), rng.uniform(1, 50, n), rng.uniform(0.2, 2, n),
                             tau_max=np.full(n, 30.0))
        rt = qv.RealTimeLaw(c, period=0.01)
        out = np.empty(n)
        for _ in range(10):
            x = rng.normal(size=3 * n) * 0.5
            nd, ndd = rng.normal(size=(2, n))
            tau = rt(x, nd, ndd, out=out)
            sig = c(x[:n], x[n : 2 * n], x[2 * n :], nd, ndd)
            assert tau is out  # out= is filled in place: nothing allocated for the result
            assert np.allclose(tau, sig.tau, rtol=1e-9, atol=1e-9)
            assert np.allclose(rt.tau_cmd, sig.tau_cmd, rtol=1e-9, atol=1e-9)
            assert rt.lyapunov == pytest.approx(sig.lyapunov, rel=1e-9)


def test_long_run_logs_only_what_is_asked():
    r = SC3.simulate(dt=0.01, t_final=600.0, log_every=100)
    assert len(r.t) == 601 and r.t[-1] == pytest.approx(600.0)
    assert r.nu.base is not None and r.nu.base.shape[0] == 601  # the log was sized for the samples, not the steps


@pytest.mark.parametrize("kw, key, what", [
    (dict(plants=[]), "plants", "plant"),
    (dict(plants=[], controllers=[]), "plants", "plant"),
    (dict(controllers=[]), "controllers", "controller"),
])
def test_an_empty_batch_is_a_clear_error(kw, key, what):
    """Before issue 7: NumPy's 'need at least one array to stack'."""
    with pytest.raises(qv.ConfigError, match=rf"^key '{key}': need at least one {what}, got an empty sequence$"):
        qv.simulate_batch(SC3, dt=0.05, t_final=1.0, **kw)


_THREADS = """
import sys, threading
import numpy as np
import numba
import quasivel as qv

sc = qv.load_scenario("case3")
rng = np.random.default_rng(3)
plants = [sc.plant.scaled(linear_damping=rng.uniform(0.5, 1.5)) for _ in range(24)]
kw = dict(dt=0.02, t_final=20.0, chunk=2)
seq = [qv.simulate_batch(sc, plants[i::2], **kw) for i in range(2)]
out = [None, None]
start = threading.Barrier(2)

def work(i):
    start.wait()
    for _ in range(5):
        out[i] = qv.simulate_batch(sc, plants[i::2], **kw)

threads = [threading.Thread(target=work, args=(i,)) for i in range(2)]
for t in threads:
    t.start()
for t in threads:
    t.join()
assert numba.threading_layer() == "workqueue", numba.threading_layer()
for s, o in zip(seq, out):
    assert list(o.status) == ["ok"] * 12
    assert np.array_equal(o.final_state, s.final_state)
    assert np.array_equal(o.metrics["iae"], s.metrics["iae"])
print("same")
"""


def test_simulate_batch_from_two_threads_at_once_gives_the_sequential_results(tmp_path):
    """Under numba's workqueue layer (the default where neither TBB nor OpenMP is installed) two
    concurrent parallel launches abort the process; simulate_batch serialises them with a lock.
    Run in a child process forced onto that layer, so that a regression fails this test, not pytest."""
    import os
    import subprocess
    import sys

    env = {**os.environ, "NUMBA_THREADING_LAYER": "workqueue", "NUMBA_NUM_THREADS": "2"}
    p = subprocess.run([sys.executable, "-c", _THREADS], env=env, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0 and p.stdout.strip() == "same", (p.returncode, p.stdout, p.stderr[-2000:])


def test_batch_engine_choice_is_checked(monkeypatch):
    """engine='soa' where the vectorized kernel does not apply, or an unknown engine, is a one-line error."""
    sc = qv.load_scenario("bluerov2_current")
    sc.options["current_feedforward"] = True  # the one real-vehicle option the vectorized kernel lacks
    with pytest.raises(ConfigError, match="vectorized batch engine .* does not carry current feed-forward"):
        qv.simulate_batch(sc, [sc.plant], t_final=0.1, engine="soa")
    with pytest.raises(ConfigError, match="must be one of auto, soa, scalar"):
        qv.simulate_batch(sc, [sc.plant], t_final=0.1, engine="gpu")
    monkeypatch.setenv("QUASIVEL_BATCH_ENGINE", "fast")
    with pytest.raises(ConfigError, match=r"QUASIVEL_BATCH_ENGINE.*must be one of"):
        qv.simulate_batch(sc, [sc.plant], t_final=0.1)
