"""The structure-of-arrays batch kernel against one run at a time (issue 10, targets 1 and 3).

Prints, for 1,000 perturbed case3 runs (dt = 10 ms, 60 s; the plants of ``benchmarks/run.py``
benchmark 2):

* vehicle-steps/s of the runs through :func:`quasivel.engine._kernel_soa.run_batch_soa` on all cores,
  of the scalar batch kernel (``_kernel.BATCH``) on all cores, and of the same runs one by one
  through ``qv.simulate`` on one core (a sample of them), measured in this process, and the ratios;
* the largest differences: SoA final states against ``qv.simulate`` (the sample), SoA metrics
  against the scalar batch (all runs), next to the difference a 1-ulp change of each plant's mass
  makes in the scalar batch (the problem's own sensitivity to rounding);
* the share of packed double instructions in the hot loop (numba ``inspect_asm`` of one group's
  advance, compiled without the disk cache, with the SLP vectorizer as the kernel is);
* flops per run-step (counted by :func:`flops_per_step`), the GFLOP/s they make and the fraction
  of the machine's peak (cores x FMA pipes x doubles per vector x 2 x clock).

Run: ``.venv/bin/python benchmarks/soa.py [--quick]``.
"""

from __future__ import annotations

import os
import re
import sys
import time

import numba as nb
import numpy as np

import quasivel as qv
from quasivel.engine import _kernel, _kernel_soa
from quasivel.sim import batch
from quasivel.engine._kernel_soa_math import LANES, W

QUICK = "--quick" in sys.argv


def perturbed_case3(B, seed=0, ulp=0):
    """The perturbed case3 plants of benchmark 2 (``ulp``: the masses moved by that many ulps)."""
    sc = qv.load_scenario("case3")
    rng = np.random.default_rng(seed)
    f = rng.uniform(0.8, 1.2, size=B) * (1.0 + ulp * 2.0 ** -52)
    return sc, [sc.plant.scaled(mass=fi, buoyancy=fi, added_mass=rng.uniform(0.7, 1.3),
                                linear_damping=rng.uniform(0.5, 1.5), quadratic_damping=rng.uniform(0.5, 1.5))
                for fi in f]


def packed_batch(sc, plants, **kw):
    """The batch as ``simulate_batch`` packs it for the kernels (:func:`quasivel.sim.batch.pack_batch`)."""
    return batch.pack_batch(sc, plants, **kw)


def run_engine(pb, engine):
    """Run a copy of the packed batch on ``engine``: (final states, metrics, statuses, steps, info)."""
    pb = pb._replace(**{f: getattr(pb, f).copy() for f in ("X", "MT", "status", "steps", "INFO")})
    batch.run_packed(pb, engine)
    return pb.X, pb.MT, pb.status, pb.steps, pb.INFO


def median_time(fn, reps):
    ts = []
    for _ in range(reps):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return float(np.median(ts))


def rel_diff(a, b, axis_scale=False):
    """Largest ``|a - b| / |b|`` over finite entries (``axis_scale``: ``/ max |b|`` of each column instead)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    ok = np.isfinite(a) & np.isfinite(b)
    if not ok.any():
        return 0.0
    d = np.where(ok, np.abs(a - b), 0.0)
    if axis_scale:
        s = np.max(np.where(ok, np.abs(b), 0.0), axis=0)
        return float(np.max(d.max(axis=0) / np.where(s > 0, s, 1.0)))
    s = np.where(ok, np.abs(b), 1.0)
    return float(np.max(np.where(d > 0, d / np.where(s > 0, s, 1e-300), 0.0)))


def flops_per_step(n: int = 6, hold: int = 1) -> int:
    """Floating-point operations of one run-step of the E6 loop as the SoA kernel does them (FMA = 2).

    Per RK4 stage: M nu (2 n^2), C(nu) nu (30), D(nu) nu (4 n^2: abs, multiply, add, multiply-add),
    g(eta) (21), eta_dot (47 with 1/cos theta), M^-1 (tau - rhs) (n^2 subtractions hoisted to n, 2 n^2),
    z_dot (n), three sincos (3 x 30); the stage state (2 (ne + 2n)) for stages 2-4; the update
    (6 (ne + 2n)). The law per tick: w (5 n), M nu and C (2 n^2 + 30), D (4 n^2), g (21), the L loop
    (6 n^2 + 6 n), the clip (2 n), the sincos of phi and theta reused by stage 1. The sample: s_xi
    (4 n^2), the metrics (~ 25 n). The end-of-step checks: 2 (ne + 2n) + a sincos.
    """
    m = 3 * n
    sc = 30
    stage = 2 * n * n + 30 + 4 * n * n + 21 + 47 + n + 2 * n * n + n + 3 * sc
    rk4 = 4 * stage + 3 * 2 * m + 6 * m - sc  # stage 1's angles come from the law
    law = 5 * n + 2 * n * n + 30 + 4 * n * n + 21 + 6 * n * n + 6 * n + 2 * n + 3 * sc
    sample = 4 * n * n + 25 * n
    checks = 2 * m + sc
    return rk4 + law // hold + sample + checks


def packed_share(asm: str) -> dict:
    """Counts of double-precision arithmetic instructions in ``asm``: packed (ymm/zmm, xmm) and scalar (sd)."""
    arith = r"(?:add|sub|mul|div|fn?madd\d+|fn?msub\d+|max|min|sqrt|and|andn|or|xor|blendv|cmp\w*|round)"
    packed_wide = packed_xmm = scalar = 0
    for line in asm.splitlines():
        s = line.strip()
        mm = re.match(r"v?" + arith + r"(pd|sd)\s+(.*)", s)
        if not mm:
            continue
        if mm.group(1) == "sd":
            scalar += 1
        elif "ymm" in mm.group(2) or "zmm" in mm.group(2):
            packed_wide += 1
        else:
            packed_xmm += 1
    total = packed_wide + packed_xmm + scalar
    return {"wide": packed_wide, "xmm": packed_xmm, "scalar": scalar,
            "share": (packed_wide + packed_xmm) / total if total else 0.0}


def hot_loop_asm() -> str:
    """Assembly of one group's advance (the parallel entry's body), compiled here without the cache."""
    from quasivel.engine._kernel_soa import SOA_FLAGS, Features, _advance_group, slp_vectorize

    @nb.njit(cache=False, **SOA_FLAGS)
    def probe(S, T, i0, i1, n_steps, t0, dt, hold, Xo, MTo, status, steps, INFO):
        z1, z2 = np.zeros((1, 0)), np.zeros((1, 6, 0))
        act = _kernel.Act(z2, z1, z1, z1, z1, z1, 0)
        fx = Features(False, 0, False, 1)
        _advance_group(S, T, np.empty(0), i0, i1, n_steps, t0, dt, hold, False, False, 0, fx, act,
                       np.zeros((1, 0, 12)), np.empty(6), np.empty(0), Xo, MTo, status, steps, INFO, 0, _kernel.E6, 6,
                       6)

    sig = (nb.float64[::1], nb.float64[:, ::1], nb.int64, nb.int64, nb.int64, nb.float64, nb.float64, nb.int64,
           nb.float64[:, ::1], nb.float64[:, ::1], nb.int64[::1], nb.int64[::1], nb.float64[:, ::1])
    with slp_vectorize():
        probe.compile(sig)
    return probe.inspect_asm(sig)


def peak_gflops() -> tuple[float, float]:
    """(clock GHz, peak GFLOP/s of all cores: cores x 2 FMA pipes x LANES doubles x 2 flops x clock)."""
    ghz = 0.0
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("cpu MHz"):
                    ghz = max(ghz, float(line.split(":")[1]) / 1000.0)
    except OSError:
        pass
    return ghz, (os.cpu_count() or 1) * 2 * LANES * 2 * ghz


def main():
    B = 200 if QUICK else 1000
    n_seq = 20 if QUICK else 100
    dt, T = 0.01, 60.0
    sc, plants = perturbed_case3(B)
    pb = packed_batch(sc, plants, dt=dt, t_final=T)
    n_steps, hold = pb.n_steps, pb.hold
    assert _kernel_soa.soa_supported(pb.v, pb.C, pb.P, pb.LX, pb.ENV, pb.ACT, pb.SENS, pb.flags)
    run_engine(pb, "soa")  # compile / load
    run_engine(pb, "scalar")
    reps = 2 if QUICK else 3
    t_soa = median_time(lambda: run_engine(pb, "soa"), reps)
    t_bat = median_time(lambda: run_engine(pb, "scalar"), reps)
    qv.simulate(plants[0], sc.controller, sc.reference, dt=dt, t_final=0.1)
    seq = []
    t_seq = median_time(lambda: seq.append([qv.simulate(p, sc.controller, sc.reference, dt=dt, t_final=T)
                                            for p in plants[:n_seq]]), 1 if QUICK else 3)
    steps_all = B * n_steps
    r_soa, r_bat, r_seq = steps_all / t_soa, steps_all / t_bat, n_seq * n_steps / t_seq
    Xs, MTs, sts, sps, _ = run_engine(pb, "soa")
    Xb, MTb, stb, spb, _ = run_engine(pb, "scalar")
    one = np.array([np.concatenate([r.eta[-1], r.nu[-1], r.z[-1]]) for r in seq[-1]])
    _, plants_ulp = perturbed_case3(B, ulp=1)
    Xu, MTu, _, _, _ = run_engine(packed_batch(sc, plants_ulp, dt=dt, t_final=T), "scalar")
    ok = (sts == 0) & (stb == 0)
    print(f"SoA batch kernel: {B} perturbed case3 runs, dt = 10 ms, 60 s ({steps_all / 1e6:.1f} M run-steps), "
          f"{os.cpu_count()} cores, block W = {W} runs ({LANES} doubles per vector x {W // LANES}), "
          f"load average {os.getloadavg()[0]:.1f}")
    print(f"  SoA batch       : {r_soa:12,.0f} vehicle-steps/s  ({t_soa:.2f} s)")
    print(f"  scalar batch    : {r_bat:12,.0f} vehicle-steps/s  ({t_bat:.2f} s, _kernel.BATCH, all cores)")
    print(f"  one by one      : {r_seq:12,.0f} vehicle-steps/s  ({n_seq} runs through qv.simulate, logged, 1 core)")
    print(f"  ratio           : {r_soa / r_seq:12.1f} x one by one, {r_soa / r_bat:.1f} x the scalar batch")
    print(f"  statuses and steps equal to the scalar batch: {bool(np.array_equal(sts, stb) and np.array_equal(sps, spb))}")
    print(f"  largest difference, final state vs qv.simulate ({n_seq} runs): "
          f"{rel_diff(Xs[:n_seq], one):.2e} relative ({rel_diff(Xs[:n_seq], one, True):.2e} of the column's scale)")
    print(f"  largest difference, metrics vs the scalar batch ({int(ok.sum())} runs): "
          f"{rel_diff(MTs[ok], MTb[ok]):.2e} relative ({rel_diff(MTs[ok], MTb[ok], True):.2e} of the column's scale)")
    print(f"  for scale, the scalar batch with every mass moved by 1 ulp: final state "
          f"{rel_diff(Xu, Xb):.2e} relative ({rel_diff(Xu, Xb, True):.2e}), metrics {rel_diff(MTu[ok], MTb[ok]):.2e}"
          f" ({rel_diff(MTu[ok], MTb[ok], True):.2e})")
    share = packed_share(hot_loop_asm())
    print(f"  hot loop (one group's advance, static count): {share['wide']} packed ymm/zmm + {share['xmm']} packed xmm"
          f" vs {share['scalar']} scalar double instructions: {100 * share['share']:.0f} % packed")
    fl = flops_per_step(6, hold)
    ghz, peak = peak_gflops()
    gf = fl * r_soa / 1e9
    print(f"  flops per run-step: {fl}; {gf:.1f} GFLOP/s; peak {peak:.1f} GFLOP/s ({os.cpu_count()} cores x 2 FMA x "
          f"{LANES} doubles x 2 x {ghz:.2f} GHz): {100 * gf / peak:.1f} % of peak")


if __name__ == "__main__":
    main()
