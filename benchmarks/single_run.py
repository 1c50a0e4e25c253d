"""Warm single-run time of one scenario: N runs in one process after a first (compiling) one.

Prints the minimum, 10th percentile and median of ``qv.load_scenario(SCENARIO).simulate()``; run
it in several processes, alternated with another commit's (``PYTHONPATH=<worktree>/src``), to
compare two versions of the engine on a noisy machine.

Run: ``.venv/bin/python benchmarks/single_run.py [bluerov2_current] [--runs 40]``.
"""

from __future__ import annotations

import argparse
import time

import quasivel as qv


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario", nargs="?", default="bluerov2_current")
    ap.add_argument("--runs", type=int, default=40)
    args = ap.parse_args()
    sc = qv.load_scenario(args.scenario)
    sc.simulate()
    ts = []
    for _ in range(args.runs):
        t = time.perf_counter()
        sc.simulate()
        ts.append(time.perf_counter() - t)
    ts.sort()
    print(f"{args.scenario} ({qv.__file__}): min {1e3 * ts[0]:.2f} ms, p10 {1e3 * ts[len(ts) // 10]:.2f} ms, "
          f"median {1e3 * ts[len(ts) // 2]:.2f} ms over {args.runs} runs")


if __name__ == "__main__":
    main()
