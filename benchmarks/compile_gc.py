"""A first compile with the garbage collector off (quasivel.engine.compiling) against on, in the same run.

Each pair runs two new processes one after the other, each with an empty compiled-kernel cache
(``XDG_CACHE_HOME`` a new directory): one first ``load_scenario(SCENARIO).simulate(t_final=1)`` (or,
with ``--batch N``, one first ``simulate_batch`` of N copies of the plant) with
``compiling.GC_OFF = False`` (the collector's automatic collections, the baseline) and one with the
default (off while quasivel's functions compile, one young collection per compiled function). It
prints each process's wall time of that call, its CPU time and the peak resident memory, then the
means and the ratio off/on. The pairs alternate so that a machine that slows down or speeds up
during the run weighs on both sides alike.

Run: ``.venv/bin/python benchmarks/compile_gc.py case3 bluerov2_current --pairs 5 [--batch 64]``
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
import json, os, resource, sys, time
from quasivel.engine import compiling
compiling.GC_OFF = sys.argv[2] == "off"
import quasivel as qv
sc = qv.load_scenario(sys.argv[1])
batch = int(sys.argv[3])
t, c = time.perf_counter(), time.process_time()
if batch:
    qv.simulate_batch(sc, [sc.plant] * batch, t_final=1.0)
else:
    sc.simulate(t_final=1.0)
print(json.dumps({"wall": time.perf_counter() - t, "cpu": time.process_time() - c,
                  "mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def one(scenario: str, gc: str, batch: int) -> dict:
    with tempfile.TemporaryDirectory(prefix="qv-gc-") as cache:
        env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
        env.update(XDG_CACHE_HOME=cache, QUASIVEL_COMPILE_NOTICE="0")
        out = subprocess.run([sys.executable, "-c", _CHILD, scenario, gc, str(batch)], env=env,
                             capture_output=True, text=True, check=True, timeout=1800).stdout
    return json.loads(out.strip().splitlines()[-1])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenarios", nargs="*", default=["case3"])
    ap.add_argument("--pairs", type=int, default=5)
    ap.add_argument("--batch", type=int, default=0, metavar="N")
    args = ap.parse_args()
    what = f"simulate_batch of {args.batch}" if args.batch else "simulate()"
    for sc in args.scenarios:
        rows = {"on": [], "off": []}
        print(f"{sc}: first {what}, cold cache; GC on (baseline) / off while compiling")
        for i in range(args.pairs):
            for gc in ("on", "off"):
                r = one(sc, gc, args.batch)
                rows[gc].append(r)
                print(f"  pair {i + 1} GC {gc:3s}: {r['wall']:6.2f} s wall, {r['cpu']:6.2f} s CPU, {r['mb']:5.0f} MB",
                      flush=True)
        mb = {k: max(x["mb"] for x in v) for k, v in rows.items()}
        for f in (statistics.mean, statistics.median):
            m = {k: f(x["wall"] for x in v) for k, v in rows.items()}
            print(f"  {f.__name__} wall: on {m['on']:.2f} s, off {m['off']:.2f} s; off/on {m['off'] / m['on']:.3f}")
        print(f"  peak memory: on {mb['on']:.0f} MB, off {mb['off']:.0f} MB")


if __name__ == "__main__":
    main()
