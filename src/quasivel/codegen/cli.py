"""``quasivel codegen SCENARIO --out DIR``: the scenario's control law as C (qv_law.h, qv_law.c).

For a pose reference it also writes the guidance (qv_guidance.h, qv_guidance.c:
:mod:`quasivel.codegen.c_guidance`), which turns the pose into the law's nu_d and nu_d_dot.

Registered on the main group in :mod:`quasivel.cli`, whose group turns a
:class:`~quasivel.errors.QuasivelError` into one line on stderr and exit code 2.
"""

from __future__ import annotations

from pathlib import Path

import click

__all__ = ["codegen"]

_KINDS = ("gvc", "slotine_li", "pid", "computed_torque", "smc")


@click.command()
@click.argument("scenario")
@click.option("--out", "out", type=click.Path(file_okay=False, path_type=Path), required=True,
              help="Output directory (created): qv_law.h and qv_law.c are written there (and "
                   "qv_guidance.h, qv_guidance.c for a pose reference).")
@click.option("--controller", type=click.Choice(_KINDS), default=None,
              help="Generate this controller (its [controllers.NAME] gains, else gains matched to the "
                   "scenario's GVC law) instead of the scenario's own.")
def codegen(scenario, out, controller):
    """Write SCENARIO's control law as dependency-free C99: OUT/qv_law.h and OUT/qv_law.c.

    The controller with its model's constants baked in, tau saturated where the scenario
    saturates, the robust term of (37) where it has a beta; one qv_law_step per control
    period (the scenario's control_period, else its dt) computes tau and integrates z.
    With [actuators] allocation = true it also allocates tau to the thrusters (qv_law_thrust).
    With a pose reference it also writes OUT/qv_guidance.h and OUT/qv_guidance.c: the reference
    model and the outer loop, whose qv_guidance_step gives the law its nu_d and nu_d_dot.
    See docs/codegen.md.
    """
    from ..sim.scenarios import load_scenario
    from ..guidance.references import PoseReference
    from .c_guidance import c_guidance
    from .c_law import c_law, control_period

    sc = load_scenario(scenario)
    law = c_law(sc, controller)
    guidance = c_guidance(sc) if isinstance(sc.reference, PoseReference) else None
    out.mkdir(parents=True, exist_ok=True)
    h, c = out / "qv_law.h", out / "qv_law.c"
    h.write_text(law.header)
    c.write_text(law.source)
    alloc = f", {law.allocation} allocation to {law.k} thrusters" if law.k else ""
    click.echo(f"{sc.name}: wrote {h} and {c} ({law.controller} law, {law.n} DOF, "
               f"QV_PERIOD = {control_period(sc):g} s{alloc}); build with: cc -std=c99 -O2 -c {c} (link with -lm)")
    if guidance is not None:
        gh, gc = out / "qv_guidance.h", out / "qv_guidance.c"
        gh.write_text(guidance.header)
        gc.write_text(guidance.source)
        click.echo(f"{sc.name}: wrote {gh} and {gc} ({sc.reference.kind} reference, {guidance.n} DOF, "
                   f"{guidance.hold} RK4 steps of {guidance.dt:g} s per tick); build with: cc -std=c99 -O2 -c {gc}")
