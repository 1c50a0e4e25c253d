"""The C single run (quasivel.engine.run_c) built with other compiler options, against its own (-O2), in one run.

For each set of options, in alternated rounds, a new process with an empty cache directory builds
the C run with those options (the build's wall time) and times warm runs of case3, bluerov2_current
and hovercraft (best of 9 each), and prints the last state's surge velocity of hovercraft so that
results that differ show. The baseline is the first set, the shipped ``run_c.CFLAGS``.

Run: ``.venv/bin/python benchmarks/c_run_flags.py [--rounds 2] ["-std=c99 -O3 -march=native ..."]``
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile

_CHILD = r"""
import json, os, sys, time
import numpy as np
os.environ["QUASIVEL_RUN_ENGINE"] = "c"
import quasivel as qv
from quasivel.engine import run_c
run_c.CFLAGS = tuple(sys.argv[1].split())
t = time.perf_counter()
run_c.library()
build = time.perf_counter() - t
out = {"build": build}
for name in ("case3", "bluerov2_current", "hovercraft"):
    sc = qv.load_scenario(name)
    sc.simulate(t_final=0.1)
    ts = []
    for _ in range(9):
        t = time.perf_counter()
        r = sc.simulate()
        ts.append(time.perf_counter() - t)
    out[name] = min(ts) * 1e3
out["u_end"] = float(r.nu[-1, 0])
print(json.dumps(out))
"""


def one(flags: str) -> dict:
    with tempfile.TemporaryDirectory(prefix="qv-cflags-") as cache:
        env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
        env.update(XDG_CACHE_HOME=cache, QUASIVEL_COMPILE_NOTICE="0")
        out = subprocess.run([sys.executable, "-c", _CHILD, flags], env=env, capture_output=True, text=True,
                             check=True, timeout=1800).stdout
    return json.loads(out.strip().splitlines()[-1])


def main():
    from quasivel.engine import run_c

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("flags", nargs="*", default=["-std=c99 -O3 -march=native -ffp-contract=off -fPIC -shared"])
    ap.add_argument("--rounds", type=int, default=2)
    args = ap.parse_args()
    sets = [" ".join(run_c.CFLAGS), *args.flags]
    for i in range(args.rounds):
        for flags in (sets if i % 2 == 0 else sets[::-1]):
            r = one(flags)
            print(f"  round {i + 1} [{flags}]: build {r['build']:.2f} s; case3 {r['case3']:.1f} ms, bluerov2_current "
                  f"{r['bluerov2_current']:.1f} ms, hovercraft {r['hovercraft']:.1f} ms; u(60 s) {r['u_end']!r}",
                  flush=True)


if __name__ == "__main__":
    main()
