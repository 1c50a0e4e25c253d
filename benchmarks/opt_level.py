"""A first compile, and the warm run after it, at numba's LLVM -O3 (its default, quasivel's) against -O2, in one run.

-O2 was tried for the vectorized batch's compile time and dropped: ``benchmarks/README.md``, "The
single run in C", has the figures.

Each pair runs, for each level, one new process with an empty compiled-kernel cache
(``XDG_CACHE_HOME`` a new directory, ``NUMBA_OPT`` the level) that times the first call (compile
and run) of the command, then a second process on that cache that times the warm call. The command
is ``simulate_batch`` of 1,000 perturbed case3 plants (the issue's batch row), or with
``--single SCENARIO`` the numba single run of that scenario (``QUASIVEL_RUN_ENGINE=numba``). The
pairs alternate the order of the levels so that a machine that slows down or speeds up weighs on
both alike; the baseline is -O3. It prints each process's figures, then the means and the ratios.

Run: ``.venv/bin/python benchmarks/opt_level.py --pairs 2 [--single case3]``
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile

_CHILD = r"""
import json, resource, sys, time
import numpy as np
import quasivel as qv
single = sys.argv[1]
t = time.perf_counter()
if single:
    qv.load_scenario(single).simulate()
else:
    sc = qv.load_scenario("case3")
    rng = np.random.default_rng(1)
    plants = [sc.plant.scaled(added_mass=rng.uniform(0.8, 1.2), linear_damping=rng.uniform(0.8, 1.2))
              for _ in range(1000)]
    t = time.perf_counter()
    qv.simulate_batch(sc, plants)
print(json.dumps({"wall": time.perf_counter() - t, "mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def _call(level: str, single: str, cache: str) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env.update(XDG_CACHE_HOME=cache, QUASIVEL_COMPILE_NOTICE="0", NUMBA_OPT=level)
    if single:
        env["QUASIVEL_RUN_ENGINE"] = "numba"
    out = subprocess.run([sys.executable, "-c", _CHILD, single], env=env, capture_output=True, text=True,
                         check=True, timeout=1800).stdout
    return json.loads(out.strip().splitlines()[-1])


def one(level: str, single: str) -> dict:
    with tempfile.TemporaryDirectory(prefix="qv-opt-") as cache:
        cold = _call(level, single, cache)
        warm = _call(level, single, cache)
    return {"cold": cold["wall"], "warm": warm["wall"], "mb": cold["mb"]}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pairs", type=int, default=2)
    ap.add_argument("--single", default="", metavar="SCENARIO")
    args = ap.parse_args()
    what = f"numba single run of {args.single}" if args.single else "simulate_batch of 1,000 case3 plants"
    print(f"{what}: first call (cold cache) and warm call, NUMBA_OPT 3 (numba's default, the baseline) / 2")
    rows = {"3": [], "2": []}
    for i in range(args.pairs):
        for level in (("3", "2") if i % 2 == 0 else ("2", "3")):
            r = one(level, args.single)
            rows[level].append(r)
            print(f"  pair {i + 1} -O{level}: cold {r['cold']:6.2f} s, warm {r['warm']:6.2f} s, {r['mb']:5.0f} MB",
                  flush=True)
    for key in ("cold", "warm"):
        m = {k: statistics.mean(x[key] for x in v) for k, v in rows.items()}
        print(f"  mean {key}: -O3 {m['3']:.2f} s, -O2 {m['2']:.2f} s; -O2/-O3 {m['2'] / m['3']:.3f}")


if __name__ == "__main__":
    main()
