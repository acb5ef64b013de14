"""Where a sweep's results go while it runs: per-run rows streamed to disk in run
order, and the aggregates of each point taken as soon as its runs are all in.

Chunks may finish in any order (processes, a cluster); the sink writes them in run
order, keeping at most the chunks that finished early, so the files are the same
whatever ran where, and memory stays bounded by the chunks in flight, not by the
number of runs. :meth:`ResultSink.finish` writes what finished early too (a sweep
that was interrupted keeps every run that completed) and aggregates the points
left, partial or not.

The streamed files are written under temporary names (``.runs.posectl-tmp-PID.csv``)
and renamed to their final names by :meth:`ResultSink.finish`, which the command
calls also when Ctrl-C ended the sweep: a folder never holds a ``runs.csv`` that
looks complete and is not, and the files are listed in the folder's manifest like
every other result file (docs/results.md). A write that fails while streaming (a
full disk) stops the streaming; the file is then counted as missing, not renamed.

``runs.csv`` (and ``runs.parquet`` where pyarrow is installed)
    One row per run: ``run``, ``point``, the axis values, ``case``, then every
    column of :data:`~posectl.sweep.columns.RUN_COLUMNS`; an empty CSV cell is a
    metric not defined for that run (time to goal of a run that did not reach).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np
from numpy.typing import NDArray

from ..control.guard import ControllerError
from ..evaluate.metrics import MACHINE_DEPENDENT, METRICS
from ..record.outdir import ResultFiles, os_cause, temp_path
from .axes import Axis
from .chunks import RUN_COLUMNS, ChunkResult

__all__ = [
    "AGGREGATED",
    "RUNS_CSV",
    "RUNS_PARQUET",
    "PointAggregate",
    "ResultSink",
    "aggregate_point",
    "parquet_available",
    "run_header",
]

RUNS_CSV, RUNS_PARQUET = "runs.csv", "runs.parquet"

AGGREGATED: tuple[str, ...] = tuple(m.name for m in METRICS if m.name not in MACHINE_DEPENDENT)
"""The metrics aggregated per point (p10, median, p90): the bench's, without the
wall-clock ones."""

ERRORS_KEPT = 20
"""Distinct controller errors kept for the report (the count is of all of them)."""

PERCENTILES = (10.0, 50.0, 90.0)


@dataclass(frozen=True)
class PointAggregate:
    """The aggregates of one point.

    Attributes
    ----------
    point : int
        The point's index.
    values : tuple of float
        Its axis values.
    runs : int
        Runs that finished (all the cases, unless the sweep was interrupted).
    reached : int
        Runs that reached the goal.
    reasons : dict of str to int
        End reasons and how often.
    stats : dict of str to (float, float, float)
        Per metric of :data:`AGGREGATED`: p10, median, p90 over the runs that define
        it (NaN when none does).
    """

    point: int
    values: tuple[float, ...]
    runs: int
    reached: int
    reasons: dict[str, int]
    stats: dict[str, tuple[float, float, float]]

    @property
    def success_rate(self) -> float:
        """Share of the runs that reached, 0 to 1 (NaN without runs)."""
        return self.reached / self.runs if self.runs else math.nan


def _percentiles(values: NDArray[np.float64]) -> tuple[float, float, float]:
    finite = values[np.isfinite(values)]
    if not len(finite):
        return (math.nan, math.nan, math.nan)
    p10, p50, p90 = np.percentile(finite, PERCENTILES)
    return float(p10), float(p50), float(p90)


def aggregate_point(
    point: int, values: Sequence[float], columns: dict[str, NDArray[np.generic]]
) -> PointAggregate:
    """The aggregates of one point from the metric columns of its runs."""
    reasons, counts = np.unique(columns["reason"].astype(str), return_counts=True)
    return PointAggregate(
        point=point,
        values=tuple(float(v) for v in values),
        runs=len(columns["reason"]),
        reached=int(np.count_nonzero(columns["reached"])),
        reasons={str(r): int(c) for r, c in zip(reasons, counts, strict=True)},
        stats={name: _percentiles(np.asarray(columns[name], dtype=float)) for name in AGGREGATED},
    )


def run_header(axes: Sequence[Axis]) -> list[str]:
    """The columns of ``runs.csv``."""
    return ["run", "point", *(axis.name for axis in axes), "case", *(n for n, _ in RUN_COLUMNS)]


def _cells(values: NDArray[np.generic]) -> list[Any]:
    """One column as CSV cells: floats exactly (repr), "" where not finite; true/false."""
    if values.dtype == np.bool_:
        flags: list[Any] = np.where(values, "true", "false").tolist()
        return flags
    if values.dtype.kind == "f":
        cells = list(map(repr, values.tolist()))
        for index in np.flatnonzero(~np.isfinite(values)):
            cells[index] = ""
        return cells
    plain: list[Any] = values.tolist()
    return plain


class ResultSink:
    """Collects chunk results in any order; writes and aggregates them in run order.

    Parameters
    ----------
    files : ResultFiles
        The results folder's files (its :class:`~posectl.record.outdir.OutputFolder`,
        claimed): the streamed files are counted there when :meth:`finish` renames
        them.
    axes : sequence of Axis
        The sweep's axes.
    points : ndarray, shape (P, len(axes))
        Their values at each point.
    case_names : sequence of str
        The suite's case names, in order.
    parquet : bool
        Also write ``runs.parquet`` (needs pyarrow).
    """

    def __init__(
        self,
        files: ResultFiles,
        axes: Sequence[Axis],
        points: NDArray[np.float64],
        case_names: Sequence[str],
        *,
        parquet: bool,
    ) -> None:
        self.axes = tuple(axes)
        self.points = points
        self.case_names = np.array(case_names, dtype=object)
        self.aggregates: list[PointAggregate] = []
        self.done = 0
        self.robot_steps = 0
        self.one_by_one = 0  # runs that went one by one (posectl run's path)
        self.broken = 0  # runs that ended with controller-error
        self.errors: list[tuple[str, ControllerError]] = []  # for the report, a few
        self.compute_s = 0.0
        self.workers: set[str] = set()
        self._next = 0  # the first run not yet written
        self._early: dict[int, ChunkResult] = {}
        self._open: list[tuple[NDArray[np.int64], dict[str, NDArray[np.generic]]]] = []
        self.files = files
        files.prepare()  # an earlier result being replaced goes before the streaming starts
        files.folder.mkdir(parents=True, exist_ok=True)
        self._streamed = temp_path(files.folder / RUNS_CSV)
        self._broken: dict[str, str] = {}  # streamed file: why it stopped
        self._file: IO[str] = self._streamed.open("w", newline="", encoding="utf-8")
        self._csv = csv.writer(self._file)
        self._csv.writerow(run_header(self.axes))
        self._parquet: Any = None
        self._parquet_streamed = temp_path(files.folder / RUNS_PARQUET) if parquet else None
        self.parquet_path: Path | None = None  # set when runs.parquet is written

    def add(self, result: ChunkResult) -> None:
        """Take one chunk's result; write it, and any that wait for it, in order."""
        self.done += result.stop - result.start
        self.robot_steps += result.robot_steps
        self.one_by_one += result.one_by_one
        self.broken += result.broken
        self.errors.extend(result.errors[: max(0, ERRORS_KEPT - len(self.errors))])
        self.compute_s += result.elapsed_s
        self.workers.add(result.worker)
        self._early[result.start] = result
        while self._next in self._early:
            chunk = self._early.pop(self._next)
            self._write(chunk)
            self._next = chunk.stop
        self._stream(RUNS_CSV, self._file.flush)  # what finished is on disk
        self._aggregate(complete_before=self._next)

    def finish(self) -> list[PointAggregate]:
        """Write the chunks that finished early, aggregate every point left, close the
        files; the aggregates of every point with a finished run, in point order."""
        for start in sorted(self._early):
            self._write(self._early.pop(start))
        self._aggregate(complete_before=None)
        self._stream(RUNS_CSV, self._file.close)
        self._keep(RUNS_CSV, self._streamed)
        if self._parquet is not None:
            self._stream(RUNS_PARQUET, self._parquet.close)
        began = self._parquet is not None or RUNS_PARQUET in self._broken  # no run: no file
        if began and self._keep(RUNS_PARQUET, self._parquet_streamed):
            self.parquet_path = self.files.folder / RUNS_PARQUET
        self.aggregates.sort(key=lambda a: a.point)
        return self.aggregates

    def _stream(self, name: str, write: Any, *args: Any) -> None:
        """``write(*args)`` on the streamed file ``name``, unless it failed before; a
        failure stops that file (the sweep goes on: the aggregates still count)."""
        if name in self._broken:
            return
        try:
            write(*args)
        except Exception as exc:
            self._broken[name] = os_cause(exc)

    def _keep(self, name: str, streamed: Path | None) -> bool:
        """Rename the complete streamed file to ``name`` (listed in the manifest); or
        count it missing when its streaming failed. True when it was kept."""
        path = self.files.folder / name
        if name in self._broken or streamed is None:
            if streamed is not None:
                streamed.unlink(missing_ok=True)
            self.files.fail(path, self._broken.get(name, "not written"))
            return False
        return self.files.attempt(name, lambda temp: streamed.replace(temp))

    def _write(self, chunk: ChunkResult) -> None:
        runs = np.arange(chunk.start, chunk.stop)
        cases = len(self.case_names)
        points = runs // cases
        table: dict[str, NDArray[np.generic]] = {"run": runs, "point": points}
        for i, axis in enumerate(self.axes):
            table[axis.name] = self.points[points, i]
        table["case"] = self.case_names[runs % cases]
        table.update({name: chunk.columns[name] for name, _ in RUN_COLUMNS})
        rows = zip(*(_cells(values) for values in table.values()), strict=True)
        self._stream(RUNS_CSV, self._csv.writerows, rows)
        if self._parquet_streamed is not None:
            self._stream(RUNS_PARQUET, self._write_parquet, table)
        self._open.append((points, chunk.columns))

    def _write_parquet(self, table: dict[str, NDArray[np.generic]]) -> None:
        import pyarrow as pa
        import pyarrow.parquet as pq

        batch = pa.table(
            {
                name: pa.array(values.tolist() if values.dtype == object else values)
                for name, values in table.items()
            }
        )
        if self._parquet is None:
            self._parquet = pq.ParquetWriter(self._parquet_streamed, batch.schema)
        self._parquet.write_table(batch)

    def _aggregate(self, complete_before: int | None) -> None:
        """Aggregate the points all of whose runs are written (every point written when
        ``complete_before`` is None) and forget their rows."""
        if not self._open:
            return
        points = np.concatenate([p for p, _ in self._open])
        columns = {
            name: np.concatenate([c[name] for _, c in self._open]) for name, _ in RUN_COLUMNS
        }
        cases = len(self.case_names)
        limit = points.max() + 1 if complete_before is None else complete_before // cases
        order = np.argsort(points, kind="stable")
        points = points[order]
        columns = {name: values[order] for name, values in columns.items()}
        bounds = np.searchsorted(points, np.arange(points[0], limit + 1))
        for offset, point in enumerate(range(int(points[0]), int(limit))):
            low, high = bounds[offset], bounds[offset + 1]
            if high > low:
                part = {name: values[low:high] for name, values in columns.items()}
                self.aggregates.append(aggregate_point(point, self.points[point], part))
        keep = points >= limit
        left = {name: values[keep] for name, values in columns.items()}
        self._open = [(points[keep], left)] if keep.any() else []


def parquet_available() -> bool:
    """True when pyarrow is installed (``runs.parquet`` is then written too)."""
    import importlib.util

    return importlib.util.find_spec("pyarrow") is not None
