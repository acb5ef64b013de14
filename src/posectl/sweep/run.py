"""A whole sweep as library calls: plan it (every check before anything runs), run it,
write its files.

Files in the results folder, besides ``runs.csv`` / ``runs.parquet``
(:mod:`posectl.sweep.sink`):

``points.csv``
    One row per point: its axis values, runs, reached, success rate, whether the
    gain check (:func:`posectl.jobs.config_warnings`) predicts trouble there and which
    (``predicted_regime``: ``spiral``, ``orbit``, ``other`` or empty;
    :mod:`posectl.sweep.predicted`), and p10, median and p90 of every metric of
    :data:`~posectl.sweep.sink.AGGREGATED`.
``best.csv``
    The ten best points: highest success rate, then lowest median time over the
    wheel bound, then lowest p90 position error.
``sweep.json``
    The command line, versions, axes, suite, engine, where it ran, the timings.
``heatmap-*.png`` / ``line-*.png``
    For two axes, maps of success rate, median time over the bound and p90 path over
    the straight line, with the regimes the gain check predicts hatched; for one
    axis, the median of each metric with its p10-p90 band (:mod:`posectl.sweep.figures`).
``report.html``
    All of it in one self-contained page (:mod:`posectl.sweep.report`).
``traces/point-P/CASE/``
    With ``--traces P``: the ``summary.json`` and ``trace.csv`` of each case at
    point P, from a ``posectl run`` of it.

Every file is written atomically (a temporary name, renamed when complete) and listed
in the folder's manifest; the folder is claimed before any run
(:class:`~posectl.record.outdir.OutputFolder`, docs/results.md). A file that cannot
be written is counted missing (:meth:`ResultFiles.check` raises the one-line error).
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..config import Config
from ..crash import describe
from ..errors import ConfigError
from ..evaluate.suites import Suite
from ..record.outdir import ResultFiles
from ..version import versions
from .axes import Axis, parse_axes, point_config, point_count
from .execute import SweepRun
from .plan import TYPICAL_RUN_S, PlanSize, SweepPlan, format_bytes
from .points import Points
from .predicted import Regimes, measured_against_predicted, predicted_regime
from .sink import AGGREGATED, PointAggregate, ResultSink

__all__ = [
    "BEST_CSV",
    "MAX_RUNS",
    "POINTS_CSV",
    "SWEEP_JSON",
    "SweepResult",
    "best_points",
    "calibrate",
    "check_disk",
    "check_points",
    "gain_check",
    "plan_sweep",
    "predicted_regimes",
    "versions",
    "write_outputs",
]

POINTS_CSV, BEST_CSV, SWEEP_JSON = "points.csv", "best.csv", "sweep.json"


def _json_ready(value: Any) -> Any:
    """JSON has no NaN or infinity: null for them."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _json_ready(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_ready(v) for v in value]
    return value


SWEEP_BACKENDS = ("kinematic", "mujoco")

_CHUNK_RUNS = {"runs": 32, "vector": 10_000, "mujoco-batch": 128}
"""Largest chunk per engine: a chunk of the runs engine takes about a second on
MuJoCo, one of the vectorized engine about one (docs/sweep.md); this process writes
a chunk's rows with signals held, a second or less."""


COMPILED_CHUNK_S = 0.25
"""A chunk's typical time on the vector engine in this process (``--jobs 1``), s: a
signal is acted on only between two compiled loops, so chunks are cut this short
(:data:`~posectl.sweep.plan.TYPICAL_RUN_S` a run). Worker processes are killed at
once, whatever their chunks."""


AVAILABLE_ENGINES = ("runs", "vector", "mujoco-batch")
"""The engines this build has (the vectorized and the MuJoCo batch engine come with
the N-robot controller contract)."""


def _engine_for(backend: str, asked: str) -> str:
    if asked == "auto":
        preferred = {"kinematic": "vector", "mujoco": "mujoco-batch"}[backend]
        return preferred if preferred in AVAILABLE_ENGINES else "runs"
    wanted = {"vector": "kinematic", "mujoco-batch": "mujoco"}.get(asked)
    if wanted is not None and backend != wanted:
        raise ConfigError(f"--engine {asked}: runs on --backend {wanted}, not {backend}")
    if asked not in AVAILABLE_ENGINES:
        raise ConfigError(
            f"--engine {asked}: not in this build; expected one of " + ", ".join(AVAILABLE_ENGINES)
        )
    return asked


MAX_RUNS = 10_000_000
"""The most runs a sweep may plan by default (``--max-runs``): a larger one is refused
with its size before any point is made (10⁹ runs would take 22 GB to plan, half a day
to run and 400 GB of runs files)."""

_CALIBRATION_RUNS = {"vector": (256, 2048), "mujoco-batch": (8,), "runs": (4,)}
"""Runs timed by :func:`calibrate` on each engine (a fraction of a second's work): the
vector engine twice, to tell its cost per chunk from its cost per run."""


@dataclass(frozen=True)
class Calibration:
    """What :func:`calibrate` timed: ``runs`` runs; ``per_run_s`` and ``per_chunk_s``
    the costs of a run and of a chunk (s); ``start_up_s`` a worker's one-off start-up
    (compiling the vector loop)."""

    runs: int
    per_run_s: float
    per_chunk_s: float
    start_up_s: float

    def estimate_s(self, plan: SweepPlan, workers: int) -> float:
        """The plan's wall time on ``workers`` workers, s (start-up not included)."""
        work = plan.runs * self.per_run_s + plan.chunk_count * self.per_chunk_s
        return work / max(1, workers)


def calibrate(plan: SweepPlan) -> Calibration:
    """Time the plan's first runs here, on its engine (:data:`_CALIBRATION_RUNS`)."""
    import dataclasses
    import time

    from .chunks import run_chunk

    def timed(runs: int) -> float:
        sample = dataclasses.replace(plan, chunk_runs=runs)
        began = time.perf_counter()
        run_chunk(next(iter(sample.chunks())))
        return time.perf_counter() - began

    sizes = [min(plan.runs, n) for n in _CALIBRATION_RUNS[plan.engine]]
    if not plan.runs:
        return Calibration(0, 0.0, 0.0, 0.0)
    if len(sizes) == 1 or sizes[0] == sizes[-1]:
        return Calibration(sizes[0], timed(sizes[0]) / sizes[0], 0.0, 0.0)
    first = timed(sizes[0])  # compiles the loop
    small, large = timed(sizes[0]), timed(sizes[1])
    per_run = max(0.0, (large - small) / (sizes[1] - sizes[0]))
    per_chunk = max(0.0, small - per_run * sizes[0])
    return Calibration(sizes[0] + 2 * sizes[1], per_run, per_chunk, max(0.0, first - small))


def check_disk(folder: Path, size: PlanSize) -> None:
    """Refuse a sweep whose runs files would not fit on the disk of ``folder`` (or of
    its nearest existing parent), with both sizes in one line."""
    import shutil

    where = folder.resolve()
    while not where.exists() and where != where.parent:
        where = where.parent
    free = shutil.disk_usage(where).free
    if size.disk_bytes > free:
        raise ConfigError(
            f"the sweep is {size.describe()}: more than the {format_bytes(free)} free on "
            f"{str(where)!r}; narrow the axes or the suite, or free the disk"
        )


def plan_sweep(
    base: Config,
    suite: Suite,
    *,
    grid: Sequence[str] = (),
    random: Sequence[str] = (),
    samples: int | None = None,
    seed: int = 0,
    engine: str = "auto",
    chunk_runs: int | None = None,
    jobs: int | None = None,
    max_runs: int = MAX_RUNS,
) -> SweepPlan:
    """Check and plan a sweep: its size (refused above ``max_runs`` runs before any
    point is made), the axes, every point's configuration, the engine.

    Raises
    ------
    ConfigError
        A bad axis, a sweep of more than ``max_runs`` runs, a point whose
        configuration is not valid, a backend a sweep does not run on, an engine that
        does not fit the backend.
    """
    from ..evaluate.runs import capped_jobs, case_config

    backend = base.run.backend
    if backend not in SWEEP_BACKENDS:
        raise ConfigError(
            f"--backend {backend}: a sweep runs on " + " or ".join(SWEEP_BACKENDS) + " (embedded "
            "simulators: thousands of runs; use posectl bench for CoppeliaSim)"
        )
    axes = parse_axes(grid, random, samples=samples)
    chosen = _engine_for(backend, engine)
    workers = capped_jobs(jobs)[0]
    run_s = TYPICAL_RUN_S.get((chosen, backend), 0.0)
    size = PlanSize(point_count(axes, samples or 0), len(suite.cases), run_s, workers)
    if size.runs > max_runs:
        raise ConfigError(
            f"the sweep is {size.describe()}: more than --max-runs {max_runs:,}; narrow the "
            f"axes or the suite, or give --max-runs {size.runs}"
        )
    points = Points(axes, samples or 0, seed)
    for case in suite.cases:  # each case's poses checked as run and bench check them
        case_config(base, case)
    check_points(base, points)
    largest = _CHUNK_RUNS[chosen]
    if chosen == "vector" and workers == 1:  # Ctrl-C waits for the compiled loop: short chunks
        largest = min(largest, max(1, round(COMPILED_CHUNK_S / run_s)))
    per_chunk = chunk_runs or max(1, min(largest, math.ceil(size.runs / (4 * workers))))
    return SweepPlan(axes, points, suite, base, chosen, per_chunk)


_BUDGET_FREE = ("control",)
"""Sections the step budget does not read (:func:`posectl.guards.check_step_budget`:
``[run]`` time limit and step cap, and the backend's control period)."""


def check_points(base: Config, points: Points) -> None:
    """Check every point's whole configuration as run checks it, walking the points a
    block at a time (memory flat in their number).

    Each setting's bounds hold at every point: an axis checks its FIRST and LAST,
    and its values stay between them (:func:`~posectl.sweep.axes.parse_axis`). Left is
    the step budget, across settings; it reads no ``[control]`` setting, so it is
    checked once for every combination of the other axes' values: once for a map of
    gains, per combination of their grid values where only grid axes set the time
    limit or the period, else per distinct one in each block of points.
    """
    from ..backends import control_period
    from ..guards import check_step_budget

    axes = points.axes
    budget = [i for i, a in enumerate(axes) if not {s for s, _ in a.places} <= {*_BUDGET_FREE}]
    chosen = [axes[i] for i in budget]
    if not any(a.random for a in chosen):  # the grid of those axes alone, each row once
        blocks = Points(chosen).blocks()
    else:
        blocks = (np.unique(block[:, budget], axis=0) for block in points.blocks())
    for block in blocks:
        for values in block.tolist():
            config = point_config(base, chosen, values)
            label = ", ".join(f"{a.name} = {v:g}" for a, v in zip(chosen, values, strict=True))
            check_step_budget(config, control_period(config), f"the sweep's point {label}: ")


def gain_check(plan: SweepPlan) -> list[list[str]]:
    """Per point, what the gain check (:func:`posectl.jobs.config_warnings`) predicts:
    one sentence per reason the settings are outside the safe range (every point of
    the plan: :func:`measured_regimes` takes those measured only)."""
    return list(measured_regimes(plan, range(len(plan.points))).checks.values())


def predicted_regimes(plan: SweepPlan, checks: Sequence[Sequence[str]]) -> list[str]:
    """Per point, the regime the gain check predicts (:func:`predicted_regime`) from
    its sentences ``checks`` (:func:`gain_check`)."""
    return [
        predicted_regime(point_config(plan.base, plan.axes, plan.points[p]), check)
        for p, check in zip(range(len(plan.points)), checks, strict=True)
    ]


@dataclass(frozen=True)
class Predicted:
    """What the gain check says at the points measured: ``checks`` its sentences per
    point (``{point: sentences}``), ``regimes`` the predicted regime of every point
    of the plan (:data:`NO_WARNING` at those not measured)."""

    checks: dict[int, list[str]]
    regimes: Regimes


def measured_regimes(plan: SweepPlan, points: Sequence[int]) -> Predicted:
    """The gain check at each of ``points`` (one configuration each), and the regimes."""
    from ..backends import control_period
    from ..jobs import config_warnings

    checks: dict[int, list[str]] = {}
    regimes = Regimes(len(plan.points))
    for point in points:
        config = point_config(plan.base, plan.axes, plan.points[point])
        checks[point] = config_warnings(config, control_period(config))
        regimes.known[point] = predicted_regime(config, checks[point])
    return Predicted(checks, regimes)


def best_points(aggregates: Sequence[PointAggregate], count: int = 10) -> list[PointAggregate]:
    """The ``count`` best points: highest success rate, then lowest median time over the
    wheel bound, then lowest p90 position error (NaN last)."""

    def key(a: PointAggregate) -> tuple[float, float, float]:
        time_ratio = a.stats["time_over_bound"][1]
        error = a.stats["position_error_m"][2]
        return (
            -a.success_rate if math.isfinite(a.success_rate) else 1.0,
            time_ratio if math.isfinite(time_ratio) else math.inf,
            error if math.isfinite(error) else math.inf,
        )

    return sorted(aggregates, key=key)[:count]


def point_columns(axes: Sequence[Axis]) -> list[str]:
    """The columns of ``points.csv``."""
    columns = ["point", *(a.name for a in axes), "runs", "reached", "success_rate"]
    columns += ["predicted_unstable", "predicted_regime"]
    for name in AGGREGATED:
        columns += [f"{name}_p10", f"{name}_median", f"{name}_p90"]
    return columns


def point_row(aggregate: PointAggregate, unstable: bool, regime: str = "") -> list[Any]:
    """One row of ``points.csv``."""
    row: list[Any] = [aggregate.point, *aggregate.values, aggregate.runs, aggregate.reached]
    row += [aggregate.success_rate, unstable, regime]
    for name in AGGREGATED:
        row += list(aggregate.stats[name])
    return row


def _write_csv(path: Path, header: list[str], rows: list[list[Any]]) -> None:
    def cell(value: Any) -> Any:
        if isinstance(value, bool):
            return "true" if value else "false"
        if isinstance(value, float):
            return "" if not math.isfinite(value) else repr(value)
        return value

    with path.open("w", newline="", encoding="utf-8") as file:  # a temporary name
        writer = csv.writer(file)
        writer.writerow(header)
        writer.writerows([[cell(v) for v in row] for row in rows])


@dataclass(frozen=True)
class SweepResult:
    """A finished (or interrupted) sweep.

    Attributes
    ----------
    plan : SweepPlan
        What was asked.
    aggregates : list of PointAggregate
        Per point with a finished run, in point order.
    ran : SweepRun
        Where and how long.
    done : int
        Runs finished.
    files : list of Path
        What was written.
    regimes : sequence of str
        Per point, what the gain check predicts (:mod:`posectl.sweep.predicted`;
        :class:`~posectl.sweep.predicted.Regimes`: held at the points measured only).
    one_by_one : int
        Runs an engine sent through ``posectl run``'s path (it cannot take them).
    broken : str
        The line that says how many runs ended with ``controller-error`` and where their
        tracebacks are (:func:`posectl.crash.broken_runs`); "" when none did.
    written, reached : int
        Runs written to the runs files, and how many of them reached.
    incomplete : list of int
        Points with some runs in, not all: not aggregated (their runs are in the runs
        files; ``sweep.json`` names them).

    In a notebook the result shows itself (``_repr_html_``): runs, reached, success
    rate, the best settings, the prediction against the measurement, and the maps or
    lines that were drawn.
    """

    plan: SweepPlan
    aggregates: list[PointAggregate]
    ran: SweepRun
    done: int
    files: list[Path]
    regimes: Sequence[str] = field(default_factory=list)
    one_by_one: int = 0
    broken: str = ""
    written: int = 0
    reached: int = 0
    incomplete: list[int] = field(default_factory=list)

    def _repr_html_(self) -> str:
        """How a notebook shows the sweep (:func:`posectl.sweep.report.sweep_html`)."""
        from .report import sweep_html

        best = best_points(self.aggregates, 5)
        return sweep_html(
            self.plan, self.aggregates, best, self.regimes, self.ran, self.done, self.files
        )


def write_outputs(
    files: ResultFiles,
    plan: SweepPlan,
    aggregates: list[PointAggregate],
    ran: SweepRun,
    sink: ResultSink,
    *,
    command_line: str,
    plots: bool = True,
    trace_points: Sequence[int] = (),
    predicted: Predicted | None = None,
    progress: Callable[[str], None] | None = None,
) -> list[Path]:
    """Write points.csv, best.csv, sweep.json, the figures, report.html and the traces
    asked for into ``files`` (each atomically; one that fails is counted missing
    there); the files written (``runs.csv`` first). ``predicted``: the gain check at
    the aggregated points (:func:`measured_regimes`) where the caller has it; ``progress``
    is told what is being written, step by step. Only the points whose runs are all
    in are aggregated; ``sweep.json`` names the others (``incomplete_points``), whose
    runs stay in the runs files. Figures of more points than they can show are
    skipped, with the reason in ``sweep.json`` (:func:`~posectl.sweep.plan.figures_skipped`)."""
    done = [a.point for a in aggregates]  # the gain check of the points measured only
    say = (lambda _: None) if progress is None else progress
    say(f"gain check of {len(done):,} points")
    predicted = measured_regimes(plan, done) if predicted is None else predicted
    regimes = predicted.regimes
    unstable = {p: bool(predicted.checks[p]) for p in done}
    header = point_columns(plan.axes)
    say(f"writing {POINTS_CSV}")
    rows = [point_row(a, unstable[a.point], regimes[a.point]) for a in aggregates]
    files.attempt(POINTS_CSV, lambda temp: _write_csv(temp, header, rows))
    best = best_points(aggregates)
    best_rows = [point_row(a, unstable[a.point], regimes[a.point]) for a in best]
    files.attempt(BEST_CSV, lambda temp: _write_csv(temp, header, best_rows))
    incomplete = sorted(sink.incomplete)
    from .plan import figures_skipped

    skipped = figures_skipped(plan) if plots and aggregates else ""
    info = {
        "command": command_line,
        "versions": versions(),
        "backend": plan.base.run.backend,
        "engine": plan.engine,
        "axes": [
            {"name": a.name, "setting": f"{a.section}.{a.key}", "spec": a.spec, "unit": a.unit}
            for a in plan.axes
        ],
        "suite": plan.suite.name,
        "points": len(plan.points),
        "cases": len(plan.suite.cases),
        "runs": plan.runs,
        "runs_done": sink.done,
        "runs_written": sink.written,
        "runs_reached": sink.reached,
        "points_complete": len(aggregates),
        "incomplete_points": incomplete,
        "runs_of_incomplete_points": (
            f"{sink.written - len(aggregates) * len(plan.suite.cases)} runs of "
            f"{len(incomplete)} incomplete points are in runs.csv and runs.parquet, "
            "not in points.csv"
            if incomplete
            else ""
        ),
        "interrupted": ran.interrupted,
        "internal_error": None if ran.error is None else describe(ran.error),
        "where": ran.where,
        "workers": sorted(sink.workers),
        "chunk_runs": plan.chunk_runs,
        "chunks": plan.chunk_count,
        "wall_time_s": ran.wall_time_s,
        "runs_per_s": sink.done / ran.wall_time_s if ran.wall_time_s > 0 else None,
        "robot_steps": sink.robot_steps,
        "runs_one_by_one": sink.one_by_one,
        "chunk_compute_s": sink.compute_s,
        "gain_check": sorted({w for c in predicted.checks.values() for w in c}),
        "measured_against_predicted": measured_against_predicted(aggregates, regimes),
        "figures_skipped": skipped,
        "configuration": plan.base.to_dict(),
    }
    files.text(SWEEP_JSON, json.dumps(_json_ready(info), indent=2) + "\n")
    figures: list[Path] = []
    if plots and aggregates and not skipped:
        from .figures import write_figures

        say("drawing the figures")
        figures = write_figures(files, plan, aggregates, regimes)
    from .report import write_report

    say("writing report.html")
    write_report(files, plan, aggregates, best, regimes, info, figures)
    if trace_points:
        write_traces(files, plan, trace_points)
    return list(files.written)


def write_traces(files: ResultFiles, plan: SweepPlan, points: Sequence[int]) -> Path:
    """``summary.json`` and ``trace.csv`` of every case at each of ``points``, each
    from a ``posectl run`` of it, under ``traces/point-P/CASE/`` of ``files``'s
    folder (each file atomically, counted in ``files``)."""
    from ..evaluate.runs import CaseTask, case_config, run_case, unique_safe_names

    folder = files.folder / "traces"
    files.prepare()
    case_dirs = unique_safe_names([case.name for case in plan.suite.cases])
    for point in sorted(set(points)):
        config = point_config(plan.base, plan.axes, plan.points[point])
        for case, case_dir in zip(plan.suite.cases, case_dirs, strict=True):
            where = folder / f"point-{point}" / case_dir
            result = run_case(
                CaseTask(point, f"point-{point}", case, case_config(config, case), where)
            )
            files.record(result.files)
            for path, cause in result.missing:
                files.fail(path, cause)
    return folder
