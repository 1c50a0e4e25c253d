"""The ``quasivel`` command line: run scenarios, reproduce the paper, inspect vehicles.

A user error (bad file, bad gain, diverged run, unwritable output) prints one
line to stderr and exits with a non-zero code; no traceback.
"""

from __future__ import annotations

import sys
from pathlib import Path

import click

from .errors import ArgumentError, QuasivelError, SimulationError

__all__ = ["main"]

EXIT_USER_ERROR = 2
EXIT_DIVERGED = 3


class _Group(click.Group):
    """Turns QuasivelError and OSError into a one-line message and an exit code.

    Commands defined in other modules are registered lazily (:meth:`add_lazy_command`):
    their module is imported only when the command runs or prints its own help, so
    ``quasivel --help`` imports neither NumPy nor Numba nor Matplotlib.
    """

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.lazy_commands: dict[str, tuple[str, str]] = {}

    def add_lazy_command(self, name: str, target: str, short_help: str) -> None:
        """Register command ``name`` as ``"module:attribute"`` (relative to quasivel), imported on use.

        Parameters
        ----------
        name : str
            The command's name on the command line.
        target : str
            ``".module:attribute"`` of the click command.
        short_help : str
            The line ``quasivel --help`` lists (tests/test_cli_startup.py checks it is the command's own).
        """
        self.lazy_commands[name] = (target, short_help)

    def list_commands(self, ctx):
        return sorted(set(super().list_commands(ctx)) | set(self.lazy_commands))

    def get_command(self, ctx, cmd_name):
        if cmd_name not in self.commands and cmd_name in self.lazy_commands:
            import importlib

            module, attr = self.lazy_commands[cmd_name][0].split(":")
            self.add_command(getattr(importlib.import_module(module, __package__), attr), cmd_name)
        return super().get_command(ctx, cmd_name)

    def format_commands(self, ctx, formatter):
        """List the commands; a lazy one not yet imported shows its registered short help."""
        rows = []
        for name in self.list_commands(ctx):
            cmd = self.commands.get(name) or click.Command(name, help=self.lazy_commands[name][1])
            if not cmd.hidden:
                rows.append((name, cmd))
        if rows:
            limit = formatter.width - 6 - max(len(name) for name, _ in rows)
            with formatter.section("Commands"):
                formatter.write_dl([(name, cmd.get_short_help_str(limit)) for name, cmd in rows])

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True, **extra):
        """As click's, but a usage error is one line in quasivel's style: ``quasivel: error: ...``."""
        if not standalone_mode:
            return super().main(args, prog_name, complete_var, standalone_mode, **extra)
        try:
            rv = super().main(args, prog_name, complete_var, False, **extra)
        except click.ClickException as exc:
            ctx = getattr(exc, "ctx", None)
            hint = f" (see '{ctx.command_path} --help')" if ctx is not None else ""
            click.echo(f"quasivel: error: {exc.format_message()}{hint}", err=True)
            sys.exit(exc.exit_code)
        except click.Abort:
            click.echo("quasivel: aborted", err=True)
            sys.exit(1)
        sys.exit(rv if isinstance(rv, int) else 0)

    def invoke(self, ctx):
        import warnings

        default = warnings.showwarning

        def one_line(message, category, *args, **kwargs):  # quasivel's warnings (e.g. DampingWarning): one line
            if issubclass(category, UserWarning):
                click.echo(f"quasivel: warning: {message}", err=True)
            else:
                default(message, category, *args, **kwargs)

        try:
            with warnings.catch_warnings():
                warnings.showwarning = one_line
                return super().invoke(ctx)
        except SimulationError as exc:
            click.echo(f"quasivel: error: {exc}", err=True)
            ctx.exit(EXIT_DIVERGED)
        except QuasivelError as exc:
            click.echo(f"quasivel: error: {exc}", err=True)
            ctx.exit(EXIT_USER_ERROR)
        except OSError as exc:
            where = f" {exc.filename}" if exc.filename else ""
            problem = exc.strerror or exc
            if isinstance(exc, (FileExistsError, NotADirectoryError)) and exc.filename and Path(exc.filename).is_file():
                problem = "is a file, so nothing can be written below it: choose another output path"
            click.echo(f"quasivel: error:{where}: {problem}", err=True)
            ctx.exit(EXIT_USER_ERROR)


_positive = click.FloatRange(min=0.0, min_open=True)

#: The unit of each velocity component's error, by its label.
@click.group(cls=_Group, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="quasivel")
def main():
    """Velocity tracking control of fully actuated vehicles (Herman & Adamski 2017)."""


@main.command()
@click.argument("scenario")
@click.option("--out", "out", type=click.Path(file_okay=False, path_type=Path), required=True,
              help="Output directory (created).")
@click.option("--dt", type=_positive, help="RK4 step (s), overrides the scenario.")
@click.option("--t-final", type=_positive, help="Horizon (s), overrides the scenario.")
@click.option("--log-every", type=click.IntRange(min=1), metavar="N",
              help="Log every N-th step (the last is always logged); default the scenario's log_every (1).")
@click.option("--no-plots", is_flag=True, help="Skip the figures: the PNG files and report.html.")
@click.option("--format", "formats", default="csv", show_default=True, metavar="LIST",
              help="Trajectory files to write, a comma list of csv, mat (MATLAB 5, scipy.io.loadmat), "
                   "parquet and bag (a rosbag2, MCAP: odometry, cmd_vel, wrench, thrusters; needs "
                   "quasivel[ros2]): OUT/trajectory.<format> each.")
@click.option("--convention", type=click.Choice(["enu_flu", "ned_frd"]), default="enu_flu", show_default=True,
              help="The frames of the bag's messages: REP 103's ENU/FLU or Fossen's NED/FRD.")
def run(scenario, out, dt, t_final, log_every, no_plots, formats, convention):
    """Simulate SCENARIO (a built-in name such as case3, or a TOML file).

    Writes OUT/trajectory.csv (with --format also trajectory.mat and trajectory.parquet),
    OUT/summary.json and the figures desired_velocities.png, velocity_errors.png, control.png and
    quasi_velocity_energy.png (K_i = 1/2 N_i xi_i^2, also columns K1..Kn of the CSV), and
    OUT/report.html: the parameters and the same figures, interactive, in one file that needs no network.
    """
    from .engine.run_c import prebuild

    prebuild()  # the C run builds (on a first use) while the rest is imported
    from .io.formats import parse_formats
    from .io.report import write_run
    from .sim.scenarios import load_scenario

    from .io.formats import FORMATS

    formats = parse_formats(formats, choices=FORMATS + ("bag",))
    sc = load_scenario(scenario)
    if "bag" in formats:
        from .ros2.bag import typestore

        typestore()  # rosbags is there, before the run
    click.echo(f"{sc.name}: {sc.describe_reference()}")
    result, summary = write_run(sc, out, plots=not no_plots, formats=tuple(f for f in formats if f != "bag"),
                                dt=dt, t_final=t_final, log_every=log_every)
    if "bag" in formats:
        import shutil

        from .ros2.bag import write_bag
        from .ros2.messages import plane_of

        bag = Path(out) / "trajectory.bag"
        if bag.is_dir():
            shutil.rmtree(bag)  # as the other trajectory files, rewritten
        write_bag(result, bag, convention=convention, plane=plane_of(sc.plant), tau_max=sc.controller.tau_max)
    from .sim.metrics import worst_rms_text

    click.echo(f"{sc.name}: {summary['t_final']:g} s simulated; {worst_rms_text(summary)}; "
               f"final L = {summary['final_lyapunov']:.3g} J; wrote {out}/")


@main.command()
@click.option("--out", "out", type=click.Path(file_okay=False, path_type=Path), default=Path("results/paper"),
              show_default=True, help="Output directory.")
@click.option("--dt", type=_positive, help="RK4 step (s) for all cases (default: the scenarios' 1 ms).")
@click.option("--t-final", type=_positive, help="Horizon (s) for all cases (default 60 s).")
@click.option("--log-every", type=click.IntRange(min=1), metavar="N",
              help="Log and write every N-th step (1: full rate). Default: claims checked on every step, "
                   "CSVs decimated to one sample per 10 ms.")
@click.option("--no-plots", is_flag=True, help="Skip the figures: the PNG files and report.html.")
def paper(out, dt, t_final, log_every, no_plots):
    """Reproduce Cases 1-3 of the paper into OUT/case1..3 and write OUT/report.md.

    By default the claims of report.md and summary.json use every RK4 step, and
    each trajectory.csv keeps one sample per 10 ms (about 10 MB instead of 104 MB
    for the three cases); --log-every 1 writes every step. A case that diverges
    keeps its partial CSV, is marked diverged in report.md with its claims "not
    checked", and the command exits with code 3 after writing the report.
    OUT/report.html shows every claim beside the interactive figure that shows it,
    a section per case, in one file that needs no network.
    """
    from .engine.run_c import prebuild

    prebuild()  # the C run builds (on a first use) while the rest is imported
    from .io.report import paper as run_paper

    rep = run_paper(out, dt=dt, t_final=t_final, log_every=log_every, plots=not no_plots,
                    progress=lambda name: click.echo(f"running {name} ...", err=True))
    verdict = {True: "holds      ", False: "NOT MET    ", None: "not checked"}
    for c in rep.claims:
        click.echo(f"  Case {c.case}: {verdict[c.holds]} {c.claim}")
    n_ok = sum(c.holds is True for c in rep.claims)
    n_unchecked = sum(c.holds is None for c in rep.claims)
    click.echo(f"{n_ok} of {len(rep.claims)} claims hold"
               + (f", {n_unchecked} not checked" if n_unchecked else "") + f"; report: {rep.path}")
    if rep.diverged:
        f = next(iter(rep.diverged.values()))
        cases = ", ".join(f"{n} diverged at t = {x.time:.6g} s ({x.quantity})" for n, x in rep.diverged.items())
        raise SimulationError(f"paper: {cases}; {'its' if len(rep.diverged) == 1 else 'their'} claims are "
                              f"marked not checked in {rep.path}",
                              time=f.time, quantity=f.quantity)


@main.command()
@click.argument("scenario")
@click.option("--controllers", default="gvc,slotine_li,pid,computed_torque,smc", show_default=True,
              help="Comma-separated controller names; also lqr (python-control's LQR, run by the NumPy loop).")
@click.option("--out", "out", type=click.Path(file_okay=False, path_type=Path), required=True,
              help="Output directory (created).")
@click.option("--dt", type=_positive, help="RK4 step (s), overrides the scenario.")
@click.option("--t-final", type=_positive, help="Horizon (s), overrides the scenario.")
@click.option("--log-every", type=click.IntRange(min=1), metavar="N",
              help="Log every N-th step (metrics use the logged samples); default the scenario's log_every (1).")
@click.option("--no-plots", is_flag=True, help="Skip the overlay figures: the PNG files and report.html.")
def compare(scenario, controllers, out, dt, t_final, log_every, no_plots):
    """Compare controllers on SCENARIO's plant and reference: OUT/metrics.csv, gains.json, overlays.

    Gains come from the scenario's [controllers.NAME] tables, else defaults
    matched in per-axis bandwidth to its GVC controller. "settle max" is the
    longest settling time over the axes (error within 0.02 m/s or 0.002 rad/s
    for good); inf means some axis had not settled by the end of the run.
    """
    from .engine.run_c import prebuild

    prebuild()  # the C run builds (on a first use) while the rest is imported
    from .studies.compare import parse_controller_list, write_comparison
    from .sim.metrics import SETTLING_BAND
    from .sim.scenarios import load_scenario

    names = parse_controller_list(controllers, source="--controllers")
    sc = load_scenario(scenario)
    _, rows = write_comparison(sc, out, names, plots=not no_plots, dt=dt, t_final=t_final, log_every=log_every)
    thr = any("thruster_saturated_fraction" in r for r in rows.values())
    pos = any("position_rms_last_10s" in r for r in rows.values())
    click.echo(f"{'controller':16s} {'status':8s} {'IAE total':>10s} {'ISE total':>10s} {'settle max [s]':>14s} "
               f"{'energy [J]':>11s} {'RMS10 lin [m/s]':>15s} {'RMS10 ang [rad/s]':>17s}"
               + (f" {'thr sat [%]':>11s}" if thr else "") + (f" {'RMS10 pos [m]':>13s} {'max pos [m]':>11s}" if pos else ""))
    for name, r in rows.items():
        if r["status"] != "ok":
            click.echo(f"{name:16s} {r['status']:8s} (stopped at t = {r['stopped_at']:.3g} s: {r['quantity']})")
            continue
        click.echo(f"{name:16s} {'ok':8s} {r['iae_total']:10.4g} {r['ise_total']:10.4g} "
                   f"{r['settling_time_max']:14.4g} {r['control_energy_total']:11.4g} "
                   f"{r['rms_last_10s_linear']:15.4g} {r['rms_last_10s_angular']:17.4g}"
                   + (f" {100 * r.get('thruster_saturated_fraction', 0.0):11.3g}" if thr else "")
                   + (f" {r['position_rms_last_10s']:13.4g} {r['position_max_abs']:11.4g}" if pos else "")
                   + ("  NumPy loop" if r.get("loop") == "numpy" else ""))
    if any(r.get("loop") == "numpy" for r in rows.values()):
        click.echo("NumPy loop: lqr has no compiled form; it ran by quasivel.sim.numpy_loop.simulate_numpy "
                   "(the same RK4 and zero-order hold), the others by the compiled kernel.")
    click.echo("RMS10: RMS velocity error over the last 10 s (linear / angular parts of the error vector); "
               + ("thr sat: the time some thruster is at a bound; " if thr else "")
               + ("RMS10 pos / max pos: the position error |p - p_d| (m) over the last 10 s / the run; " if pos else "")
               + "per axis in metrics.csv and metrics.json.")
    if any(r["status"] == "ok" and r["settling_time_max"] == float("inf") for r in rows.values()):
        band = SETTLING_BAND[sc.plant.dof]
        click.echo(f"settle max inf: some axis was still outside its settling band ({band.max():g} m/s, "
                   f"{band.min():g} rad/s) at the end of the run; settling_time_<axis> in metrics.csv says which.")
    click.echo(f"wrote {out}/metrics.csv")


@main.command()
def vehicles():
    """List the built-in vehicles."""
    from .model.vehicle_file import builtin_vehicles, load_vehicle

    for name in builtin_vehicles():
        v = load_vehicle(name)
        click.echo(f"{name:16s} {v.dof} DOF  m = {v.mass:9.4g} kg  {v.description}")


@main.command()
@click.argument("vehicle")
def show(vehicle):
    """Print M, Upsilon, N and the validation verdict of VEHICLE (a name or a TOML file).

    Then which entries of Upsilon vanish and why (Sec. 3.3 of the paper), traced to the
    rigid-body terms of r_g and I_g and to the added mass, and the count of coupling terms
    the law keeps.
    """
    from .model.structure import format_structure, upsilon_structure
    from .model.vehicle_file import load_vehicle

    v = load_vehicle(vehicle)
    click.echo(v.summary())
    click.echo(format_structure(upsilon_structure(v)))


@main.command()
def scenarios():
    """List the built-in scenarios."""
    from .sim.scenarios import builtin_scenarios, load_scenario

    names = builtin_scenarios()
    width = max(len(n) for n in names)
    for name in names:
        click.echo(f"{name:{width}s}  {load_scenario(name).description}")


@main.command()
def features():
    """Print which feature each path carries (the table of docs/features.md)."""
    from .features import matrix_markdown

    click.echo(matrix_markdown(), nl=False)


# Commands defined in their own modules, registered lazily: the module is imported only when its
# command runs, so `quasivel --help` stays fast (tests/test_cli_startup.py: no NumPy, Numba or
# Matplotlib). Register a new one the same way: name, ".module:attribute", its --help's first line.
main.add_lazy_command("sweep", ".studies.sweep_cli:sweep",
                      "Monte Carlo sweep of SCENARIO over uncertain plant parameters, into a SQLite file.")
main.add_lazy_command("sweep-report", ".studies.sweep_cli:sweep_report",
                      "Envelopes, histograms and worst runs of the sweep in RESULTS, into OUT/report.md.")
main.add_lazy_command("certificate", ".studies.sweep_cli:certificate",
                      "The certificate of (37): sweep SCENARIO (with beta) and the same scenario without beta "
                      "over its box.")
main.add_lazy_command("tune", ".studies.tune_cli:tune",
                      "Tune the gains of SCENARIO's controller by differential evolution; write the tuned "
                      "scenario to OUT.")
main.add_lazy_command("robust-bound", ".studies.robust_cli:robust_bound_cmd",
                      "Bound the error terms of (37) over an uncertainty box; write SCENARIO with [controller] "
                      "beta to OUT.")
main.add_lazy_command("codegen", ".codegen.cli:codegen",
                      "Write SCENARIO's control law as dependency-free C99: OUT/qv_law.h and OUT/qv_law.c.")
main.add_lazy_command("ros2", ".ros2.cli:ros2",
                      "ROS 2 nodes: the scenario's controller and its simulated plant (needs quasivel[ros2]).")
main.add_lazy_command("replay", ".ros2.cli:replay",
                      "Replay a rosbag2 recorded on a vehicle against SCENARIO's law: metrics, figures, report.html.")
main.add_lazy_command("fmu", ".codegen.fmu_cli:fmu",
                      "Build SCENARIO's plant, controller or closed loop as an FMI 2.0 co-simulation FMU (linux64).")

if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())


@main.command()
@click.option("--workers", type=click.IntRange(min=1), help="Worker processes (default: one per core).")
@click.option("--only", "only", metavar="TEXT", help="Compile only the entries whose name contains TEXT.")
def warmup(workers, only):
    """Compile every entry of the engine now (in parallel), printing each one's time."""
    import time

    from .sim.warmup import ENTRIES
    from .sim.warmup import warmup as run_warmup

    names = [n for n in ENTRIES if only is None or only in n]
    if not names:
        raise ArgumentError(f"--only: no entry name contains {only!r}")
    from . import _cache

    click.echo(f"quasivel: compiling {len(names)} entries into {_cache.configure_numba_cache()} ...", err=True)
    t0 = time.perf_counter()

    def report(name, sec, err):
        click.echo(f"  {sec:7.1f} s  {name}" + (f"  FAILED: {err}" if err else ""), err=True)

    try:
        run_warmup(names, workers=workers, report=report)
    except RuntimeError as exc:
        raise QuasivelError(f"warmup: {exc}") from None
    click.echo(f"quasivel: {len(names)} entries ready in {time.perf_counter() - t0:.1f} s", err=True)


@main.group()
def cache():
    """Show or clear the compiled engine's cache (~/.cache/quasivel/numba)."""


@cache.command("info")
def cache_info():
    """List the cache's directories (one per version of the compiled code) and their sizes."""
    from . import _cache

    current = _cache.configure_numba_cache()
    entries = _cache.cache_entries()
    click.echo(f"base {_cache.default_cache_dir()}; this code's key {_cache.kernel_key()}")
    import datetime

    for d, size, mtime in entries:
        when = datetime.datetime.fromtimestamp(mtime).strftime("%Y-%m-%d %H:%M")
        click.echo(f"  {d.name:32s} {size / 1e6:8.1f} MB  last used {when}" + ("  (in use)" if str(d) == current else ""))
    if not entries:
        click.echo("  (empty)")


@cache.command("clear")
def cache_clear():
    """Remove every directory of the compiled engine's cache."""
    from . import _cache

    n = _cache.clear_cache()
    click.echo(f"removed {n} cache director{'y' if n == 1 else 'ies'} under {_cache.default_cache_dir()}")
