"""``posectl sweep``: the command line over :mod:`posectl.sweep`.

It parses and checks the axes, the suite and the settings (every bad value is one
line and exit status 2, before anything runs), shows a progress bar with runs/s and
the time left while the library runs the sweep, then writes the results.

Exit status: 0 every run reached its goal; 1 some did not (the results are written
all the same); 2 bad input; 130 interrupted (what finished is written).
"""

from __future__ import annotations

import contextlib
import inspect
import shlex
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

import click

from .. import console
from ..console import ProgressLine
from ..errors import ConfigError
from .run import MAX_RUNS

if TYPE_CHECKING:
    from .plan import SweepPlan
    from .run import SweepResult

__all__ = ["sweep_command"]

_LEFT_OUT = (("run", "start"), ("run", "goal"), ("run", "seed"))
"""Configuration options the sweep leaves out: the cases set start and goal, and
``--seed`` seeds the random axes (the runs' own ``[run] seed`` comes from --config,
or is an axis: ``--grid seed=0:9:10``)."""


def sweep_command() -> click.Command:
    """The ``posectl sweep`` command (cli.py adds it: ``cli.add_command(sweep_command())``)."""
    from ..options import CONFIG_OPTIONS, cluster_options, options_of

    common = options_of([o for o in CONFIG_OPTIONS if (o.section, o.key) not in _LEFT_OUT])

    @click.command("sweep", help=inspect.cleandoc(_sweep.__doc__ or ""))
    @common
    @click.option("--grid", "grid", multiple=True, metavar="KEY=FIRST:LAST:COUNT[:log]",
                  help="An axis of evenly spaced values (repeat for more axes, crossed): "
                  "k1=0.1:1.5:15; add :log for logarithmic spacing.")  # fmt: skip
    @click.option("--random", "random", multiple=True, metavar="KEY=FIRST:LAST[:log]",
                  help="An axis of seeded uniform draws (:log for log-uniform); all random "
                  "axes are drawn together, --samples points.")  # fmt: skip
    @click.option(
        "--samples",
        type=int,
        default=None,
        metavar="N",
        help="Points drawn for the --random axes (each crossed with the grid).",
    )
    @click.option("--seed", "draw_seed", type=int, default=0, show_default=True, metavar="N",
                  help="Seed of the --random draws.")  # fmt: skip
    @click.option(
        "--suite",
        default=None,
        metavar="NAME",
        help="Cases every point runs: reference (the default) or random:N:SEED.",
    )
    @click.option(
        "--cases",
        "cases_file",
        type=click.Path(path_type=Path),
        default=None,
        help="CSV file of cases, as posectl bench reads it.",
    )
    @click.option("--engine", type=click.Choice(["auto", "runs", "vector", "mujoco-batch"]),
                  default="auto", show_default=True,
                  help="auto: the vectorized engine on kinematic, MuJoCo in batches on mujoco; "
                  "runs: one posectl run after the other.")  # fmt: skip
    @click.option(
        "--jobs",
        "-j",
        type=click.IntRange(min=1),
        default=None,
        help="Local worker processes. Default: one per CPU; 1 runs here.",
    )
    @cluster_options("the chunks")
    @click.option(
        "--chunk-runs",
        type=click.IntRange(min=1),
        default=None,
        metavar="N",
        help="Runs per chunk (task). Default: by engine and size.",
    )
    @click.option("--max-runs", type=click.IntRange(min=1), default=MAX_RUNS, show_default=True,
                  metavar="N", help="Refuse a sweep of more runs, with its size, before "
                  "anything is planned or run.")  # fmt: skip
    @click.option("--dry-run", is_flag=True,
                  help="Print the plan (runs, points, engine, disk, the time estimated from "
                  "a few runs timed here) and exit 0 without running it.")  # fmt: skip
    @click.option("--out", "out_dir", type=str, default=None,
                  help="Results folder: new or empty (docs/results.md). Default: a new "
                  "timestamped folder under runs/sweep/.")  # fmt: skip
    @click.option("--overwrite", is_flag=True,
                  help="Replace an earlier posectl result in --out (only the files it "
                  "wrote).")  # fmt: skip
    @click.option("--traces", "trace_points", multiple=True, type=click.IntRange(min=0),
                  metavar="POINT",
                  help="Also keep summary.json and trace.csv of every case at this point "
                  "(its index in points.csv; repeat), under OUT/traces/.")  # fmt: skip
    @click.option("--no-plots", is_flag=True, help="Skip the figures.")
    @click.option("--quiet", "-q", is_flag=True, help="No progress and no summary; errors only.")
    def command(**values: Any) -> int:
        return _sweep(**values)

    return command


def _sweep(
    config_file: Path | None,
    grid: tuple[str, ...],
    random: tuple[str, ...],
    samples: int | None,
    draw_seed: int,
    suite: str | None,
    cases_file: Path | None,
    engine: str,
    jobs: int | None,
    scheduler: str | None,
    scheduler_timeout_s: float,
    worker_wait_s: float,
    chunk_runs: int | None,
    max_runs: int,
    dry_run: bool,
    out_dir: str | None,
    overwrite: bool,
    trace_points: tuple[int, ...],
    no_plots: bool,
    quiet: bool,
    **values: Any,
) -> int:
    """Map how a controller's settings change its results: run every case of a suite
    at every point of a grid (or of random draws) over one or more settings.

    Writes runs.csv (and runs.parquet with pyarrow), points.csv (success rate, p10,
    median and p90 of every metric per point), best.csv, heatmaps for two axes,
    line plots for one, and report.html. See docs/sweep.md.

    Exit status: 0 every run reached its goal, 1 some did not, 2 bad input, 3 an
    internal error, 130 interrupted (what finished is written). The folder is claimed
    before any run: one holding an earlier result is refused without --overwrite
    (docs/results.md).
    """
    from ..config import load_config
    from ..crash import raise_internal, reported_in
    from ..distributed import quiet_logs
    from ..evaluate.options import command_line_overrides
    from ..evaluate.runs import capped_jobs
    from ..evaluate.suites import resolve_suite
    from ..record.outdir import OutputFolder
    from . import plan_sweep
    from .job import check_sweep, sweep_to_folder
    from .plan import figures_skipped

    if samples is not None and samples < 1:
        raise ConfigError(f"--samples {samples}: expected an integer >= 1")
    if draw_seed < 0:
        raise ConfigError(f"--seed {draw_seed}: expected an integer >= 0")
    capped = ""
    if jobs is not None and scheduler is None:
        jobs, capped = capped_jobs(jobs)
    chosen = resolve_suite(suite, cases_file)
    base = load_config(config_file).updated(command_line_overrides(values))
    plan = plan_sweep(
        base,
        chosen,
        grid=grid,
        random=random,
        samples=samples,
        seed=draw_seed,
        engine=engine,
        chunk_runs=chunk_runs,
        jobs=jobs,
        max_runs=max_runs,
    )
    if dry_run:
        _print_plan(plan, jobs, scheduler)
        return 0
    check_sweep(plan, out_dir, trace_points)
    if capped and not quiet:
        console.note(capped)
    # The folder is claimed (checked, locked) before any run: nothing runs for nothing.
    with (
        OutputFolder.claim(out_dir, kind="sweep", overwrite=overwrite) as folder,
        reported_in(folder),
        quiet_logs() if scheduler is not None else contextlib.nullcontext(),
    ):
        out = folder.folder

        def say(what: str) -> None:  # progress while the files are written
            if not quiet:
                console.err.print(f"posectl sweep: {what} …", markup=False)

        with _Progress(plan.runs, quiet) as progress:
            result = sweep_to_folder(
                plan, folder, jobs=jobs, scheduler=scheduler,
                scheduler_timeout_s=scheduler_timeout_s, worker_wait_s=worker_wait_s,
                plots=not no_plots,
                trace_points=trace_points, command_line=shlex.join(["posectl", *sys.argv[1:]]),
                on_progress=progress.update, on_note=say,
            )  # fmt: skip
        ran, written = result.ran, result.files
        skipped = figures_skipped(plan) if not no_plots and result.aggregates else ""
        if skipped and not quiet:
            console.note(skipped)
        incomplete = (
            f", {len(result.incomplete)} incomplete (their runs in runs.csv; sweep.json names them)"
            if result.incomplete
            else ""
        )
        if not quiet:
            console.result(
                f"posectl sweep: {result.written} of {plan.runs} runs ({len(plan.points)} "
                f"points x {len(chosen.cases)} cases, {plan.engine} engine"
                f"{_one_by_one(result)}) in {ran.wall_time_s:.1f} s "
                f"on {ran.where}: {result.written / max(ran.wall_time_s, 1e-9):,.0f} runs/s; "
                f"{result.reached} reached; {len(result.aggregates)} points complete"
                f"{incomplete}; results in {out} "
                f"({', '.join(p.relative_to(out).as_posix() for p in written[:12])}"
                f"{', …' if len(written) > 12 else ''})"
            )
        if result.broken:  # the other runs went on; the tracebacks are in a report
            console.err.print(result.broken, markup=False)
        folder.check()  # a file that could not be written: one line, exit 2
        raise_internal(ran.error)  # a bug: its report here, one line, exit 3 (posectl.crash)
    if ran.interrupted:
        console.err.print(
            f"posectl: {ran.stopped_by}: {result.written} of {plan.runs} runs finished and "
            f"are written to {out}",
            markup=False,
        )
        return 130
    return 0 if all(a.reached == a.runs for a in result.aggregates) else 1


def _one_by_one(result: SweepResult) -> str:
    """ ", N of them one by one" where an engine sent runs it cannot take through
    ``posectl run``'s path (all of them on the runs engine: nothing to say)."""
    if result.plan.engine == "runs" or not result.one_by_one:
        return ""
    return f", {result.one_by_one} of them one by one"


class _Progress(ProgressLine):
    """A progress bar over the runs on stderr, with runs/s and the time left."""

    def __init__(self, total: int, quiet: bool) -> None:
        from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeRemainingColumn

        super().__init__(
            quiet,
            TextColumn("[bold]posectl sweep[/]"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("runs, {task.fields[rate]} runs/s, left"),
            TimeRemainingColumn(),
            total=total,
            rate="-",
        )
        self.total = total
        self.done = 0
        self.rate = 0.0
        self.began = time.perf_counter()

    def update(self, done: int) -> None:
        self.done = done
        self.rate = done / max(time.perf_counter() - self.began, 1e-9)
        self.show(completed=done, rate=f"{self.rate:,.0f}")

    def describe(self) -> str:
        left = (self.total - self.done) / self.rate if self.rate > 0 else float("nan")
        return (
            f"posectl sweep: {self.done}/{self.total} runs, {self.rate:,.0f} runs/s, "
            f"about {left:.0f} s left"
        )


def _print_plan(plan: SweepPlan, jobs: int | None, scheduler: str | None) -> None:
    """``--dry-run``: the plan, and its time estimated from a few runs timed here."""
    from ..evaluate.runs import capped_jobs
    from .plan import format_duration
    from .run import calibrate

    workers = 1 if scheduler else min(capped_jobs(jobs)[0], max(1, plan.chunk_count))
    timed = calibrate(plan)
    estimate = timed.estimate_s(plan, workers)
    where = (
        f"the Dask cluster at {scheduler}"
        if scheduler
        else f"{workers} local process" + ("es" if workers > 1 else "")
    )
    console.out.print(
        f"posectl sweep plan: {plan.size.describe()}; {plan.engine} engine, "
        f"{plan.chunk_count:,} chunks of up to {plan.chunk_runs:,} runs; about "
        f"{format_duration(estimate)} on {where}"
        + (
            f" (and {timed.start_up_s:.1f} s per worker to compile the loop, once)"
            if timed.start_up_s > 0.5
            else ""
        )
        + f", from {timed.runs:,} runs timed here",
        markup=False,
    )
