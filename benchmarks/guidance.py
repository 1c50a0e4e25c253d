"""What the guidance layer costs: the cascade against the same vehicle tracking a velocity (issue 20).

Baseline, measured in the same run: ``bluerov2_current`` (the BlueROV2 Heavy in a 0.3 m/s current,
QP allocation, DVL-like noise, 10 Hz), a velocity reference. Against it, ``bluerov2_station_keeping``:
the same vehicle, current, sensors and controller, with a pose reference (the reference model
tabulated before the run, the outer loop at every tick). Both over 60 s at dt = 10 ms. Printed: the
warm wall time per run (best of ``--repeat``), the ratio, and the first call in this process (which
compiles the reference model's table if the cache is cold). Also the NumPy oracle's time for the
same cascade, and the reference model's table alone, compiled against NumPy.

Run: ``.venv/bin/python benchmarks/guidance.py [--repeat 5]`` on a quiet machine (``make bench`` runs it).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import quasivel as qv


def _best(fn, repeat):
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return min(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    vel = qv.load_scenario("bluerov2_current")
    pose = qv.load_scenario("bluerov2_station_keeping")
    t0 = time.perf_counter()
    pose.simulate(t_final=60.0)
    first = time.perf_counter() - t0
    base = _best(lambda: vel.simulate(t_final=60.0), args.repeat)
    guided = _best(lambda: pose.simulate(t_final=60.0), args.repeat)
    print(f"velocity reference (bluerov2_current, 60 s):       {1e3 * base:8.1f} ms per run (baseline)")
    print(f"pose reference (bluerov2_station_keeping, 60 s):   {1e3 * guided:8.1f} ms per run, "
          f"{guided / base:.2f} x the baseline; first call in this process {1e3 * first:.1f} ms")
    ref = pose.reference
    eta0 = np.array(pose.options["eta0"], dtype=float)
    comp = _best(lambda: ref.tabulate(eta0, 0.01, 6000, 10), args.repeat)
    nump = _best(lambda: ref.tabulate(eta0, 0.01, 6000, 10, compiled=False), 1)
    print(f"reference model table (6000 RK4 steps), compiled:  {1e3 * comp:8.2f} ms; NumPy form {1e3 * nump:.1f} ms "
          f"({nump / comp:.0f} x)")
    from quasivel.sim.numpy_loop import simulate_numpy

    o = {k: v for k, v in pose.options.items() if k != "log_every"}
    o["t_final"] = 10.0
    numpy_s = _best(lambda: simulate_numpy(pose.plant, pose.controller, pose.reference, **o), 1)
    print(f"the NumPy oracle of the cascade, 10 s:             {1e3 * numpy_s:8.1f} ms "
          f"({numpy_s * 6 / guided:.0f} x the compiled run per simulated second)")


if __name__ == "__main__":
    main()
