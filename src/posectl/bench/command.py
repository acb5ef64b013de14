"""``posectl bench``: the command line over :mod:`posectl.bench`.

It parses and checks the suite and the settings, shows a progress bar while the
library runs them, writes the results and prints one table per setting.

Exit status: 0 every run of every setting reached its goal; 1 some did not (the
results are written all the same); 2 bad input or a simulator that failed; 3 an
internal error (:mod:`posectl.crash`); 130 interrupted.
"""

from __future__ import annotations

import contextlib
import inspect
from pathlib import Path
from typing import TYPE_CHECKING, Any

import click
from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeElapsedColumn
from rich.table import Table
from rich.text import Text

from .. import console
from ..config import load_config
from ..console import ProgressLine
from ..errors import sigterm_as_interrupt
from ..options import CONFIG_OPTIONS, build_config, cluster_options, options_of
from .settings import named_variants

if TYPE_CHECKING:
    from ..record.outdir import ResultFiles
    from .aggregate import SettingAggregate
    from .execute import BenchResult
    from .metrics import CaseResult

__all__ = ["bench_command", "command_line_overrides"]

_CASE_OWNED = (("run", "start"), ("run", "goal"))
"""Configuration options the bench leaves out: every case sets its own."""


def command_line_overrides(values: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """``{section: {key: value}}`` of the configuration options given on the command
    line, each checked as ``build_config`` checks it (one-line errors naming the flag)."""

    overrides: dict[str, dict[str, Any]] = {}
    for option in CONFIG_OPTIONS:
        if values.get(option.param) is None:
            continue
        value = getattr(getattr(build_config(None, {option.param: values[option.param]}),
                                option.section), option.key)  # fmt: skip
        overrides.setdefault(option.section, {})[option.key] = (
            list(value) if isinstance(value, tuple) else value
        )
    return overrides


def bench_command() -> click.Command:
    """The ``posectl bench`` command: the common configuration options (all but start
    and goal) and the bench's own.

    The common options come from :mod:`posectl.options`, as the other commands'.
    """
    common = options_of([o for o in CONFIG_OPTIONS if (o.section, o.key) not in _CASE_OWNED])

    @click.command("bench", help=inspect.cleandoc(_bench.__doc__ or ""))
    @common
    @click.option("--suite", default=None, metavar="NAME",
                  help="Built-in suite: reference (the reference page's cases, the default) or "
                  "random:N:SEED (N seeded random start/goal pairs, goals far from the origin "
                  "too).")  # fmt: skip
    @click.option("--cases", "cases_file", type=click.Path(path_type=Path), default=None,
                  help="CSV file of cases with the header name,start_x,start_y,start_yaw_deg,"
                  "goal_x,goal_y,goal_yaw_deg (metres, degrees).")  # fmt: skip
    @click.option("--setting", "specs", multiple=True, metavar="SPEC",
                  help="A setting to compare (repeat for each): a TOML config file (FILE.toml), "
                  f"a named variant ({', '.join(named_variants())}), KEY=VALUE (k1=0.8, "
                  "kinematic.dt=0.02), or several joined by + (heading+k1=1.2). Default: the "
                  "configuration as given. Options given here apply to every setting.")  # fmt: skip
    @click.option("--jobs", "-j", type=click.IntRange(min=1), default=None,
                  help="Worker processes. Default: one per CPU; 1 runs everything in this "
                  "process.")  # fmt: skip
    @cluster_options("the runs")
    @click.option("--out", "out_dir", type=str, default=None,
                  help="Results folder: new or empty (docs/results.md). Default: a new "
                  "timestamped folder under runs/bench/.")  # fmt: skip
    @click.option("--overwrite", is_flag=True,
                  help="Replace an earlier posectl result in --out (only the files it "
                  "wrote).")  # fmt: skip
    @click.option("--traces", is_flag=True,
                  help="Also keep every run's summary.json and trace.csv under "
                  "OUT/runs/SETTING/CASE (for posectl plot).")  # fmt: skip
    @click.option("--no-plots", is_flag=True, help="Skip the figures.")
    @click.option("--quiet", "-q", is_flag=True, help="No progress and no tables; errors only.")
    def command(**values: Any) -> int:
        return _bench(**values)

    return command


def _bench(
    config_file: Path | None,
    suite: str | None,
    cases_file: Path | None,
    specs: tuple[str, ...],
    jobs: int | None,
    scheduler: str | None,
    scheduler_timeout_s: float,
    worker_wait_s: float,
    out_dir: str | None,
    overwrite: bool,
    traces: bool,
    no_plots: bool,
    quiet: bool,
    **values: Any,
) -> int:
    """Run a suite of start/goal cases under one or more settings and compare them:
    success, accuracy, time against the physical bound, path, smoothness.

    Writes cases.csv/.json (per case), aggregates.csv/.json and report.md (per
    setting), paths-SETTING.png and histograms.png. See docs/bench.md.

    Exit status: 0 every run reached its goal, 1 some did not, 2 bad input or
    simulator failure, 3 an internal error, 130 interrupted.
    """
    from ..backends import control_period
    from ..crash import reported_in
    from ..distributed import connect, quiet_logs
    from ..guards import check_step_budget
    from ..jobs import config_warnings
    from ..record.outdir import OutputFolder
    from . import aggregate_bench, parse_settings, resolve_suite, run_bench
    from .execute import capped_jobs
    from .report import write_bench
    from .settings import identical_settings

    chosen = resolve_suite(suite, cases_file)
    base = load_config(config_file)
    settings = parse_settings(specs, base, command_line_overrides(values))
    for setting in settings:
        check_step_budget(
            setting.config, control_period(setting.config), f"setting {setting.label!r}: "
        )
    if not quiet:
        for first, second in identical_settings(settings):
            console.warn(f"settings {first!r} and {second!r} are the same configuration")
        for setting in settings:
            for message in config_warnings(setting.config, control_period(setting.config)):
                console.warn(f"setting {setting.label!r}: {message}")
    workers, capped = capped_jobs(jobs)
    if capped and not quiet:
        console.note(capped)
    # The folder is claimed (checked, locked) before any run: nothing runs for nothing.
    with (
        OutputFolder.claim(out_dir, kind="bench", overwrite=overwrite) as folder,
        reported_in(folder),
        quiet_logs() if scheduler is not None else contextlib.nullcontext(),
    ):
        out = folder.folder
        total = len(settings) * len(chosen.cases)
        if traces:
            folder.prepare()  # the workers write the traces: the earlier result goes first
        client = None
        if scheduler is not None:  # before any run: a cluster that does not answer is one line
            client = connect(scheduler, scheduler_timeout_s)
        try:  # SIGTERM ends the bench as Ctrl-C does (its workers ended, exit 130)
            with sigterm_as_interrupt(), _Progress(total, quiet) as progress:

                def finished(result: CaseResult, done: int, total: int) -> None:
                    # listed as they come: an interrupted bench leaves its traces listed
                    folder.record(result.files)
                    for path, cause in result.missing:
                        folder.fail(path, cause)
                    progress.update(result, done, total)

                bench = run_bench(
                    chosen,
                    settings,
                    jobs=workers,
                    trace_dir=out / "runs" if traces else None,
                    on_result=finished,
                    client=client,
                    worker_wait_s=worker_wait_s,
                )
        finally:
            if client is not None:
                client.close()
        aggregates = aggregate_bench(bench)
        figures = [] if no_plots else _figures(folder, bench)
        write_bench(folder, bench, aggregates, figures=figures)
        if not quiet:
            for aggregate in aggregates:
                _print_setting(aggregate)
            console.result(
                f"posectl bench: {bench.suite.name}, {len(bench.results)} runs in "
                f"{bench.wall_time_s:.1f} s with {bench.jobs} "
                f"job{'s' if bench.jobs > 1 else ''}; results in {out}"
            )
        folder.check()  # a file that could not be written: one line, exit 2
    return 0 if all(a.reached == a.cases for a in aggregates) else 1


def _figures(folder: ResultFiles, bench: BenchResult) -> list[Path]:
    """The figures written (a figure that fails is recorded as missing in ``folder``)."""
    from .plots import write_figures

    return write_figures(folder, bench)


def _print_setting(aggregate: SettingAggregate) -> None:
    from .report import setting_rows

    table = Table(
        title=Text(f"setting {aggregate.label}: {aggregate.reached}/{aggregate.cases} reached"),
        title_justify="left",
    )
    table.add_column("metric")
    for name in ("median", "p90", "runs"):
        table.add_column(name, justify="right")
    for row in setting_rows(aggregate):
        table.add_row(*(Text(cell) for cell in row))  # units such as [s] are not markup
    console.out.print(table)
    if aggregate.not_reached:
        console.out.print(
            "  not reached: "
            + ", ".join(f"{name} ({reason})" for name, reason in aggregate.not_reached),
            markup=False,
        )


class _Progress(ProgressLine):
    """A progress bar over the runs on stderr (nothing with --quiet)."""

    def __init__(self, total: int, quiet: bool) -> None:
        self.failed = 0
        super().__init__(
            quiet,
            TextColumn("[bold]posectl bench[/]"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("runs, {task.fields[failed]} not reached"),
            TimeElapsedColumn(),
            total=total,
            failed=0,
        )

    def describe(self) -> str:
        task = self.progress.tasks[0] if self.progress is not None else None
        done, total = (int(task.completed), int(task.total or 0)) if task else (0, 0)
        return f"posectl bench: {done}/{total} runs, {self.failed} not reached"

    def update(self, result: CaseResult, done: int, total: int) -> None:
        self.failed += 0 if result.metrics.reached else 1
        self.show(completed=done, failed=self.failed)
