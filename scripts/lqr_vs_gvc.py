"""Print the numbers of docs/python-control.md: LQR gains on the linearized plant next to the GVC law.

    .venv/bin/python scripts/lqr_vs_gvc.py [SCENARIO] [--t-final T]

Designs :func:`quasivel.interop.lqr.lqi_design` on the scenario's model about hover (Bryson
weights), runs it and the scenario's GVC controller on the same plant and reference with
python-control's ``input_output_response`` and prints a Markdown table of both.
"""

import argparse

import numpy as np

import quasivel as qv
from quasivel.interop.lqr import compare_lqr_gvc, lqi_design


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario", nargs="?", default="case3")
    ap.add_argument("--t-final", type=float, default=None, help="horizon (s); default the scenario's")
    args = ap.parse_args()
    sc = qv.load_scenario(args.scenario)
    gvc = sc.controller
    lqr = lqi_design(gvc.model, tau_max=gvc.tau_max)
    n = gvc.model.dof
    labels = gvc.model.labels
    f = lambda a: " | ".join(f"{x:.4g}" for x in a)  # noqa: E731
    print(f"scenario {sc.name}: plant {sc.plant.name}, reference {sc.reference.name}")
    print("\nGains (diagonals; both laws are full matrices in nu):\n")
    print("| gain | " + " | ".join(labels) + " |")
    print("|---|" + "---|" * n)
    # (27) at hover: tau = ... + (M Lambda + K_D) nu~ + ((D(0) + K_D) Lambda + k_I) z, nu~ = nu_d - nu
    Lam = np.diag(gvc.Lambda)
    m = gvc.model
    print(f"| LQR gain on nu~, K_nu | {f(np.diag(lqr.K[:, :n]))} |")
    print(f"| GVC gain on nu~ at hover, M Lambda + K_D (27) | {f(np.diag(m.M @ Lam + gvc.K_D))} |")
    print(f"| LQR gain on z, -K_z | {f(-np.diag(lqr.K[:, n:]))} |")
    print(f"| GVC gain on z at hover, (D(0) + K_D) Lambda + k_I | "
          f"{f(np.diag((m.damping(np.zeros(n)) + gvc.K_D) @ Lam) + gvc.k_I)} |")
    res = compare_lqr_gvc(sc, lqr, t_final=args.t_final)
    T = res["gvc"]["t"][-1]
    print(f"\nClosed loop over {T:g} s (python-control input_output_response, RK45, rtol 1e-8):\n")
    print("| law | quantity | " + " | ".join(labels) + " |")
    print("|---|---|" + "---|" * n)
    for key in ("gvc", "lqr"):
        row = res[key]
        print(f"| {key.upper()} | RMS error, last 10 s | {f(row['rms_last'])} |")
        print(f"| {key.upper()} | max abs error | {f(row['max_abs_error'])} |")
        print(f"| {key.upper()} | max abs tau (N, N m) | {f(row['max_abs_tau'])} |")


if __name__ == "__main__":
    main()
