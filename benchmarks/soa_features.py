"""The vectorized batch with the real-vehicle features (issue 10, target 2), around the kernel.

Prints, in one process:

* 1,000 perturbed bluerov2_current runs (current, eight thrusters with QP allocation and lag, DVL-like
  noise, the 10 Hz discrete controller; dt = 10 ms, 60 s), packed once (``pack_batch``) and run
  (``run_packed``) on the vectorized and the scalar batch engines, against 50 of them one by one
  through ``simulate_closed_loop`` on one core, and the largest difference between the engines;
* the time of one exact allocation (``allocate_qp``) on random forces, the part of the vectorized
  run that stays scalar per lane;
* 1,000 case3 runs on the vectorized kernel's plain entry and on its features entry with every
  feature off (why both exist).

Run: ``.venv/bin/python benchmarks/soa_features.py``.
"""

from __future__ import annotations

import time

import numba as nb
import numpy as np

import quasivel as qv
from quasivel.model.allocation_kernel import allocate_qp
from quasivel.engine import _kernel, _kernel_soa

from soa import median_time, packed_batch, perturbed_case3, rel_diff, run_engine


def bluerov2(B=1000, n_seq=50):
    bl = qv.load_scenario("bluerov2_current")
    rng = np.random.default_rng(2)
    plants = [bl.plant.scaled(added_mass=rng.uniform(0.8, 1.2), linear_damping=rng.uniform(0.8, 1.2),
                              quadratic_damping=rng.uniform(0.8, 1.2)) for _ in range(B)]
    pb = packed_batch(bl, plants)
    run_engine(pb, "soa")
    run_engine(pb, "scalar")
    t_soa = median_time(lambda: run_engine(pb, "soa"), 3)
    t_sc = median_time(lambda: run_engine(pb, "scalar"), 3)
    opts = {k: bl.options[k] for k in ("control_period", "environment", "actuators", "sensors", "integrator", "eta0")
            if bl.options.get(k) is not None}
    one = lambda p: qv.simulate_closed_loop(p, bl.controller, bl.reference, dt=0.01, t_final=60.0, **opts)  # noqa
    one(plants[0])
    t_one = median_time(lambda: [one(p) for p in plants[:n_seq]], 3) / n_seq
    steps = pb.n_steps
    a, b = run_engine(pb, "soa"), run_engine(pb, "scalar")
    print(f"bluerov2_current x {B} (dt 10 ms, 60 s), pack_batch once, run_packed:")
    print(f"  vectorized   : {B * steps / t_soa:12,.0f} vehicle-steps/s ({t_soa:.2f} s)")
    print(f"  scalar engine: {B * steps / t_sc:12,.0f} vehicle-steps/s ({t_sc:.2f} s)")
    print(f"  one by one   : {steps / t_one:12,.0f} vehicle-steps/s ({t_one * 1e3:.2f} ms per run, 1 core)")
    print(f"  ratio        : {B * t_one / t_soa:.2f} x one by one ({t_sc / t_soa:.2f} x the scalar engine)")
    print(f"  statuses equal: {bool(np.array_equal(a[2], b[2]))}; final states {rel_diff(a[0], b[0]):.2e} relative, "
          f"{rel_diff(a[0], b[0], True):.2e} of the column's scale")
    return pb


def allocation_time(pb, N=200_000):
    @nb.njit(cache=False)
    def many(T, taus, fmin, fmax, w, f):
        s = 0.0
        for i in range(taus.shape[0]):
            allocate_qp(T, taus[i], fmin, fmax, w, f)
            s += f[0]
        return s

    A = pb.ACT
    taus = np.random.default_rng(0).normal(size=(N, 6)) * np.array([20.0, 20.0, 20.0, 1.0, 1.0, 1.0])
    f = np.zeros(A.T.shape[-1])
    many(A.T[0], taus[:10], A.f_min[0], A.f_max[0], A.weights[0], f)
    t = time.perf_counter()
    many(A.T[0], taus, A.f_min[0], A.f_max[0], A.weights[0], f)
    us = (time.perf_counter() - t) / N * 1e6
    ticks = pb.X.shape[0] * (pb.n_steps // pb.hold + 1)
    print(f"  allocate_qp: {us:.2f} us per solve (random forces); {ticks:,} solves in the batch = "
          f"{ticks * us * 1e-6:.2f} s of core time")


def plain_vs_features(B=1000):
    sc, plants = perturbed_case3(B)
    pb = packed_batch(sc, plants, dt=0.01, t_final=60.0)
    run_engine(pb, "soa")
    t_plain = median_time(lambda: run_engine(pb, "soa"), 3)
    Xp = run_engine(pb, "soa")[0]
    plain = _kernel_soa.SOA[_kernel.E6]
    _kernel_soa.SOA[_kernel.E6] = _kernel_soa.SOA_FEAT[_kernel.E6]
    try:
        run_engine(pb, "soa")
        t_feat = median_time(lambda: run_engine(pb, "soa"), 3)
        Xf = run_engine(pb, "soa")[0]
    finally:
        _kernel_soa.SOA[_kernel.E6] = plain
    print(f"case3 x {B} on the vectorized kernel: plain entry {t_plain:.3f} s, features entry (all off) "
          f"{t_feat:.3f} s, ratio {t_plain / t_feat:.3f}, identical {bool(np.array_equal(Xp, Xf))}")


if __name__ == "__main__":
    allocation_time(bluerov2())
    plain_vs_features()
