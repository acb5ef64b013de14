"""``posectl bench``: the command line over :mod:`posectl.bench`.

It parses and checks the suite and the settings, shows a progress bar while the
library runs them, writes the results and prints one table per setting.

Exit status: 0 every run of every setting reached its goal; 1 some did not (the
results are written all the same); 2 bad input or a simulator that failed; 3 an
internal error (:mod:`posectl.crash`); 130 interrupted.
"""

from __future__ import annotations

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
from ..errors import ConfigError
from ..evaluate.options import command_line_overrides
from ..options import CONFIG_OPTIONS, cluster_options, options_of
from .settings import named_variants

if TYPE_CHECKING:
    from ..evaluate.metrics import CaseResult
    from .aggregate import SettingAggregate
    from .grading import Grade

__all__ = ["bench_command"]

_CASE_OWNED = (("run", "start"), ("run", "goal"))
"""Configuration options the bench leaves out: every case sets its own."""

_OWN = (*_CASE_OWNED, ("control", "law"))
"""... and those it declares itself (``--law``, repeatable: the controllers graded)."""


def bench_command() -> click.Command:
    """The ``posectl bench`` command: the common configuration options (all but start
    and goal) and the bench's own.

    The common options come from :mod:`posectl.options`, as the other commands'.
    """
    common = options_of([o for o in CONFIG_OPTIONS if (o.section, o.key) not in _OWN])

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
    @click.option("--law", "laws", multiple=True, metavar="SPEC",
                  help="The controller: a law's name, FILE.py:CLASS or package.module:CLASS. "
                  "Repeat it, or give --against, to grade controllers side by side: one setting "
                  "each, ranked in a report card (report.md, report.html).")  # fmt: skip
    @click.option("--against", multiple=True, metavar="SPECS",
                  help="References to grade the --law controllers against, separated by commas: "
                  "law names or settings as --setting takes them (lecture,fastest,"
                  "lecture+k1=0.5).")  # fmt: skip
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
    laws: tuple[str, ...],
    against: tuple[str, ...],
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
    setting), paths-SETTING.png and histograms.png; graded (--law twice, or --against),
    a report card in report.md and report.html. See docs/bench.md.

    Exit status: 0 every run reached its goal, 1 some did not, 2 bad input or
    simulator failure, 3 an internal error, 130 interrupted.
    """
    from ..control.plugins import resolve_law
    from ..evaluate.runs import capped_jobs
    from . import parse_settings, resolve_suite
    from .grading import grading_settings
    from .job import bench_to_folder, setting_warnings

    chosen = resolve_suite(suite, cases_file)
    base = load_config(config_file)
    for law in laws:  # each named as the user gave it: one line naming --law
        resolve_law(law, "--law")
    forced = command_line_overrides(values)
    graded = len(laws) > 1 or bool(against)
    if graded and specs:
        raise ConfigError(
            "--setting with --against or several --law: give every controller to grade "
            "with --law and every reference with --against"
        )
    if graded:
        settings = grading_settings(laws, against, base, forced)
    else:
        if laws:  # one controller: every setting runs it, as any other option
            forced = {**forced, "control": {**forced.get("control", {}), "law": laws[0]}}
        settings = parse_settings(specs, base, forced)
    warnings = setting_warnings(settings)  # refuses a setting of too many steps first
    if not quiet:
        for message in warnings:
            console.warn(message)
    workers, capped = capped_jobs(jobs)
    if capped and not quiet:
        console.note(capped)
    with _Progress(len(settings) * len(chosen.cases), quiet) as progress:
        job = bench_to_folder(chosen, settings, out_dir, overwrite=overwrite, jobs=workers,
                              scheduler=scheduler, scheduler_timeout_s=scheduler_timeout_s,
                              worker_wait_s=worker_wait_s, traces=traces, plots=not no_plots,
                              graded=laws if graded else (),
                              on_result=progress.update)  # fmt: skip
    bench = job.bench
    if not quiet:
        for aggregate in job.aggregates:
            _print_setting(aggregate)
        if job.card:
            _print_card(job.card)
        console.result(
            f"posectl bench: {bench.suite.name}, {len(bench.results)} runs in "
            f"{bench.wall_time_s:.1f} s with {bench.jobs} "
            f"job{'s' if bench.jobs > 1 else ''}; results in {job.folder}"
        )
    if job.broken:  # the other runs went on; the tracebacks are in a report, not here
        console.err.print(job.broken, markup=False)
    job.check()  # a file that could not be written: one line, exit 2
    return job.exit_status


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


def _print_card(ranked: list[Grade]) -> None:
    from .grading import CARD_COLUMNS, RANKING_RULE

    # the terminal's card: the narrow columns (report.md and report.html have them all)
    shown = (0, 1, 3, 5, 7, 8, 9)
    table = Table(title=Text(f"report card: {RANKING_RULE}"), title_justify="left")
    for index in shown:
        table.add_column(CARD_COLUMNS[index], justify="left" if index == 1 else "right",
                         overflow="fold")  # fmt: skip
    for grade in ranked:
        cells = grade.cells()
        cells[1] += "" if grade.graded else " (reference)"
        table.add_row(*(Text(cells[index]) for index in shown))
    console.out.print(table)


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
