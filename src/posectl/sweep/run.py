"""A whole sweep as library calls: plan it (every check before anything runs), run it,
write its files.

Files in the results folder, besides ``runs.csv`` / ``runs.parquet``
(:mod:`posectl.sweep.sink`):

``points.csv``
    One row per point: its axis values, runs, reached, success rate, whether the
    gain check (:func:`posectl.run.config_warnings`) predicts trouble there, and p10,
    median and p90 of every metric of :data:`~posectl.sweep.sink.AGGREGATED`.
``best.csv``
    The ten best points: highest success rate, then lowest median time over the
    wheel bound, then lowest p90 position error.
``sweep.json``
    The command line, versions, axes, suite, engine, where it ran, the timings.
``heatmap-*.png`` / ``line-*.png``
    For two axes, maps of success rate and median time over the bound with the
    points the gain check predicts unstable hatched; for one axis, the median of each
    metric with its p10-p90 band (:mod:`posectl.sweep.figures`).
``report.html``
    All of it in one self-contained page (:mod:`posectl.sweep.report`).
``traces/point-P/CASE/``
    With ``--traces P``: the ``summary.json`` and ``trace.csv`` of each case at
    point P, from a ``posectl run`` of it.
"""

from __future__ import annotations

import csv
import json
import math
import platform
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Any

from .. import __version__
from ..bench.suites import Suite
from ..config import Config
from ..errors import ConfigError
from ..record.files import prepare_out_dir
from .axes import Axis, axis_points, parse_axes, point_config
from .execute import SweepRun, execute_sweep
from .plan import SweepPlan
from .sink import AGGREGATED, PointAggregate, ResultSink, parquet_available

__all__ = [
    "BEST_CSV",
    "POINTS_CSV",
    "SWEEP_JSON",
    "SweepResult",
    "best_points",
    "gain_check",
    "plan_sweep",
    "run_sweep",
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

_CHUNK_RUNS = {"runs": 32, "vector": 20_000, "mujoco-batch": 128}
"""Largest chunk per engine: a chunk of the runs engine takes about a second on
MuJoCo, one of the vectorized engine a few (docs/sweep.md)."""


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
) -> SweepPlan:
    """Check and plan a sweep: the axes, every point's configuration, the engine.

    Raises
    ------
    ConfigError
        A bad axis, a point whose configuration is not valid, a backend a sweep
        does not run on, an engine that does not fit the backend.
    """
    from ..bench.execute import default_jobs

    backend = base.run.backend
    if backend not in SWEEP_BACKENDS:
        raise ConfigError(
            f"--backend {backend}: a sweep runs on " + " or ".join(SWEEP_BACKENDS) + " (embedded "
            "simulators: thousands of runs; use posectl bench for CoppeliaSim)"
        )
    axes = parse_axes(grid, random, samples=samples)
    points = axis_points(axes, samples or 0, seed)
    for values in points:  # every point's configuration is checked before any run
        point_config(base, axes, values)
    chosen = _engine_for(backend, engine)
    runs = len(points) * len(suite.cases)
    workers = jobs or default_jobs()
    size = chunk_runs or max(1, min(_CHUNK_RUNS[chosen], math.ceil(runs / (4 * workers))))
    return SweepPlan(axes, points, suite, base, chosen, size)


def gain_check(plan: SweepPlan) -> list[list[str]]:
    """Per point, what the gain check (:func:`posectl.jobs.config_warnings`) predicts:
    one sentence per reason the settings are outside the safe range."""
    from ..backends import control_period
    from ..jobs import config_warnings

    configs = [point_config(plan.base, plan.axes, v) for v in plan.points]
    return [config_warnings(config, control_period(config)) for config in configs]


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


def versions() -> dict[str, str]:
    """The versions of Python and of the libraries that produced the results."""
    out = {"posectl": __version__, "python": platform.python_version()}
    for name in ("numpy", "numba", "mujoco", "matplotlib", "dask", "distributed", "pyarrow"):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            continue
    return out


def point_columns(axes: Sequence[Axis]) -> list[str]:
    """The columns of ``points.csv``."""
    columns = ["point", *(a.name for a in axes), "runs", "reached", "success_rate"]
    columns.append("predicted_unstable")
    for name in AGGREGATED:
        columns += [f"{name}_p10", f"{name}_median", f"{name}_p90"]
    return columns


def point_row(aggregate: PointAggregate, unstable: bool) -> list[Any]:
    """One row of ``points.csv``."""
    row: list[Any] = [aggregate.point, *aggregate.values, aggregate.runs, aggregate.reached]
    row += [aggregate.success_rate, unstable]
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

    with path.open("w", newline="", encoding="utf-8") as file:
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
    """

    plan: SweepPlan
    aggregates: list[PointAggregate]
    ran: SweepRun
    done: int
    files: list[Path]


def run_sweep(
    plan: SweepPlan,
    out: Path | str,
    *,
    jobs: int | None = None,
    scheduler: str | None = None,
    plots: bool = True,
    trace_points: Sequence[int] = (),
    command_line: str = "",
) -> SweepResult:
    """Run ``plan`` and write every file into ``out`` (see the module's description)."""
    folder = prepare_out_dir(Path(out))
    names = [case.name for case in plan.suite.cases]
    sink = ResultSink(folder, plan.axes, plan.points, names, parquet=parquet_available())
    ran = execute_sweep(plan, sink, jobs=jobs, scheduler=scheduler)
    aggregates = sink.finish()
    files = write_outputs(
        folder, plan, aggregates, ran, sink, command_line=command_line, plots=plots,
        trace_points=trace_points,
    )  # fmt: skip
    return SweepResult(plan, aggregates, ran, sink.done, files)


def write_outputs(
    out: Path,
    plan: SweepPlan,
    aggregates: list[PointAggregate],
    ran: SweepRun,
    sink: ResultSink,
    *,
    command_line: str,
    plots: bool = True,
    trace_points: Sequence[int] = (),
    warn: Callable[[str], None] | None = None,
) -> list[Path]:
    """Write points.csv, best.csv, sweep.json, the figures, report.html and the traces
    asked for; the files written (``runs.csv`` first)."""
    files = [out / "runs.csv"] + ([sink.parquet_path] if sink.parquet_path else [])
    checks = gain_check(plan)
    unstable = [bool(c) for c in checks]
    rows = [point_row(a, unstable[a.point]) for a in aggregates]
    _write_csv(out / POINTS_CSV, point_columns(plan.axes), rows)
    best = best_points(aggregates)
    _write_csv(
        out / BEST_CSV, point_columns(plan.axes), [point_row(a, unstable[a.point]) for a in best]
    )
    files += [out / POINTS_CSV, out / BEST_CSV]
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
        "interrupted": ran.interrupted,
        "where": ran.where,
        "workers": sorted(sink.workers),
        "chunk_runs": plan.chunk_runs,
        "chunks": plan.chunk_count,
        "wall_time_s": ran.wall_time_s,
        "runs_per_s": sink.done / ran.wall_time_s if ran.wall_time_s > 0 else None,
        "robot_steps": sink.robot_steps,
        "chunk_compute_s": sink.compute_s,
        "gain_check": sorted({w for c in checks for w in c}),
        "configuration": plan.base.to_dict(),
    }
    (out / SWEEP_JSON).write_text(json.dumps(_json_ready(info), indent=2) + "\n", encoding="utf-8")
    files.append(out / SWEEP_JSON)
    figures: list[Path] = []
    if plots and aggregates:
        from .figures import write_figures

        try:
            figures = write_figures(out, plan, aggregates, unstable)
        except Exception as exc:  # the numbers matter more than the pictures
            if warn is not None:
                warn(f"figures not written: {type(exc).__name__}: {exc}")
    files += figures
    from .report import write_report

    files.append(write_report(out, plan, aggregates, best, unstable, info, figures))
    if trace_points:
        files.append(write_traces(out, plan, trace_points))
    return files


def write_traces(out: Path, plan: SweepPlan, points: Sequence[int]) -> Path:
    """``summary.json`` and ``trace.csv`` of every case at each of ``points``, each
    from a ``posectl run`` of it, under ``out/traces/point-P/CASE/``."""
    from ..bench.execute import CaseTask, case_config, run_case

    folder = out / "traces"
    for point in sorted(set(points)):
        config = point_config(plan.base, plan.axes, plan.points[point])
        for case in plan.suite.cases:
            run_case(CaseTask(point, f"point-{point}", case, case_config(config, case), folder))
    return folder
