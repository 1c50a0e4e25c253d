"""quasivel benchmarks: each prints its figure, a baseline measured in the same run, and the ratio.

Run with ``make bench`` (or ``.venv/bin/python benchmarks/run.py [--quick] [--only 1,3]``).
Medians over repeats; nothing here is asserted by the tests.

1. single closed loop, case3, dt = 1 ms, 60 s, every step logged, vs plain NumPy
2. batch of 1,000 perturbed case3 plants at dt = 10 ms, vs the same runs one by one
3. one call of the GVC law from Python (RealTimeLaw) vs the NumPy controller (13)
4. start-up of ``quasivel run case3`` (warm and cold compile cache) vs importing the stack
5. 1 h at 1 kHz logged at 10 Hz: peak memory and time, vs 15 min (linearity)
6. accuracy of case3 at dt = 1 ms against solve_ivp (DOP853, rtol 1e-10), zero-order hold and continuous
7. ``quasivel --help``: time and peak RSS vs a minimal click program (benchmarks/cli_startup.py)
8. one ``qv_law_step`` of the C law of ``quasivel codegen case3`` (gcc -O2 driver) vs a RealTimeLaw call
9. single closed loop with every real-vehicle feature off, vs the kernel before them (benchmarks/legacy_kernel.py,
   the same run, bit-identical); and bluerov2_current (current, allocation, thruster lag, sensors, discrete controller)
10. the vectorized batch (issue 10): case3 and bluerov2_current batches of 1,000 vs one by one, their largest
    difference, and `quasivel sweep case2 --samples 20000` with the scalar and the vectorized engine
"""

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numba
import numpy as np

HERE = Path(__file__).parent
sys.path.insert(0, str(HERE))

import quasivel as qv  # noqa: E402
from quasivel.engine import _kernel  # noqa: E402
from numpy_baseline import simulate_numpy  # noqa: E402

PY = sys.executable
RESULTS = {}


def median_time(fn, repeats):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def report(num, title, lines, **figures):
    print(f"[{num}] {title}")
    for line in lines:
        print(f"    {line}")
    RESULTS[num] = {"title": title, **figures}


def bench_single(quick):
    sc = qv.load_scenario("case3")
    dt, T = 1e-3, 60.0
    sc.simulate(dt=dt, t_final=0.01)  # compile / load from cache
    t_k = median_time(lambda: sc.simulate(dt=dt, t_final=T), 3 if quick else 7)
    T_np = 1.0 if quick else 3.0
    t_np = median_time(lambda: simulate_numpy(sc.plant, sc.controller, sc.reference, T_np, dt), 1 if quick else 3)
    steps_k, steps_np = T / dt / t_k, T_np / dt / t_np
    ref = simulate_numpy(sc.plant, sc.controller, sc.reference, T_np, dt)
    r = sc.simulate(dt=dt, t_final=T_np)
    dev = float(np.max(np.abs(np.column_stack([r.eta, r.nu, r.z]) - ref)))
    report(1, "single closed loop, case3 (6 DOF, law (13), reference (39)), dt = 1 ms, 60 s, every step logged", [
        f"compiled kernel : {steps_k:12,.0f} RK4 steps/s  ({t_k * 1e3:.1f} ms per 60 s run)",
        f"plain NumPy     : {steps_np:12,.0f} RK4 steps/s  (baseline, {T_np:g} s horizon)",
        f"ratio           : {steps_k / steps_np:12,.0f} x      max |state difference| = {dev:.2g} (target 1e-9)",
    ], steps_per_s=steps_k, baseline=steps_np, ratio=steps_k / steps_np, max_difference=dev)


def bench_batch(quick):
    sc = qv.load_scenario("case3")
    rng = np.random.default_rng(0)
    B = 200 if quick else 1000
    # mass and buoyancy scaled together: the perturbed vehicle stays neutrally buoyant, as case3's is
    # (with W = m g following the mass and B kept, some draws pitch over to +-90 deg within 60 s)
    plants = [sc.plant.scaled(mass=f, buoyancy=f, added_mass=rng.uniform(0.7, 1.3),
                              linear_damping=rng.uniform(0.5, 1.5), quadratic_damping=rng.uniform(0.5, 1.5))
              for f in rng.uniform(0.8, 1.2, size=B)]
    dt, T = 0.01, 60.0
    qv.simulate_batch(sc, plants[:2], dt=dt, t_final=0.1)  # compile / load
    t_b = median_time(lambda: qv.simulate_batch(sc, plants, dt=dt, t_final=T), 3)
    b = qv.simulate_batch(sc, plants, dt=dt, t_final=T)
    n_seq = 20 if quick else 100
    t_s = median_time(lambda: [qv.simulate(p, sc.controller, sc.reference, dt=dt, t_final=T)
                               for p in plants[:n_seq]], 1 if quick else 3)
    rate_b, rate_s = B * T / dt / t_b, n_seq * T / dt / t_s
    same = all(np.array_equal(b.final_state[i], np.concatenate(
        [(r := qv.simulate(p, sc.controller, sc.reference, dt=dt, t_final=T)).eta[-1], r.nu[-1], r.z[-1]]))
        for i, p in enumerate(plants[:10]))
    report(2, f"batch: {B} perturbed case3 plants, dt = 10 ms, 60 s ({B * T / dt / 1e6:.1f} M steps), "
              f"{os.cpu_count()} cores", [
        f"simulate_batch  : {rate_b:12,.0f} vehicle-steps/s  ({t_b:.2f} s)",
        f"one by one      : {rate_s:12,.0f} vehicle-steps/s  (baseline: qv.simulate per run, logged, 1 core)",
        f"ratio           : {rate_b / rate_s:12.1f} x      first 10 runs bit-identical to qv.simulate: {same}",
    ], vehicle_steps_per_s=rate_b, baseline=rate_s, ratio=rate_b / rate_s, identical=same)


@numba.njit(cache=True, nogil=True, error_model="numpy", fastmath={"reassoc", "contract"})
def _law_unchecked(x, nu_d, nu_d_dot, c, M_A, d_terms, buf, h, out):
    """The 6-DOF real-time law without any input check: the old ``law_rt``, the baseline of the checks."""
    n = 6
    T = buf[0 : 2 * n].reshape((1, 2 * n))
    for i in range(n):
        T[0, i] = nu_d[i]
        T[0, n + i] = nu_d_dot[i]
    w, a = buf[2 * n : 5 * n], buf[5 * n : 6 * n]
    tau_cmd, tau, cs = buf[6 * n : 7 * n], buf[7 * n : 8 * n], buf[8 * n : 10 * n + 1]
    e = buf[10 * n + 2 : 11 * n + 2]
    lx = _kernel.LawX(M_A, d_terms)
    buf[10 * n + 1] = _kernel.law_n(x, T, 0, c, lx, False, e, tau_cmd, tau, w, a, e, cs, h, _kernel.E6, n)
    for i in range(n):
        out[i] = tau[i]
    return 0


def _per_call_ns(fns, batches, calls):
    """Median time per call (ns) of each function, over ``batches`` interleaved batches of ``calls`` calls."""
    per = {k: np.empty(batches) for k in fns}
    for b in range(batches):
        for k, fn in fns.items():
            t0 = time.perf_counter_ns()
            for _ in range(calls):
                fn()
            per[k][b] = (time.perf_counter_ns() - t0) / calls
    return {k: float(np.median(v)) for k, v in per.items()}


def bench_latency(quick):
    sc = qv.load_scenario("case3")
    rt = qv.RealTimeLaw.from_scenario(sc)
    rng = np.random.default_rng(1)
    x = rng.normal(size=18)
    nd, ndd = sc.reference.evaluate(1.0)
    nd, ndd = np.ascontiguousarray(nd, dtype=float), np.ascontiguousarray(ndd, dtype=float)
    N = 20_000 if quick else 200_000
    ts = np.empty(N)
    for i in range(N):
        t0 = time.perf_counter_ns()
        rt(x, nd, ndd)
        ts[i] = time.perf_counter_ns() - t0
    M = 2_000 if quick else 10_000
    tn = np.empty(M)
    for i in range(M):
        t0 = time.perf_counter_ns()
        sc.controller(x[:6], x[6:12], x[12:], nd, ndd)
        tn[i] = time.perf_counter_ns() - t0
    m_rt, m_np = np.median(ts) / 1e3, np.median(tn) / 1e3
    # the cost of the input checks: the same law without them, called the same ways, interleaved
    out, c, buf, h = np.empty(6), rt._c, rt._buf.copy(), rt.period
    MA, DT = rt._M_A, rt._d_terms
    checked = _kernel.law_rt  # locked to its one signature by RealTimeLaw

    class Unchecked:  # quasivel 0.1's RealTimeLaw.__call__: no check, returns its own buffer
        def __call__(self, x, nu_d, nu_d_dot):
            self.code = _law_unchecked(x, nu_d, nu_d_dot, c, MA, DT, buf, h, out)
            return out

    old = Unchecked()
    assert np.allclose(rt(x, nd, ndd), old(x, nd, ndd), rtol=1e-12)
    per = _per_call_ns({
        "raw": lambda: _law_unchecked(x, nd, ndd, c, MA, DT, buf, h, out),
        "kernel": lambda: checked(x, nd, ndd, c, MA, DT, rt._vert, buf, h, out),
        "old": lambda: old(x, nd, ndd),
        "out": lambda: rt(x, nd, ndd, out),
        "out_kw": lambda: rt(x, nd, ndd, out=out),
        "fresh": lambda: rt(x, nd, ndd),
    }, 50 if quick else 300, 1000)
    checks, kernel_checks, fresh = per["out"] - per["old"], per["kernel"] - per["raw"], per["fresh"] - per["out"]
    report(3, "one call of the GVC law from Python (state in, tau out)", [
        f"RealTimeLaw     : median {m_rt:8.2f} us, 99th percentile {np.percentile(ts, 99) / 1e3:.2f} us "
        "(inputs checked, a new array returned)",
        f"NumPy law (13)  : median {m_np:8.2f} us  (baseline, GVCController.__call__)",
        f"ratio           : {m_np / m_rt:8.1f} x faster",
        f"per call (median over batches of 1000): compiled law without checks {per['raw']:.0f} ns, with "
        f"checks {per['kernel']:.0f} ns; 0.1's unchecked wrapper {per['old']:.0f} ns; rt(x, nu_d, nu_d_dot, out) "
        f"{per['out']:.0f} ns (out= by keyword {per['out_kw']:.0f} ns); rt(x, nu_d, nu_d_dot) {per['fresh']:.0f} ns",
        f"input checks    : {checks:8.0f} ns per call over the unchecked wrapper ({kernel_checks:.0f} ns of it "
        f"in the compiled call: signature, lengths, finiteness); a new array: {fresh:.0f} ns",
    ], median_us=m_rt, baseline_us=m_np, ratio=m_np / m_rt, per_call_ns=per, check_cost_ns=checks,
        kernel_check_cost_ns=kernel_checks, fresh_array_cost_ns=fresh)


def _wall(cmd, env=None, repeats=1):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def bench_startup(quick):
    cli = [PY, "-m", "quasivel.cli", "run", "case3", "--out"]
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, MPLBACKEND="Agg")
        _wall(cli + [f"{tmp}/w"], env)  # make sure the default cache is warm
        warm = _wall(cli + [f"{tmp}/w"], env, 3)
        cold_env = dict(env, NUMBA_CACHE_DIR=f"{tmp}/empty-cache")
        cold = _wall(cli + [f"{tmp}/c"], cold_env)
        floor = _wall([PY, "-c", "import numpy, scipy.integrate, numba, matplotlib.figure, pydantic, pyarrow"], env, 3)
    report(4, "start-up: `quasivel run case3` in a new process (60 s at 1 ms, CSV, summary, 3 figures)", [
        f"warm cache      : {warm:8.2f} s   (target 3 s)",
        f"cold compile    : {cold:8.2f} s   (target 30 s; empty NUMBA_CACHE_DIR)",
        f"import floor    : {floor:8.2f} s   (baseline: python -c 'import numpy, scipy, numba, matplotlib, ...')",
        f"ratio warm/floor: {warm / floor:8.2f}",
    ], warm_s=warm, cold_s=cold, baseline_s=floor)


# peak memory from VmHWM (ru_maxrss would include the parent's size: it survives fork + exec)
_LONG = """
import sys, time, quasivel as qv
sc = qv.load_scenario("case3")
sc.simulate(dt=1e-3, t_final=0.01)
T = float(sys.argv[1])
t0 = time.perf_counter()
r = sc.simulate(dt=1e-3, t_final=T, log_every=100)
el = time.perf_counter() - t0
hwm = [line for line in open("/proc/self/status") if line.startswith("VmHWM")][0].split()[1]
print(el, int(hwm) / 1024, len(r.t))
"""


def bench_long(quick):
    out = {}
    for T in (900.0, 3600.0):
        res = subprocess.run([PY, "-c", _LONG, str(T)], check=True, capture_output=True, text=True)
        el, rss, k = res.stdout.split()
        out[T] = (float(el), float(rss), int(k))
    (t15, m15, _), (t60, m60, k60) = out[900.0], out[3600.0]
    report(5, "long horizon: 1 h simulated at 1 kHz (3.6 M steps), logged at 10 Hz", [
        f"1 h             : {t60:8.2f} s, peak RSS {m60:6.0f} MB, {k60} samples (target 300 MB)",
        f"15 min          : {t15:8.2f} s, peak RSS {m15:6.0f} MB (baseline)",
        f"time ratio      : {t60 / t15:8.2f} (4.00 = linear in the horizon)",
    ], seconds=t60, peak_rss_mb=m60, baseline_seconds=t15, ratio=t60 / t15)


def bench_accuracy(quick):
    sc = qv.load_scenario("case3")
    T = 10.0 if quick else 60.0
    dt = 1e-3
    r = sc.simulate(dt=dt, t_final=T)
    t0 = time.perf_counter()
    zoh = qv.simulate_ivp(sc.plant, sc.controller, sc.reference, t_final=T, dt=dt, rtol=1e-10, atol=1e-12)
    t_zoh = time.perf_counter() - t0
    cont = qv.simulate_ivp(sc.plant, sc.controller, sc.reference, t_final=T, dt=dt, zoh=False,
                           rtol=1e-10, atol=1e-12)
    e_zoh = float(np.max(np.abs(r.nu - zoh.nu)))
    e_cont = float(np.max(np.abs(r.nu - cont.nu)))
    t_k = median_time(lambda: sc.simulate(dt=dt, t_final=T), 3)
    report(6, f"accuracy: case3, dt = 1 ms, {T:g} s, against solve_ivp (DOP853, rtol 1e-10, atol 1e-12)", [
        f"RK4 vs solve_ivp, same zero-order hold : max |nu difference| = {e_zoh:.2e}  (target 1e-6)",
        f"RK4 vs solve_ivp, continuous control   : max |nu difference| = {e_cont:.2e}  (the zero-order-hold effect)",
        f"time: RK4 kernel {t_k:.3f} s, solve_ivp with hold {t_zoh:.1f} s (baseline); "
        f"ratio {t_zoh / t_k:,.0f} x",
    ], max_nu_error_zoh=e_zoh, max_nu_error_continuous=e_cont, kernel_s=t_k, baseline_s=t_zoh)


def bench_cli_startup(quick):
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run([PY, str(HERE / "cli_startup.py"), "--runs", "3" if quick else "7", "--json", f"{tmp}/f.json"],
                       check=True, stdout=subprocess.DEVNULL)
        f = json.loads(Path(tmp, "f.json").read_text())
    report(7, "`quasivel --help` in a new process vs a minimal click program (median of runs)", [
        f"quasivel --help : {f['quasivel_s'] * 1e3:8.0f} ms, peak RSS {f['quasivel_mb']:6.1f} MB",
        f"minimal click   : {f['click_s'] * 1e3:8.0f} ms, peak RSS {f['click_mb']:6.1f} MB (baseline)",
        f"ratio           : {f['time_ratio']:8.2f} x time, {f['rss_ratio']:.2f} x memory (target 3)",
    ], **f)


def bench_c_law(quick):
    from c_law_step import c_step_ns

    c = c_step_ns(200_000 if quick else 2_000_000, 3 if quick else 7)
    rt = qv.RealTimeLaw.from_scenario(qv.load_scenario("case3"))
    x, out = np.random.default_rng(1).normal(size=18) * 0.1, np.empty(6)
    nd, ndd = np.full(6, 0.25), np.full(6, 0.01)
    py = _per_call_ns({"rt": lambda: rt(x, nd, ndd, out)}, 20 if quick else 100, 1000)["rt"]
    report(8, "one step of the generated C law (`quasivel codegen case3`, 6 DOF, GVC (13))", [
        f"qv_law_step     : {c['ns_per_step']:8.0f} ns per step (median of {len(c['runs_ns'])} runs of a "
        f"gcc -O2 driver; {c['compiler']})",
        f"RealTimeLaw     : {py:8.0f} ns per call from Python, rt(x, nu_d, nu_d_dot, out) (baseline)",
        f"ratio           : {py / c['ns_per_step']:8.1f} x",
    ], ns_per_step=c["ns_per_step"], runs_ns=c["runs_ns"], baseline_ns=py, ratio=py / c["ns_per_step"])


def _legacy_run(sc, dt, T):
    """case3 through the frozen kernel of quasivel 0.2.0.dev0 (flat arrays, no real-vehicle features)."""
    import legacy_kernel as lk

    p, c = sc.plant, sc.controller
    n, n_steps = p.dof, round(T / dt)
    flat = np.concatenate([p.M.ravel(), p.M_inv.ravel(), p.linear_damping.ravel(), p.quadratic_damping.ravel(),
                           [p.weight, p.buoyancy], p.r_g, p.r_b])
    x = np.zeros(3 * n)
    from quasivel.sim.simulate import DivergenceBounds

    lim = DivergenceBounds.for_loop(p, c, sc.reference, x, T).kernel_arrays()
    K = lk.n_log_samples(n_steps, 1)
    log_t, log = np.empty(K), np.empty((K, 6 * n + 1))
    ref = sc.reference.kernel_arrays()
    st, _, k = lk.run6(x, 0.0, dt, n_steps, 1, 1, flat, c.kernel_arrays(), lk.RefArrays(*ref[:4]), log_t, log,
                       np.zeros(0), False, lim, np.zeros(2))
    return log[:k]


def bench_features(quick):
    from quasivel.engine import run_c
    from quasivel.sim import simulate as simulate_mod

    sc = qv.load_scenario("case3")
    dt, T = 1e-3, 60.0
    before = os.environ.get(run_c.ENGINE_ENV)
    os.environ[run_c.ENGINE_ENV] = "numba"  # the numba entries against the frozen kernel, as before the C run
    try:
        sc.simulate(dt=dt, t_final=0.01)
        _legacy_run(sc, dt, 0.01)
        reps = 5 if quick else 15
        new, old, c_run = [], [], []
        for _ in range(reps):  # alternated, so that the machine's load falls on both alike
            os.environ[run_c.ENGINE_ENV] = "numba"
            t0 = time.perf_counter()
            r = sc.simulate(dt=dt, t_final=T)
            new.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            lg = _legacy_run(sc, dt, T)
            old.append(time.perf_counter() - t0)
            os.environ[run_c.ENGINE_ENV] = "c"
            t0 = time.perf_counter()
            rc = sc.simulate(dt=dt, t_final=T)
            c_run.append(time.perf_counter() - t0)
        os.environ[run_c.ENGINE_ENV] = "numba"
        same = bool(np.array_equal(np.column_stack([r.eta, r.nu, r.z]), lg[:, :18]))
        c_dev = float(np.abs(rc.nu - r.nu).max() / np.abs(r.nu).max())
        t_new, t_old, t_c = (float(np.percentile(v, 10)) for v in (new, old, c_run))
        # the entry that carries the features, with all of them off at run time (what runs without the plain entry)
        kernel_for = simulate_mod.kernel_for
        simulate_mod.kernel_for = lambda n, plane=None, attitude="euler", features=True, engine="numba": kernel_for(
            n, plane, attitude)
        try:
            sc.simulate(dt=dt, t_final=0.01)
            t_full = float(np.percentile([median_time(lambda: sc.simulate(dt=dt, t_final=T), 1)
                                          for _ in range(3 if quick else 7)], 10))
        finally:
            simulate_mod.kernel_for = kernel_for
        bl = qv.load_scenario("bluerov2_current")
        Tb = float(bl.options.get("t_final", 60.0))
        dtb = float(bl.options.get("dt", 1e-3))
        t_on = {}
        for engine in ("numba", "c"):
            os.environ[run_c.ENGINE_ENV] = engine
            bl.simulate(t_final=0.2)
            t_on[engine] = float(np.percentile([median_time(lambda: bl.simulate(), 1) for _ in range(3 if quick else 7)],
                                               10))
    finally:
        if before is None:
            os.environ.pop(run_c.ENGINE_ENV, None)
        else:
            os.environ[run_c.ENGINE_ENV] = before
    report(9, "single closed loop with the real-vehicle features off (case3, dt = 1 ms, 60 s) vs the kernel before them",
           [f"features off    : {t_new * 1e3:8.1f} ms per run, numba (10th percentile of {reps} alternated runs)",
            f"0.2 kernel      : {t_old * 1e3:8.1f} ms per run (baseline: benchmarks/legacy_kernel.py)",
            f"ratio           : {t_old / t_new:8.3f} (1 = as fast; target >= 0.95)   bit-identical: {same}",
            f"features entry  : {t_full * 1e3:8.1f} ms per run with every feature off at run time, not compiled out "
            f"(ratio {t_old / t_full:.3f})",
            f"C run (default) : {t_c * 1e3:8.1f} ms per run (ratio to the 0.2 kernel {t_old / t_c:.3f}; "
            f"largest |nu| difference from numba {c_dev:.1e} of its scale)",
            f"bluerov2_current: {t_on['numba'] * 1e3:8.1f} ms numba, {t_on['c'] * 1e3:.1f} ms C per {Tb:g} s run at "
            f"dt = {dtb:g} s (current, 8-thruster allocation and lag, sensors, discrete controller): "
            f"{Tb / dtb / t_on['c']:,.0f} RK4 steps/s in C"],
           ms_off=t_new * 1e3, baseline_ms=t_old * 1e3, ratio=t_old / t_new, ms_features_entry=t_full * 1e3,
           identical=same, ms_c=t_c * 1e3, ratio_c=t_old / t_c, ms_bluerov2=t_on["numba"] * 1e3,
           ms_bluerov2_c=t_on["c"] * 1e3)


def _rel(a, b):
    """Largest ``|a - b| / max(|b|, 1e-300)`` over the finite entries of b."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    ok = np.isfinite(b)
    return float(np.max(np.abs(a[ok] - b[ok]) / np.maximum(np.abs(b[ok]), 1e-300))) if ok.any() else 0.0


def _batch_vs_single(sc, plants, n_seq, reps, engine):
    """(batch rate, one-by-one rate, largest relative difference of the final states over the first 10 runs)."""
    dt, T = float(sc.options["dt"]), float(sc.options["t_final"])
    opts = {k: sc.options[k] for k in ("control_period", "environment", "actuators", "sensors", "integrator",
                                        "current_feedforward", "eta0", "nu0") if sc.options.get(k) is not None}
    qv.simulate_batch(sc, plants[:2], dt=dt, t_final=0.1, engine=engine)  # compile / load
    t_b = median_time(lambda: qv.simulate_batch(sc, plants, dt=dt, t_final=T, engine=engine), reps)
    b = qv.simulate_batch(sc, plants, dt=dt, t_final=T, engine=engine)
    one = lambda p: qv.simulate_closed_loop(p, sc.controller, sc.reference, dt=dt, t_final=T, **opts)  # noqa: E731
    one(plants[0])
    t_s = median_time(lambda: [one(p) for p in plants[:n_seq]], reps)
    dev = max(_rel(b.final_state[i], np.concatenate([(r := one(p)).eta[-1], r.nu[-1], r.z[-1]]))
              for i, p in enumerate(plants[:10]))
    steps = T / dt
    return len(plants) * steps / t_b, n_seq * steps / t_s, dev, t_b


_HWM = """
import atexit, sys
def _hwm(path):  # the peak resident memory of this process (kB), written when it exits
    with open("/proc/self/status") as f:
        open(path, "w").write(next(line.split()[1] for line in f if line.startswith("VmHWM:")))
atexit.register(_hwm, sys.argv.pop())
from quasivel.cli import main
sys.argv[0] = "quasivel"
main()
"""


def _sweep_run(engine, samples):
    """Wall time (s) and peak memory (MB, VmHWM of the process itself) of
    ``quasivel sweep case2 --samples N --dt 0.01`` in a new process.

    VmHWM, not the ``wait4`` rusage: Linux keeps a process's maxrss across ``execve``, so the child of
    this (large) benchmark process would report this process's size.
    """
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, QUASIVEL_BATCH_ENGINE=engine)
        hwm = Path(tmp) / "hwm"
        cmd = [PY, "-c", _HWM, "sweep", "case2", "--samples", str(samples), "--seed", "1", "--dt", "0.01",
               "--out", str(Path(tmp) / "s.sqlite"), str(hwm)]
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        wall = time.perf_counter() - t0
        if proc.returncode != 0:
            raise RuntimeError(f"quasivel sweep failed ({engine}): {proc.stderr.decode()[-2000:]}")
        return wall, int(hwm.read_text()) / 1024.0


def bench_soa(quick):
    """Issue 10's five figures: the vectorized batch against one run at a time."""
    import soa

    B = 200 if quick else 1000
    sc, plants = soa.perturbed_case3(B)
    n_seq, reps = (20, 1) if quick else (100, 3)
    sc.options.update(dt=0.01, t_final=60.0)
    r1, s1, d1, t1 = _batch_vs_single(sc, plants, n_seq, reps, "auto")
    r1s, _, d1s, t1s = _batch_vs_single(sc, plants, 5, 1, "scalar")
    bl = qv.load_scenario("bluerov2_current")
    rng = np.random.default_rng(2)
    plants2 = [bl.plant.scaled(added_mass=rng.uniform(0.8, 1.2), linear_damping=rng.uniform(0.8, 1.2),
                               quadratic_damping=rng.uniform(0.8, 1.2)) for _ in range(B)]
    r2, s2, d2, t2 = _batch_vs_single(bl, plants2, n_seq // 2, reps, "auto")
    r2s, _, d2s, t2s = _batch_vs_single(bl, plants2, 5, 1, "scalar")
    share = None
    try:
        share = soa.packed_share(soa.hot_loop_asm())
    except Exception as exc:  # inspection needs a compile without the cache; report why it is missing
        share = {"error": str(exc)}
    samples = 2000 if quick else 20000
    (w_old, m_old), (w_new, m_new) = _sweep_run("scalar", samples), _sweep_run("auto", samples)
    t9 = RESULTS.get(9, {})
    lines = [
        f"1. case3 x {B}, dt 10 ms, 60 s: simulate_batch {r1:12,.0f} vehicle-steps/s ({t1:.2f} s); one by one "
        f"(qv.simulate, 1 core) {s1:,.0f}; ratio {r1 / s1:.1f} x (target >= 6, aim 10); the scalar batch engine "
        f"{r1s:,.0f} ({r1s / s1:.1f} x, {t1s:.2f} s)",
        f"2. bluerov2_current x {B} (current, 8-thruster QP allocation, lag, DVL noise, 10 Hz discrete law): "
        f"{r2:12,.0f} vehicle-steps/s ({t2:.2f} s); one by one {s2:,.0f}; ratio {r2 / s2:.1f} x (target >= 4); "
        f"the scalar batch engine {r2s:,.0f} ({r2s / s2:.1f} x, {t2s:.2f} s)",
        f"3. largest relative difference of a run's final state against its single run: case3 {d1:.2g} "
        f"(scalar engine {d1s:.2g}), bluerov2_current {d2:.2g} (scalar engine {d2s:.2g}) (target <= 1e-12)",
        "4. single run: " + (f"{t9['ms_off']:.1f} ms vs the 0.2 kernel's {t9['baseline_ms']:.1f} ms "
                             f"(ratio {t9['ratio']:.3f}, benchmark 9 of this run)" if t9 else
                             "see benchmark 9 (run with --only 9,10)"),
        f"5. quasivel sweep case2 --samples {samples} --dt 0.01: scalar engine {w_old:.1f} s, {m_old:.0f} MB peak; "
        f"vectorized {w_new:.1f} s, {m_new:.0f} MB ({w_old / w_new:.2f} x)",
        f"   packed double instructions in the SoA hot loop: {share}",
    ]
    report(10, "vectorized (structure-of-arrays) batch: the five targets of issue 10", lines,
           ratio_case3=r1 / s1, rate_case3=r1, baseline_case3=s1, ratio_scalar_engine=r1s / s1,
           ratio_bluerov2=r2 / s2, rate_bluerov2=r2, ratio_bluerov2_scalar_engine=r2s / s2, max_rel_diff_case3=d1, max_rel_diff_bluerov2=d2,
           sweep_scalar_s=w_old, sweep_scalar_mb=m_old, sweep_soa_s=w_new, sweep_soa_mb=m_new, packed=share)


BENCHES = {1: bench_single, 2: bench_batch, 3: bench_latency, 4: bench_startup, 5: bench_long, 6: bench_accuracy,
           7: bench_cli_startup, 8: bench_c_law, 9: bench_features, 10: bench_soa}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="fewer repeats and shorter baselines")
    ap.add_argument("--only", default="", help="comma-separated benchmark numbers, e.g. 1,3")
    ap.add_argument("--json", type=Path, help="also write the figures to this JSON file")
    args = ap.parse_args()
    which = [int(s) for s in args.only.split(",") if s] or list(BENCHES)
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, {platform.platform()}, Python "
          f"{platform.python_version()}, numpy {np.__version__}, numba {numba.__version__}, "
          f"quasivel {qv.__version__}")
    for k in which:
        BENCHES[k](args.quick)
    if args.json:
        args.json.write_text(json.dumps(RESULTS, indent=2))


if __name__ == "__main__":
    main()
