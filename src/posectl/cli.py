"""The ``posectl`` command line: parse, validate, show progress, print.

Everything it does is a call into the library. Every error a user can cause is
printed as one line ``posectl: error: ...`` with exit status 2, and no traceback.

Exit status of ``posectl run``: 0 goal reached; 1 the run ended without reaching
it (timeout, diverged, the simulator stopped); 2 bad input or a simulator that
failed; 3 an internal error (a bug: one line, the traceback in a report file,
:mod:`posectl.crash`); 130 interrupted (Ctrl-C).
"""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

import click

from . import console
from .cli_controller import check_controller_command, new_controller_command
from .cli_doctor import doctor_command
from .config import Config, RunSettings
from .console import ProgressLine
from .control.checks import CONTROLLER_ERROR
from .crash import internal_error
from .errors import (
    EXIT_INTERNAL,
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_USAGE,
    BackendError,
    ConfigError,
    PosectlError,
    Terminated,
)
from .export.names import FORMATS, require_ros
from .geometry import wrap_angle
from .options import SCENE_OPTIONS, build_config, config_options, options_of
from .version import versions

if TYPE_CHECKING:
    from .backends.base import Backend
    from .loop import LoopStep
    from .record.summary import RunSummary

__all__ = ["main"]


def _print_versions(context: click.Context, _: click.Parameter, asked: bool) -> None:
    if asked and not context.resilient_parsing:
        for name, version in versions().items():
            click.echo(f"{name} {version}")
        context.exit()


class _LazyGroup(click.Group):
    """A group whose heavier commands are imported only when named (or listed by
    ``--help``): ``posectl sweep`` does not import the bench's modules, nor ``posectl
    run`` the sweep's."""

    LAZY: ClassVar[dict[str, tuple[str, str]]] = {
        "animate": ("posectl.cli_viz", "animate_command"),
        "bench": ("posectl.bench.command", "bench_command"),
        "sweep": ("posectl.sweep.command", "sweep_command"),
    }
    """``name: (module, attribute)``: a command, or a function that makes it."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted({*super().list_commands(ctx), *self.LAZY})

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        if cmd_name in self.LAZY and cmd_name not in self.commands:
            import importlib

            module, attribute = self.LAZY[cmd_name]
            made = getattr(importlib.import_module(module), attribute)
            self.add_command(made if isinstance(made, click.Command) else made(), cmd_name)
        return super().get_command(ctx, cmd_name)


@click.group(
    cls=_LazyGroup,
    context_settings={"help_option_names": ["-h", "--help"], "max_content_width": 100},
)
@click.option("--version", is_flag=True, expose_value=False, is_eager=True,
              callback=_print_versions, help="Print the versions of posectl, Python, its "
              "libraries and the system, one per line (for a bug report), and exit.")  # fmt: skip
def cli() -> None:
    """Drive a differential-drive robot (Pioneer P3DX) from its start pose to a goal pose
    with the lecture's pose control system.

    Units on the command line: metres, degrees, seconds; wheel speeds in rad/s.
    """


@cli.command("run")
@config_options
@click.option("--realtime", is_flag=True, default=None,
              help="Pace an embedded simulator to the wall clock, for watching.")  # fmt: skip
@click.option("--out", "out_dir", type=str, default=None,
              help="Results folder: new or empty (docs/results.md). Default: a new "
              "timestamped folder under runs/.")  # fmt: skip
@click.option(
    "--overwrite",
    is_flag=True,
    help="Replace an earlier posectl result in --out (only the files it wrote).",
)
@click.option("--strict", is_flag=True, help="Refuse gains outside the law's safe range.")
@click.option("--quiet", "-q", is_flag=True, help="No progress and no summary; errors only.")
@click.option("--animate", is_flag=True,
              help="Also write animation.gif (and .mp4) into the results folder.")  # fmt: skip
@click.option("--show", is_flag=True,
              help="Watch the run in a window as it happens (paced to the wall clock); "
              "without a display, write the animation instead.")  # fmt: skip
@click.option("--record", "record", type=click.Choice(FORMATS), multiple=True,
              help="Also write the run as a ROS 2 bag (rosbag2/) or an MCAP file "
              "(run.mcap) into the results folder, after the run (docs/export.md); may "
              "be repeated.")  # fmt: skip
def run_command(
    config_file: Path | None,
    realtime: bool | None,
    out_dir: str | None,
    overwrite: bool,
    strict: bool,
    quiet: bool,
    animate: bool,
    show: bool,
    record: tuple[str, ...],
    **values: Any,
) -> int:
    """Drive the robot to the goal; write summary.json, trace.csv and plot.png
    (and with --animate or --show, animation.gif).

    Exit status: 0 reached, 1 not reached, 2 bad input or simulator failure,
    3 an internal error (a report file is written), 130 interrupted.
    """
    from .backends import control_period
    from .cli_viz import Watch
    from .crash import raise_internal, reported_in
    from .guards import check_step_budget, distance_warnings, unused_option_warnings
    from .jobs import run_to_folder
    from .options import CONFIG_OPTIONS
    from .record.files import note_missing
    from .record.outdir import OutputFolder

    if record:
        require_ros("--record")
    watch = Watch(animate, show, quiet)
    extra = {"run": {"realtime": True}} if realtime or watch.realtime else None
    config = build_config(config_file, values, extra)
    check_step_budget(config, control_period(config))
    notes = distance_warnings(config) + unused_option_warnings(
        config.run.backend, values, [(o.flag, o.param, o.section) for o in CONFIG_OPTIONS]
    )
    if notes and strict:
        raise ConfigError(f"refused (--strict): {notes[0]}")
    if (
        config.run.backend == "coppeliasim"
        and not config.coppeliasim.place_robot
        and config.run.start != RunSettings().start
    ):  # said, not refused: the robot simply starts where it stands
        notes.append(
            "[run] start is not used on CoppeliaSim: the robot starts where it stands; "
            "give --start, or set [coppeliasim] place_robot = true, to place it there"
        )
    with _Progress(config, quiet) as progress:

        def before(backend: Backend, warnings: list[str]) -> None:
            if not quiet:
                for message in warnings:
                    console.warn(message)
            watch.start(config, backend)

        def on_step(step: LoopStep) -> None:
            progress.update(step)
            watch.update(step)

        # The folder is claimed (checked, locked) before any work: nothing runs for nothing.
        with (
            OutputFolder.claim(out_dir, kind="run", overwrite=overwrite) as folder,
            reported_in(folder),
        ):
            job = run_to_folder(
                config,
                folder,
                strict=strict,
                notes=notes,
                before=before,
                on_step=on_step,
                record=record,
            )
            result, summary, out = job.result, job.summary, job.folder
            if not quiet:
                _print_summary(summary, out)
            watch.finish(folder, summary, result.trace)
            if folder.missing:
                note_missing(folder, summary)
                folder.check()  # one line naming the file and the cause, exit 2
            raise_internal(result.exception)  # a bug: its report here; main says it (exit 3)
    if result.reason == "interrupted":
        console.err.print(
            f"posectl: {_interrupted_by(result.detail)}; wheels stopped, results written to {out}",
            markup=False,
        )
    elif isinstance(result.exception, BackendError):
        raise BackendError(f"{result.exception} (results written to {out})")
    elif result.reason == CONTROLLER_ERROR:  # its traceback went to the report, not here
        console.err.print(
            f"posectl: {result.detail}; wheels stopped, results written to {out}"
            + (f", traceback in {job.report}" if job.report is not None else ""),
            markup=False,
        )
    elif result.reason == "error":
        console.err.print(
            f"posectl: error: {result.detail} (results written to {out})", markup=False
        )
    return job.exit_status


def _interrupted_by(detail: str) -> str:
    """ "interrupted" (Ctrl-C), or "terminated (SIGTERM)"."""
    sigterm = str(Terminated())
    return sigterm if detail == sigterm else "interrupted"


class _Progress(ProgressLine):
    """A progress line on stderr while the run goes (nothing with --quiet)."""

    def __init__(self, config: Config, quiet: bool) -> None:
        self.limit = config.run.time_limit
        self.backend = config.run.backend
        from rich.progress import BarColumn, TextColumn, TimeElapsedColumn

        super().__init__(
            quiet,
            TextColumn("[bold]posectl[/] {task.fields[backend]}"),
            BarColumn(),
            TextColumn("t {task.completed:6.2f}/{task.total:g} s"),
            TextColumn("{task.fields[state]}"),
            TimeElapsedColumn(),
            total=self.limit,
            backend=config.run.backend,
            state="",
        )

    def describe(self) -> str:
        task = self.progress.tasks[0] if self.progress is not None else None
        t = task.completed if task else 0.0
        state = task.fields.get("state", "") if task else ""
        return f"posectl: {self.backend} t {t:.2f}/{self.limit:g} s {state}".rstrip()

    def update(self, step: LoopStep) -> None:
        """The loop's on_step callback (robot 0)."""
        if not self.active:
            return
        pose, goal = step.pose(0), step.goal(0)
        state = (
            f"{step.mode(0):9s} distance {pose.distance_to(goal):7.3f} m "
            f"heading error {math.degrees(abs(wrap_angle(goal.yaw - pose.yaw))):6.1f}°"
        )
        self.show(completed=min(step.t, self.limit), state=state)


def _print_summary(run: RunSummary, out: Path) -> None:
    from .views.outcome import GoalCheck, controller_label

    summary = run.to_dict()
    control = summary["config"]["control"]
    reached = run.reached
    check = GoalCheck.of(summary)
    head = "[green]reached the goal[/]" if reached else f"[red]not reached: {run.reason}[/]"
    console.out.print(
        f"posectl: {head} in {run.time_s:.2f} s ({run.steps} steps) on "
        f"{run.backend}, {controller_label(run)}",
        markup=True,  # the colours; the reason and names are posectl's own words
    )
    if run.detail and not reached:
        console.out.print(f"  {run.detail}", markup=False)
    rows = [("goal check", check.rule())]
    for name in ("start", "goal", "final"):
        pose = summary[name]
        x, y, yaw = (round(pose[k], d) + 0.0 for k, d in (("x", 3), ("y", 3), ("yaw_deg", 1)))
        rows.append((name, f"x {x:.3f} m  y {y:.3f} m  yaw {yaw:.1f}°"))  # + 0.0: no "-0.0"
    largest = summary["max_wheel_speed_rad_s"]
    wheels = f"{largest:.2f} rad/s (phi_norm {control['phi_norm']:g} rad/s)"
    rows += [
        ("position error", check.position_text(summary["position_error_m"], reached)),
        ("heading error", check.heading_text(summary["heading_error_deg"])),
        ("path length", f"{summary['path_length_m']:.3f} m"),
        ("max wheel speed", wheels),
        ("results", str(out)),  # plain and never cut: a path may be long or hold [brackets]
    ]
    # Plain lines, not a table: no padding after the last word, nothing cut or wrapped.
    for name, value in rows:
        console.out.print(f"{name:<16} {value}", markup=False)


@cli.command("scene")
@options_of(SCENE_OPTIONS)
def scene_command(config_file: Path | None, **values: Any) -> int:
    """Build the handout's scene in a running CoppeliaSim: the Pioneer P3DX at --start
    (its stock script made inactive) and a goal object /Goal, with an arrow for its
    heading, at --goal.

    Running it again moves the robot and the goal; it never adds a second one. The
    simulation must be stopped. Then drive to the goal with
    `posectl run --backend coppeliasim --goal-object /Goal`.
    """
    from .backends.coppeliasim import build_scene

    config = build_config(config_file, values)
    report = build_scene(config.coppeliasim, config.start, config.goal)
    for line in report.lines():
        console.out.print(f"posectl: {line}", markup=False)
    where = ""
    if (config.coppeliasim.host, config.coppeliasim.port) != ("localhost", 23000):
        where = f" --host {config.coppeliasim.host} --port {config.coppeliasim.port}"
    console.out.print(
        f"posectl: next: posectl run --backend coppeliasim --goal-object {report.goal_path}"
        + where,
        markup=False,
    )
    return EXIT_OK


@cli.command("config")
@config_options
def config_command(config_file: Path | None, **values: Any) -> int:
    """Print the effective configuration as TOML (defaults, --config FILE, then options)."""
    click.echo(build_config(config_file, values).to_toml(), nl=False)  # plain: no wrapping
    return EXIT_OK


@cli.command("plot")
@click.argument("run_dir", type=click.Path(path_type=Path))
@click.option("--output", "-o", type=click.Path(path_type=Path), default=None,
              help="Image file to write (.png, .pdf, .svg, ...) or a folder for "
              "plot.png. Default: RUN_DIR/plot.png.")  # fmt: skip
def plot_command(run_dir: Path, output: Path | None) -> int:
    """Redraw the figure of a saved run folder (path, errors, wheel speeds, v and ω).

    RUN_DIR may also be a ROS 2 bag folder or an .mcap file holding /odom (or /tf) and
    /goal_pose, a real robot's for instance (docs/export.md); its figure goes into the
    bag folder, or beside the .mcap file, named after it.

    -o may be an image file (its suffix names the format: .png, .pdf, .svg, ...) or an
    existing folder (plot.png inside)."""
    from .cli_viz import plot_saved_run

    target = plot_saved_run(run_dir, output)
    console.out.print(f"posectl: wrote {target}", markup=False)
    return EXIT_OK


@cli.command("export")
@click.argument("run_dir", type=click.Path(path_type=Path))
@click.option("--format", "fmt", type=click.Choice(FORMATS), default="rosbag2", show_default=True,
              help="rosbag2: a ROS 2 bag folder (metadata.yaml and its .mcap); mcap: one "
              ".mcap file.")  # fmt: skip
@click.option("--output", "-o", type=click.Path(path_type=Path), default=None,
              help="Where to write: a bag folder (replaced if it is an earlier bag) or a "
              ".mcap file. Default: RUN_DIR/rosbag2 or RUN_DIR/run.mcap.")  # fmt: skip
def export_command(run_dir: Path, fmt: str, output: Path | None) -> int:
    """Write a saved run as a ROS 2 bag (MCAP storage, CDR messages) or an MCAP file,
    for ros2 bag, Foxglove, PlotJuggler and Rerun (docs/export.md): /tf, /odom,
    /cmd_vel, /joint_states, /goal_pose, /plan, the errors and /robot_description."""
    require_ros("posectl export")
    from .export import export_run

    target = export_run(run_dir, output, fmt=fmt)
    console.out.print(f"posectl: wrote {target}", markup=False)
    return EXIT_OK


cli.add_command(doctor_command)
cli.add_command(check_controller_command)
cli.add_command(new_controller_command)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``posectl`` console command; returns the exit status."""
    from .guards import quiet_numerics

    try:
        with console.library_warnings(), quiet_numerics():
            status = cli.main(args=list(argv) if argv is not None else None,
                              prog_name="posectl", standalone_mode=False)  # fmt: skip
    except click.exceptions.ClickException as exc:  # a usage error, a file click opens
        console.err.print(f"posectl: error: {exc.format_message()}", markup=False)
        return EXIT_USAGE
    except click.exceptions.Abort as abort:  # click's word for KeyboardInterrupt
        cause = abort.__cause__ or abort.__context__
        console.err.print(f"posectl: {str(cause or '') or 'interrupted'}", markup=False)
        return EXIT_INTERRUPTED
    except PosectlError as exc:
        console.err.print(f"posectl: error: {exc}", markup=False)
        return exc.exit_code
    except KeyboardInterrupt as interrupt:
        console.err.print(f"posectl: {interrupt or 'interrupted'}")
        return EXIT_INTERRUPTED
    except Exception as exc:  # a bug: one line; the traceback and versions in a report
        console.err.print(internal_error(exc, _command_of(argv)), markup=False)
        return EXIT_INTERNAL
    return int(status or 0)


def _command_of(argv: Sequence[str] | None) -> str:
    """``posectl COMMAND`` of the command line ``argv`` (None: this process's)."""
    args = list(argv) if argv is not None else sys.argv[1:]
    name = next((arg for arg in args if arg in {*cli.commands, *_LazyGroup.LAZY}), None)
    return f"posectl {name}" if name else "posectl"


if __name__ == "__main__":
    sys.exit(main())
