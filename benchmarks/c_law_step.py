"""The cost of one ``qv_law_step`` of the C law that ``quasivel codegen`` writes (benchmark 8 of run.py).

The law of case3 (6 DOF, GVC (13)) is generated, compiled with ``gcc -std=c99 -O2`` together
with a tiny driver (``DRIVER``) that calls ``qv_law_step`` N times on changing inputs and
prints the nanoseconds per step, and run a few times; the median is the figure. Run alone:
``python benchmarks/c_law_step.py [N]``.
"""

from __future__ import annotations

import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

#: Calls qv_law_step N times (argv[1]) with the attitude and velocity changing every step, so that
#: nothing is hoisted out of the loop; prints ns per step and a checksum that keeps tau live.
DRIVER = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "qv_law.h"

int main(int argc, char **argv)
{
    long n_steps = argc > 1 ? atol(argv[1]) : 1000000L, k;
    double buf[QV_LAW_DOUBLES];  /* static storage: no allocation */
    qv_law *s = (qv_law *)buf;
    double eta[QV_N], nu[QV_N], nu_d[QV_N], nu_d_dot[QV_N], tau[QV_N], check = 0.0;
    struct timespec t0, t1;
    int i;
    for (i = 0; i < QV_N; ++i) {
        eta[i] = 0.1 * (i + 1);
        nu[i] = 0.2 + 0.01 * i;
        nu_d[i] = 0.25;
        nu_d_dot[i] = 0.01;
    }
    qv_law_init(s);
    clock_gettime(CLOCK_MONOTONIC, &t0);
    for (k = 0; k < n_steps; ++k) {
        eta[QV_N - 3] += 1e-9;
        nu[k % QV_N] += 1e-9;
        if (qv_law_step(s, eta, nu, nu_d, nu_d_dot, tau) != QV_OK)
            return 1;
        check += tau[k % QV_N];
    }
    clock_gettime(CLOCK_MONOTONIC, &t1);
    printf("%.3f %.17g\n", ((t1.tv_sec - t0.tv_sec) * 1e9 + (t1.tv_nsec - t0.tv_nsec)) / (double)n_steps, check);
    return 0;
}
"""


def c_step_ns(n_steps: int = 2_000_000, repeats: int = 5, scenario: str = "case3") -> dict:
    """Median ns per ``qv_law_step`` of ``scenario``'s generated law over ``repeats`` runs of ``n_steps``.

    Returns a dict with ``ns_per_step``, every run's figure and the compiler's version line.
    """
    import quasivel as qv
    from quasivel.codegen import write_c_law

    gcc = shutil.which("gcc")
    if gcc is None:
        raise SystemExit("benchmark 8 needs gcc on PATH")
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        write_c_law(qv.load_scenario(scenario), d)
        (d / "driver.c").write_text(DRIVER)
        exe = d / "driver"
        subprocess.run([gcc, "-std=c99", "-Wall", "-Wextra", "-Werror", "-O2", "-I", str(d), str(d / "qv_law.c"),
                        str(d / "driver.c"), "-o", str(exe), "-lm"], check=True)
        runs = [float(subprocess.run([str(exe), str(n_steps)], check=True, capture_output=True, text=True)
                      .stdout.split()[0]) for _ in range(repeats)]
    version = subprocess.run([gcc, "--version"], capture_output=True, text=True).stdout.splitlines()[0]
    return {"ns_per_step": statistics.median(runs), "runs_ns": runs, "compiler": version}


if __name__ == "__main__":
    print(c_step_ns(int(sys.argv[1]) if len(sys.argv) > 1 else 2_000_000))
