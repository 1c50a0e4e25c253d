"""``quasivel fmu SCENARIO --part plant|controller|closed-loop --out FILE.fmu``: an FMI 2.0 co-simulation unit.

Registered lazily on the main group in :mod:`quasivel.cli`, whose group turns a
:class:`~quasivel.errors.QuasivelError` into one line on stderr and exit code 2. ``--part`` is
checked here rather than by ``click.Choice`` so that a wrong value is that one line too.
"""

from __future__ import annotations

from pathlib import Path

import click

__all__ = ["fmu"]

_KINDS = ("gvc", "slotine_li", "pid", "computed_torque", "smc")


@click.command()
@click.argument("scenario")
@click.option("--part", required=True, metavar="[plant|controller|closed-loop]",
              help="The unit: the vehicle (input tau, outputs eta and nu), the control law (inputs eta, nu, "
                   "nu_d, nu_d_dot, output tau; with a pose reference inputs eta, nu and its guidance inside) "
                   "or the closed loop with its reference (outputs eta, nu, nu_d, tau).")
@click.option("--out", "out", type=click.Path(path_type=Path), required=True,
              help="The .fmu file to write (its folder is created).")
@click.option("--controller", type=click.Choice(_KINDS), default=None,
              help="Use this controller (its [controllers.NAME] gains, else gains matched to the scenario's "
                   "GVC law) instead of the scenario's own.")
def fmu(scenario, part, out, controller):
    """Build SCENARIO's plant, controller or closed loop as an FMI 2.0 co-simulation FMU (linux64).

    Generated C (the plant's RK4 at the scenario's dt, the law of `quasivel codegen`, the
    reference nu_d(t), or a pose reference's guidance), compiled here with gcc into the --out file, no Python inside. The plant steps by
    whole multiples of dt, the controller by exactly its control period, the closed loop by
    whole multiples of the control period. See docs/fmu.md.
    """
    from ..errors import ConfigError
    from ..sim.scenarios import load_scenario
    from .fmu import PARTS, build_fmu

    if part not in PARTS:
        raise ConfigError(f"unknown part {part!r}: choose plant, controller or closed-loop", source="--part")
    if Path(out).suffix != ".fmu":
        raise ConfigError(f"the output must be a file ending in .fmu, got {str(out)!r}", source="--out")
    sc = load_scenario(scenario)
    built = build_fmu(sc, part, out, controller)
    inputs = ", ".join(sorted({v.block for v in built.variables if v.causality == "input"})) or "none"
    outputs = ", ".join(dict.fromkeys(v.block for v in built.variables if v.causality == "output"))
    rule = {"plant": "a whole multiple of dt", "controller": "the control period",
            "closed-loop": "a whole multiple of the control period"}[part]
    click.echo(f"{sc.name}: wrote {built.path} ({part}, {built.n} DOF, model {built.model_identifier}; inputs "
               f"{inputs}; outputs {outputs}; communication step {rule}, {built.step:g} s)")
