"""``quasivel replay BAG --scenario SCENARIO``: a recorded run, and what the scenario's law would have commanded.

The recorded odometry and desired velocity (:func:`quasivel.ros2.bag.read_bag`) give the
tracking error of the run as it happened; the scenario's law (:class:`.law_loop.LawLoop`) is
evaluated at each odometry sample with its integrator run along the log,
``z_{k+1} = z_k + (t_{k+1} - t_k) gate (nu_d,k - nu_k)``. The desired velocity of sample k is the
last ``cmd_vel`` stamped at or before it (its derivative the difference of the last two, as the
controller node does); a bag without ``cmd_vel`` is replayed against the scenario's reference.
Written as ``quasivel run`` writes: ``trajectory.csv``, ``summary.json`` (its tracking metrics),
the figures and ``report.html``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..sim.result import Result
from .bag import read_bag
from .law_loop import LawLoop
from .messages import plane_of

__all__ = ["replay"]


def _desired(rec, k, t, loop, use_reference):
    if use_reference:
        return loop.desired(t)
    j = int(np.searchsorted(rec.cmd_t, t + 1e-12, side="right")) - 1
    if j < 0:
        return rec.nu_d[0], np.zeros(loop.n)
    if j == 0 or rec.cmd_t[j] <= rec.cmd_t[j - 1]:
        return rec.nu_d[j], np.zeros(loop.n)
    return rec.nu_d[j], (rec.nu_d[j] - rec.nu_d[j - 1]) / (rec.cmd_t[j] - rec.cmd_t[j - 1])


def replay(bag, scenario, out, *, odometry="/odometry", cmd_vel="/cmd_vel", convention="enu_flu",
           controller=None, plots=True, echo=print) -> tuple[Result, dict]:
    """Replay a bag against a scenario's law and write the outputs to ``out``; returns ``(result, summary)``.

    Parameters
    ----------
    bag : str or Path
        The rosbag2 directory.
    scenario : Scenario
        Its law (and vehicle: the number of DOF and the plane) is what is evaluated.
    out : str or Path
        The output directory (created).
    odometry, cmd_vel : str
        Topic names; ``cmd_vel = None`` replays against the scenario's reference.
    convention : {"enu_flu", "ned_frd"}
        The frames of the bag's messages.
    controller : str, optional
        Another controller of the scenario (``"pid"``, ...).
    echo : callable
        Where the warnings about gaps go.
    plots : bool
        Write the figures and ``report.html``.
    """
    from ..io.formats import write_trajectory
    from ..io.plots import save_figures
    from ..sim import metrics

    plane = plane_of(scenario.plant)
    rec = read_bag(bag, odometry=odometry, cmd_vel=cmd_vel, convention=convention, plane=plane)
    if rec.gaps:
        t_gap, dt_gap = max(rec.gaps, key=lambda g: g[1])
        echo(f"quasivel: warning: {bag}: {len(rec.gaps)} gap(s) in {odometry} longer than twice the median "
             f"interval; the longest {dt_gap:.3g} s at t = {t_gap:.6g} s")
    loop = LawLoop(scenario, controller)
    use_reference = cmd_vel is None
    K, n = rec.t.size, loop.n
    tau, tau_cmd, z, nu_d = (np.zeros((K, n)) for _ in range(4))
    L = np.zeros(K)
    for k in range(K):
        t = float(rec.t[k])
        nd, nd_dot = _desired(rec, k, t, loop, use_reference)
        cmd = loop.step(t, rec.eta[k], rec.nu[k], nd, nd_dot, integrate=False)
        tau[k], tau_cmd[k], z[k], nu_d[k], L[k] = cmd.tau, cmd.tau_cmd, cmd.z, nd, cmd.lyapunov
        if k + 1 < K:
            loop.z += (rec.t[k + 1] - t) * loop.law.gate * (nd - rec.nu[k])
    ctrl = loop.law.controller
    result = Result(t=rec.t - rec.t[0], eta=rec.eta, nu=rec.nu, nu_d=nu_d, tau=tau, tau_cmd=tau_cmd, z=z,
                    lyapunov=L, metadata={"scenario": scenario.name, "vehicle": scenario.plant.name,
                                          "controller": ctrl.name, "dt": float(np.median(np.diff(rec.t)))
                                          if K > 1 else None, "replayed_from": str(bag),
                                          "tau_max": None if ctrl.tau_max is None else ctrl.tau_max.tolist(),
                                          "t0_stamp": float(rec.t[0]), "plane": plane})
    summary = {"status": "replayed", "bag": str(bag), "gaps": len(rec.gaps), **metrics.summary(result, ctrl)}
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    write_trajectory(result, out, ("csv",))
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    if plots:
        save_figures(result, out, description=f"replay of {Path(bag).name} against {scenario.name}")
        from ..io.html import write_run_page

        write_run_page(out / "report.html", result, scenario, summary)
    return result, summary
