"""``quasivel ros2 controller|simulator SCENARIO [--ros-args ...]`` (docs/ros2.md).

Everything from ``--ros-args`` on goes to ROS unchanged (``-p name:=value``, ``-r from:=to``,
``-r __ns:=/robot``), as ``ros2 run`` passes it.
"""

from __future__ import annotations

import os

import click

_ROS = {"context_settings": {"ignore_unknown_options": True, "allow_extra_args": True}}
_positive = click.FloatRange(min=0.0, min_open=True)


def _split(ros_args: tuple[str, ...]) -> list[str]:
    """The arguments for rclpy.init: ``--ros-args`` first (added when the user gave only ``-p``/``-r``)."""
    args = list(ros_args)
    if args and args[0] != "--ros-args":
        raise click.UsageError(f"unexpected argument {args[0]!r}: ROS arguments come after --ros-args")
    return args


def _localhost_default():
    """Keep DDS discovery on this machine unless the user chose a range (REP 2009's variable)."""
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")


@click.group()
def ros2():
    """ROS 2 nodes: the scenario's controller and its simulated plant (needs quasivel[ros2])."""


@ros2.command(**_ROS)
@click.argument("scenario")
@click.option("--controller", "controller", default=None, metavar="NAME",
              help="Run this controller of the scenario (gvc, slotine_li, pid, computed_torque, smc); "
                   "default the scenario's own.")
@click.argument("ros_args", nargs=-1, type=click.UNPROCESSED)
def controller(scenario, controller, ros_args):
    """Node quasivel_controller: SCENARIO's law from odometry to wrench (and thrusters)."""
    from ..sim.scenarios import load_scenario
    from .messages import require_rclpy

    require_rclpy()
    _localhost_default()
    from .controller import spin_controller

    args = _split(ros_args)
    raise SystemExit(spin_controller(load_scenario(scenario), controller, args))


@ros2.command(**_ROS)
@click.argument("scenario")
@click.option("--lockstep", is_flag=True,
              help="Tick by tick: odometry of t_k, wait for the command stamped t_k, advance one period.")
@click.option("--real-time-factor", type=_positive, default=1.0, show_default=True, metavar="X",
              help="Without --lockstep: simulated seconds per wall-clock second.")
@click.option("--timeout", type=_positive, default=10.0, show_default=True, metavar="S",
              help="Lockstep: wall-clock seconds to wait for the controller (at start and for each command).")
@click.option("--t-final", type=_positive, default=None, metavar="S",
              help="Stop after this much simulated time; default run until stopped.")
@click.option("--out", type=click.Path(dir_okay=False), default=None, metavar="CSV",
              help="Write the true state at every tick to this CSV file (t, eta, nu).")
@click.argument("ros_args", nargs=-1, type=click.UNPROCESSED)
def simulator(scenario, lockstep, real_time_factor, timeout, t_final, out, ros_args):
    """Node quasivel_simulator: SCENARIO's plant from wrench (or thrusters) to odometry and /clock."""
    from ..sim.scenarios import load_scenario
    from .messages import require_rclpy

    require_rclpy()
    _localhost_default()
    from .simulator import spin_simulator

    args = _split(ros_args)
    raise SystemExit(spin_simulator(load_scenario(scenario), lockstep=lockstep, real_time_factor=real_time_factor,
                                    timeout=timeout, t_final=t_final, out=out, ros_args=args))


def parameter_reference() -> str:
    """The Markdown tables of both nodes' parameters, from the ones they declare (docs/ros2.md holds this text)."""
    from . import controller as c, simulator as s

    lines = []
    for node, table in (("quasivel_controller", c.PARAMETERS), ("quasivel_simulator", s.PARAMETERS)):
        lines += [f"### `{node}` parameters", "", "| parameter | default | meaning |", "|---|---|---|"]
        for name, (default, text) in table.items():
            lines.append(f"| `{name}` | `{default!r}` | {text} |")
        if node == "quasivel_controller":
            for field, text in c.GAIN_DOCS.items():
                lines.append(f"| `{field}` | the scenario's | {text} |")
        lines.append("")
    return "\n".join(lines)


@ros2.command("parameters")
def parameters():
    """Print the nodes' ROS parameters as Markdown (the reference in docs/ros2.md)."""
    click.echo(parameter_reference())


@click.command()
@click.argument("bag", type=click.Path(path_type=str))
@click.option("--scenario", "scenario", required=True, help="The scenario whose law is replayed (name or TOML file).")
@click.option("--out", type=click.Path(file_okay=False), required=True, help="Output directory (created).")
@click.option("--odometry", "odometry", default="/odometry", show_default=True, help="The odometry topic.")
@click.option("--cmd-vel", "cmd_vel", default="/cmd_vel", show_default=True,
              help="The desired-velocity topic; 'none' replays against the scenario's reference.")
@click.option("--convention", type=click.Choice(["enu_flu", "ned_frd"]), default="enu_flu", show_default=True,
              help="The frames of the bag's messages.")
@click.option("--controller", "controller", default=None, metavar="NAME", help="Another controller of the scenario.")
@click.option("--no-plots", is_flag=True, help="Skip the figures and report.html.")
def replay(bag, scenario, out, odometry, cmd_vel, convention, controller, no_plots):
    """Replay a rosbag2 recorded on a vehicle against SCENARIO's law: metrics, figures, report.html.

    Reads BAG's odometry and cmd_vel, evaluates the law at each odometry sample (its integrator run
    along the log), and writes OUT/trajectory.csv, OUT/summary.json (the recorded run's tracking
    metrics), the figures and OUT/report.html.
    """
    from ..sim.scenarios import load_scenario
    from .replay import replay as run_replay

    sc = load_scenario(scenario)
    result, summary = run_replay(bag, sc, out, odometry=odometry, cmd_vel=None if cmd_vel.lower() == "none" else cmd_vel,
                                 convention=convention, controller=controller, plots=not no_plots,
                                 echo=lambda m: click.echo(m, err=True))
    from ..sim.metrics import worst_rms_text

    click.echo(f"{bag}: {result.t.size} samples over {result.t[-1]:g} s replayed against {sc.name}; "
               f"{worst_rms_text({**summary, 't_final': float(result.t[-1])})}; wrote {out}/")
