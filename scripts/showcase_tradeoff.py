"""The k_D trade-off of bluerov2_current: RMS error and torque chattering against the angular k_D.

    .venv/bin/python scripts/showcase_tradeoff.py [--out docs/figures/bluerov2_kD_tradeoff.png]

At the scenario's own DVL-like noise (its ``[sensors]`` and seed), the GVC law (13) runs with the
angular k_D (roll, pitch, yaw) scaled by a factor grid, twice: around the shipped (tuned) gains of
``bluerov2_current`` and around the gains it shipped before (sized by bandwidth, ``PREVIOUS``), the
other gains of each set held. Per run: the RMS velocity error over the last 10 s and the chattering
measure ``tau_variation`` (total variation of the applied tau per second), per angular axis. The
x axis is the angular k_D as a multiple of the shipped one, so both sets share it (the previous
k_D sits at about 0.4). A run that diverges, or rolls or pitches past ``TILT_LIMIT``, is marked
at the top of the panel. Prints the table and writes the figure (docs/tuning.md, "The showcase").
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import numpy as np

import quasivel as qv
from quasivel.sim.metrics import LAST_WINDOW, tau_variation

SCENARIO = "bluerov2_current"
#: The gains bluerov2_current shipped before the tune of 2026-12-24 (bandwidth-sized, its old comment).
PREVIOUS = dict(k_D=[20, 20, 30, 2.7, 2.1, 3.5], k_I=[20, 20, 30, 1.8, 3.3, 2.5], Lambda=[1.0, 1.0, 1.0, 2.0, 2.0, 2.0])
#: Factors on the shipped angular k_D.
FACTORS = np.exp2(np.arange(-10, 8) / 3.0)  # 0.099 .. 5.04, with 1 exactly
#: Roll or pitch beyond this (rad) counts as rolled over.
TILT_LIMIT = 0.5
ANGULAR = (3, 4, 5)
LABELS = ("p", "q", "r")


def run(sc, gains: dict, factor: float, k_D_shipped: np.ndarray) -> dict:
    """One run: the angular k_D = ``factor`` x the shipped one, the rest of ``gains`` kept."""
    k_D = np.array(gains["k_D"], dtype=float)
    k_D[list(ANGULAR)] = factor * k_D_shipped[list(ANGULAR)]
    ctrl = dataclasses.replace(sc.controller, k_D=k_D, k_I=np.asarray(gains["k_I"], float),
                               Lambda=np.asarray(gains["Lambda"], float))
    try:
        r = qv.simulate_closed_loop(sc.plant, ctrl, sc.reference, **sc.options)
    except qv.SimulationError:
        return {"factor": factor, "ok": False, "why": "diverged"}
    if not np.all(np.isfinite(r.nu)) or np.abs(r.eta[:, 3:5]).max() > TILT_LIMIT:
        return {"factor": factor, "ok": False, "why": f"tilt > {TILT_LIMIT} rad"}
    last = r.t >= r.t[-1] - LAST_WINDOW
    e = (r.nu_d - r.nu)[last]
    return {"factor": factor, "ok": True, "rms": np.sqrt(np.mean(e ** 2, axis=0)), "tv": tau_variation(r)}


def sweep() -> tuple[dict, dict]:
    """Both sweeps: {"shipped": [rows], "previous": [rows]} and the reference points."""
    sc = qv.load_scenario(SCENARIO)
    shipped = {k: np.asarray(getattr(sc.controller, k), float) for k in ("k_D", "k_I", "Lambda")}
    k_D0 = shipped["k_D"]
    prev_factor = float(np.mean(np.asarray(PREVIOUS["k_D"], float)[list(ANGULAR)] / k_D0[list(ANGULAR)]))
    out = {"shipped": [run(sc, shipped, f, k_D0) for f in FACTORS],
           "previous": [run(sc, PREVIOUS, f, k_D0) for f in np.sort(np.append(FACTORS, prev_factor))]}
    M = np.diag(sc.plant.M)[4]
    h = sc.control_period
    marks = {"shipped": 1.0, "previous": prev_factor,
             # (M Lambda + k_D) h / M = 2 on pitch, the sampled loop's limit, for the shipped Lambda
             "limit": (2.0 * M / h - M * shipped["Lambda"][4]) / k_D0[4],
             "paper": 10.0 / k_D0[4], "k_D_q": float(k_D0[4])}
    # the previous gains themselves, exactly (their k_D is not a uniform multiple of the shipped one)
    ctrl = dataclasses.replace(sc.controller, **{k: np.asarray(v, float) for k, v in PREVIOUS.items()})
    r = qv.simulate_closed_loop(sc.plant, ctrl, sc.reference, **sc.options)
    e = (r.nu_d - r.nu)[r.t >= r.t[-1] - LAST_WINDOW]
    marks["previous_exact"] = {"rms": np.sqrt(np.mean(e ** 2, axis=0)), "tv": tau_variation(r)}
    return out, marks


def plot(out: dict, marks: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from quasivel.io.style import PALETTE

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), constrained_layout=True)
    for set_name, style in (("shipped", "-"), ("previous", "--")):
        rows = out[set_name]
        ok = [row for row in rows if row["ok"]]
        f = np.array([row["factor"] for row in ok])
        for j, (i, lab) in enumerate(zip(ANGULAR, LABELS)):
            colour = PALETTE[3 + j]
            for ax, key in zip(axes, ("rms", "tv")):
                y = np.array([row[key][i] for row in ok])
                ax.plot(f, y, style, color=colour, label=f"{lab}, {set_name} k_I, Lambda")
        for ax in axes:
            bad = [row["factor"] for row in rows if not row["ok"]]
            if bad:
                ax.plot(bad, [0.97] * len(bad), "x", color="k" if set_name == "shipped" else "0.5",
                        transform=ax.get_xaxis_transform(), clip_on=False,
                        label=f"{set_name}: diverged or rolled over")
    for ax, key in zip(axes, ("rms", "tv")):
        for j, i in enumerate(ANGULAR):
            row = next(r for r in out["shipped"] if r["ok"] and r["factor"] == 1.0)
            ax.plot(1.0, row[key][i], "*", ms=13, color=PALETTE[3 + j], mec="k")
            ax.plot(marks["previous"], marks["previous_exact"][key][i], "o", ms=8, color=PALETTE[3 + j], mec="k")
        ax.axvline(marks["limit"], color="0.4", lw=0.8, ls=":")
        ax.axvline(marks["paper"], color="0.4", lw=0.8, ls="-.")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(f"angular k_D / shipped angular k_D (shipped k_D,q = {marks['k_D_q']:.3g} N m s/rad)")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("RMS velocity error, last 10 s (rad/s)")
    axes[1].set_ylabel("tau_variation (N m/s)")
    axes[0].set_title("error: star = shipped (tuned), circle = previous gains")
    axes[1].set_title("chattering of the applied moment")
    axes[1].text(marks["limit"], 0.02, " pitch (M Lambda + k_D) h / M = 2", rotation=90, fontsize=7,
                 transform=axes[1].get_xaxis_transform(), va="bottom")
    axes[1].text(marks["paper"], 0.02, " k_D,q = 10 (the paper's)", rotation=90, fontsize=7,
                 transform=axes[1].get_xaxis_transform(), va="bottom")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=4, fontsize=8, frameon=False)
    fig.suptitle(f"{SCENARIO}: GVC at the DVL-like noise, angular k_D swept")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=Path("docs/figures/bluerov2_kD_tradeoff.png"))
    args = parser.parse_args()
    out, marks = sweep()
    print(f"{SCENARIO}: angular k_D = factor x shipped {marks['k_D_q']:.4g} (pitch); "
          f"previous gains at factor {marks['previous']:.3f}, pitch sampled-loop limit at {marks['limit']:.3f}, "
          f"paper's k_D = 10 at {marks['paper']:.3f}")
    print(f"{'set':9s} {'factor':>7s}  RMS10 p, q, r (rad/s)         tau_variation p, q, r (N m/s)")
    for set_name, rows in out.items():
        for row in rows:
            if row["ok"]:
                rms = ", ".join(f"{row['rms'][i]:.4f}" for i in ANGULAR)
                tv = ", ".join(f"{row['tv'][i]:.3f}" for i in ANGULAR)
                print(f"{set_name:9s} {row['factor']:7.3f}  {rms:28s}  {tv}")
            else:
                print(f"{set_name:9s} {row['factor']:7.3f}  {row['why']}")
    p = marks["previous_exact"]
    print("previous gains exactly: RMS10 " + ", ".join(f"{p['rms'][i]:.4f}" for i in ANGULAR)
          + "; tau_variation " + ", ".join(f"{p['tv'][i]:.3f}" for i in ANGULAR))
    plot(out, marks, args.out)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
