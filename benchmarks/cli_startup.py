"""Start-up of ``quasivel --help`` against a minimal click program in the same environment.

Prints the median wall time and peak RSS of each over several runs and their ratios
(issue 9 point 7: ``quasivel --help`` within 3 times the minimal program). Each command
runs in a new process started from this small script, which imports nothing heavy: the
peak RSS a child reports (``wait4``) cannot be lower than its parent's at ``fork``.

Run with ``.venv/bin/python benchmarks/cli_startup.py [--runs N] [--json FILE]``;
``benchmarks/run.py`` runs it as benchmark 7. Nothing here is asserted by the tests.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

MINIMAL = '''import click


@click.group()
def main():
    """A minimal click program."""


@main.command()
def hello():
    """Say hello."""
    click.echo("hello")


main()
'''


def measure(cmd: list[str], runs: int) -> tuple[float, float]:
    """Median wall time (s) and median peak RSS (MB) of ``cmd`` over ``runs`` new processes.

    Parameters
    ----------
    cmd : list of str
        The command line.
    runs : int
        How many times to run it.
    """
    times, rss = [], []
    for _ in range(runs):
        t0 = time.perf_counter()
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        _, status, usage = os.wait4(proc.pid, 0)
        times.append(time.perf_counter() - t0)
        proc.returncode = os.waitstatus_to_exitcode(status)
        if proc.returncode != 0:
            raise SystemExit(f"cli_startup: {' '.join(cmd)} exited with {proc.returncode}")
        rss.append(usage.ru_maxrss / 1024)  # kB on Linux
    return statistics.median(times), statistics.median(rss)


def main() -> dict:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=7, help="runs of each command (median)")
    ap.add_argument("--json", type=Path, help="also write the figures to this JSON file")
    args = ap.parse_args()
    script = Path(sys.executable).with_name("quasivel")
    quasivel = [str(script)] if script.exists() else [sys.executable, "-m", "quasivel"]
    with tempfile.TemporaryDirectory() as tmp:
        minimal = Path(tmp, "minimal_click.py")
        minimal.write_text(MINIMAL)
        for cmd in (quasivel, [sys.executable, str(minimal)]):  # warm the OS file cache and .pyc files
            measure(cmd + ["--help"], 1)
        q_t, q_m = measure(quasivel + ["--help"], args.runs)
        c_t, c_m = measure([sys.executable, str(minimal), "--help"], args.runs)
    figures = dict(quasivel_s=q_t, quasivel_mb=q_m, click_s=c_t, click_mb=c_m,
                   time_ratio=q_t / c_t, rss_ratio=q_m / c_m, runs=args.runs)
    print(f"quasivel --help      : {q_t * 1e3:7.0f} ms, peak RSS {q_m:6.1f} MB (median of {args.runs})")
    print(f"minimal click --help : {c_t * 1e3:7.0f} ms, peak RSS {c_m:6.1f} MB (baseline)")
    print(f"ratio                : {q_t / c_t:7.2f} x time, {q_m / c_m:.2f} x memory (target <= 3)")
    if args.json:
        args.json.write_text(json.dumps(figures, indent=2))
    return figures


if __name__ == "__main__":
    main()
