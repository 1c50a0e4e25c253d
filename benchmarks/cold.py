"""First-call (cold cache) against warm figures of the commands a new user runs first (issue 17).

Each row runs in new processes: once with an empty compiled-kernel cache (``XDG_CACHE_HOME`` a new
directory, so ``~/.cache/quasivel`` starts empty) and then again with that cache filled, and prints
the wall time and the peak resident memory of the largest process of the command's tree
(``/usr/bin/time``'s maximum resident set, which covers the worker processes it waits for).

Run: ``.venv/bin/python benchmarks/cold.py [--only run_case3,sweep]`` (``make bench`` runs it too).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
QV = str(BIN / "quasivel")
PY = sys.executable

_BATCH = """
import numpy as np, quasivel as qv
sc = qv.load_scenario("case3")
rng = np.random.default_rng(1)
plants = [sc.plant.scaled(added_mass=rng.uniform(0.8, 1.2), linear_damping=rng.uniform(0.8, 1.2))
          for _ in range(1000)]
r = qv.simulate_batch(sc, plants)
print(len(r.status))
"""

#: (name, command, target wall s, target peak MB or None); the commands of the issue's table.
ROWS = [
    ("run_case3", [QV, "run", "case3", "--out", "{tmp}/out-{run}"], 10, None),
    ("run_bluerov2_current", [QV, "run", "bluerov2_current", "--out", "{tmp}/out-{run}"], 15, 600),
    ("compare_bluerov2_current", [QV, "compare", "bluerov2_current", "--out", "{tmp}/out-{run}"], 30, None),
    ("batch_case3_1000", [PY, "-c", _BATCH], 45, None),
    ("sweep_bluerov2_current_200", [QV, "sweep", "bluerov2_current", "--samples", "200", "--seed", "1", "--out",
                                    "{tmp}/s-{run}.sqlite"], 60, 1500),
    ("warmup", [QV, "warmup"], 300, None),
]


def timed(cmd, env):
    """(wall s, peak MB of the largest process, return code) of one command in a new process tree."""
    with tempfile.NamedTemporaryFile("r", suffix=".time") as tf:
        t0 = time.perf_counter()
        proc = subprocess.run(["/usr/bin/time", "-o", tf.name, "-f", "%M", *cmd], env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        wall = time.perf_counter() - t0
        lines = [ln for ln in Path(tf.name).read_text().split() if ln.isdigit()]
    if proc.returncode != 0:
        print(f"  {cmd[1:3]} failed ({proc.returncode}): {proc.stderr.strip()[-400:]}", file=sys.stderr)
    return wall, int(lines[-1]) / 1024.0 if lines else float("nan"), proc.returncode


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", default="", help="comma-separated row names")
    args = ap.parse_args()
    only = set(filter(None, args.only.split(",")))
    print(f"{'row':30s} {'cold s':>8s} {'cold MB':>8s} {'warm s':>8s} {'warm MB':>8s}  target")
    for name, cmd, t_wall, t_mb in ROWS:
        if only and name not in only:
            continue
        with tempfile.TemporaryDirectory(prefix="qv-cold-") as tmp:
            env = dict(os.environ, XDG_CACHE_HOME=str(Path(tmp) / "cache"), MPLBACKEND="Agg")
            env.pop("NUMBA_CACHE_DIR", None)
            cold = timed([a.format(tmp=tmp, run="cold") for a in cmd], env)
            warm = timed([a.format(tmp=tmp, run="warm") for a in cmd], env)  # a new output: not a resume
        tgt = f"<= {t_wall} s" + (f", <= {t_mb} MB" if t_mb else "")
        met = cold[0] <= t_wall and (t_mb is None or cold[1] <= t_mb) and cold[2] == 0
        print(f"{name:30s} {cold[0]:8.1f} {cold[1]:8.0f} {warm[0]:8.1f} {warm[1]:8.0f}  {tgt} "
              f"{'met' if met else 'NOT met'}", flush=True)


if __name__ == "__main__":
    main()
