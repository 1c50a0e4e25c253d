"""Where a first call's compile goes: numba's compile events per function and LLVM's time per library.

Runs one first ``qv.load_scenario(SCENARIO).simulate()`` (or, with ``--allocation``, one call of
the engine's ``allocate_into`` for that scenario's thrusters) in this process and prints the
largest self times of numba's compile events (``numba.core.event``) and of LLVM's module
optimization and code generation per library (``CPUCodeLibrary._optimize_final_module``,
``_finalize_final_module``, ``_optimize_functions``). Give it an empty cache, or it times loads:

``XDG_CACHE_HOME=$(mktemp -d) .venv/bin/python benchmarks/compile_profile.py bluerov2_current [--allocation |
--batch 1000] [--inline-threshold 225]`` (the threshold is set before the engine sets its own: LLVM keeps the first).
"""

from __future__ import annotations

import argparse
import collections
import time


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario", nargs="?", default="bluerov2_current")
    ap.add_argument("--allocation", action="store_true", help="compile the engine's allocate_into alone")
    ap.add_argument("--batch", type=int, default=0, metavar="N",
                    help="a first qv.simulate_batch of N copies of the plant (the default engine) instead")
    ap.add_argument("--inline-threshold", type=int, default=None)
    ap.add_argument("--top", type=int, default=15)
    args = ap.parse_args()
    if args.inline_threshold is not None:
        import llvmlite.binding as llvm

        llvm.set_option("compile_profile", f"-inline-threshold={args.inline_threshold}")
    from numba.core import codegen, event

    llvm_t = collections.Counter()
    for name in ("_optimize_functions", "_optimize_final_module", "_finalize_final_module"):
        orig = getattr(codegen.CPUCodeLibrary, name)

        def timed(self, *a, _orig=orig, _name=name, **k):
            t = time.perf_counter()
            try:
                return _orig(self, *a, **k)
            finally:
                llvm_t[(_name, self.name.split(".")[-1][:40])] += time.perf_counter() - t

        setattr(codegen.CPUCodeLibrary, name, timed)
    stack, self_t = [], collections.Counter()

    class Listener(event.Listener):
        def on_start(self, e):
            d = e.data.get("dispatcher")
            stack.append([d.py_func.__qualname__ if d is not None else "?", time.perf_counter(), 0.0])

        def on_end(self, e):
            name, t0, child = stack.pop()
            dt = time.perf_counter() - t0
            self_t[name] += dt - child
            if stack:
                stack[-1][2] += dt

    event.register("numba:compile", Listener())
    import numpy as np

    import quasivel as qv

    sc = qv.load_scenario(args.scenario)
    t = time.perf_counter()
    if args.allocation:
        from quasivel.engine import structures
        from quasivel.engine._kernel_blocks import allocate_into

        act = structures.act_structure(sc.plant, sc.options["actuators"], sc.options["dt"])
        allocate_into(act, np.zeros(act.T.shape[0]), np.zeros(act.T.shape[1]))
        what = "allocate_into"
    elif args.batch:
        qv.simulate_batch(sc, [sc.plant] * args.batch)
        what = f"simulate_batch of {args.batch}"
    else:
        try:
            sc.simulate()
        except qv.SimulationError:
            pass
        what = "simulate()"
    total = time.perf_counter() - t
    print(f"{args.scenario}: first {what} {total:.1f} s; numba compile events {sum(self_t.values()):.1f} s "
          f"over {len(self_t)} functions; LLVM {sum(llvm_t.values()):.1f} s")
    print("self time per function:")
    for k, v in self_t.most_common(args.top):
        print(f"  {v:7.2f} s  {k}")
    print("LLVM per library:")
    per_lib = collections.Counter()
    for (_, lib), v in llvm_t.items():
        per_lib[lib] += v
    for k, v in per_lib.most_common(args.top):
        print(f"  {v:7.2f} s  {k}")


if __name__ == "__main__":
    main()
