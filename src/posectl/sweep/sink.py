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

Both files are written by columnar writers, a chunk at a time (:mod:`posectl.sweep.
columnar`): pyarrow's CSV and Parquet writers, or NumPy's formatting of whole columns
where pyarrow is not installed. A chunk goes into both files, its runs counted, with
Ctrl-C and SIGTERM held off (:func:`posectl.sweep.columnar.signals_held`): an
interrupt lands between chunks, so both files always hold the same runs.

A point is aggregated only when all its runs are in; an interrupted sweep's runs of
points left incomplete stay in the runs files (they finished), are named in
:attr:`ResultSink.incomplete` (``sweep.json``), and are in no aggregate.

``runs.csv`` (and ``runs.parquet`` where pyarrow is installed)
    One row per run: ``run``, ``point``, the axis values, ``case``, then every
    column of :data:`~posectl.sweep.columns.RUN_COLUMNS`; an empty CSV cell is a
    metric not defined for that run (time to goal of a run that did not reach).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ..control.guard import ControllerError
from ..evaluate.metrics import MACHINE_DEPENDENT, METRICS
from ..evaluate.stats import finite_percentiles, success_rate
from ..record.outdir import ResultFiles, temp_path
from .axes import Axis
from .chunks import RUN_COLUMNS, ChunkResult
from .columnar import RunsWriter, signals_held
from .points import Points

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
"""The statistics of each metric per point (:attr:`PointAggregate.stats`)."""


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
        return success_rate(self.reached, self.runs)


def aggregate_points(
    first: int, values: NDArray[np.float64], columns: dict[str, NDArray[np.generic]]
) -> list[PointAggregate]:
    """The aggregates of points ``first``, ``first + 1``, ... (their axis values the rows
    of ``values``) from the metric columns of all their runs, point after point, each
    point the same number of runs."""
    points = len(values)
    if not points:
        return []
    runs = len(columns["reason"]) // points
    reached = np.count_nonzero(np.asarray(columns["reached"]).reshape(points, runs), axis=1)
    reasons = np.asarray(columns["reason"]).astype(str).reshape(points, runs)
    stats = {
        name: finite_percentiles(
            np.asarray(columns[name], dtype=float).reshape(points, runs), PERCENTILES
        )
        for name in AGGREGATED
    }
    named, inverse = np.unique(reasons, return_inverse=True)  # every point's at once
    codes = inverse.reshape(points, runs)
    tallies = np.stack([np.count_nonzero(codes == k, axis=1) for k in range(len(named))], 1)
    names = [str(name) for name in named]
    counted, listed = tallies.tolist(), {name: s.tolist() for name, s in stats.items()}
    rows, reached_of = values.tolist(), reached.tolist()
    return [
        PointAggregate(
            point=first + i,
            values=tuple(rows[i]),
            runs=runs,
            reached=reached_of[i],
            reasons={name: count for name, count in zip(names, counted[i], strict=True) if count},
            stats={name: (s[i][0], s[i][1], s[i][2]) for name, s in listed.items()},
        )
        for i in range(points)
    ]


def aggregate_point(
    point: int, values: Sequence[float], columns: dict[str, NDArray[np.generic]]
) -> PointAggregate:
    """The aggregates of one point from the metric columns of its runs."""
    return aggregate_points(point, np.asarray([values], dtype=float), columns)[0]


def run_header(axes: Sequence[Axis]) -> list[str]:
    """The columns of ``runs.csv``."""
    return ["run", "point", *(axis.name for axis in axes), "case", *(n for n, _ in RUN_COLUMNS)]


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
    points : Points or ndarray, shape (P, len(axes))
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
        points: Points | NDArray[np.float64],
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
        self.reached = 0  # runs written that reached
        self.written = 0  # runs written (to every runs file still streaming)
        self.incomplete: list[int] = []  # points with some runs in, not all (set by finish)
        self._streamed = temp_path(files.folder / RUNS_CSV)
        self._parquet_streamed = temp_path(files.folder / RUNS_PARQUET) if parquet else None
        self._broken: dict[str, str] = {}  # streamed file: why it stopped
        self._writer = RunsWriter(
            self._streamed, self._parquet_streamed, run_header(self.axes), self._broken
        )
        self.parquet_path: Path | None = None  # set when runs.parquet is written

    @property
    def file_names(self) -> list[str]:
        """The runs files being streamed (``runs.csv``, and ``runs.parquet``)."""
        return [RUNS_CSV, *([RUNS_PARQUET] if self._writer.parquet else [])]

    def add(self, result: ChunkResult) -> None:
        """Take one chunk's result; write it, and any that wait for it, in order (Ctrl-C
        and SIGTERM held off meanwhile: they land between chunks)."""
        with signals_held():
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
            self._writer.flush()  # what finished is on disk
            self._aggregate(complete_before=self._next)

    def finish(self) -> list[PointAggregate]:
        """Write the chunks that finished early, aggregate every point whose runs are
        all in (the others are :attr:`incomplete`), close the files; the aggregates, in
        point order."""
        with signals_held():
            for start in sorted(self._early):
                self._write(self._early.pop(start))
            self._aggregate(complete_before=None)
            self._writer.close()
            self._keep(RUNS_CSV, self._streamed)
            if self._writer.parquet_began and self._keep(RUNS_PARQUET, self._parquet_streamed):
                self.parquet_path = self.files.folder / RUNS_PARQUET
            elif self._parquet_streamed is not None:
                self._parquet_streamed.unlink(missing_ok=True)  # no run: no file
            self.aggregates.sort(key=lambda a: a.point)
        return self.aggregates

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
        values = self.points[points] if len(runs) else np.empty((0, len(self.axes)))
        for i, axis in enumerate(self.axes):
            table[axis.name] = values[:, i]
        table["case"] = self.case_names[runs % cases]
        table.update({name: chunk.columns[name] for name, _ in RUN_COLUMNS})
        self._writer.write(table)
        self.written += len(runs)
        self.reached += int(np.count_nonzero(chunk.columns["reached"]))
        self._open.append((points, chunk.columns))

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
        sizes = np.diff(bounds)
        whole = np.flatnonzero(sizes == cases)  # all its runs are in
        self.incomplete += [int(points[0]) + int(i) for i in np.flatnonzero(sizes % cases)]
        for first, last in _runs_of(whole):  # consecutive complete points, at once
            low, high = bounds[first], bounds[last + 1]
            part = {name: values[low:high] for name, values in columns.items()}
            start = int(points[0]) + int(first)
            rows = self.points[np.arange(start, start + last - first + 1)]
            self.aggregates += aggregate_points(start, rows, part)
        keep = points >= limit
        left = {name: values[keep] for name, values in columns.items()}
        self._open = [(points[keep], left)] if keep.any() else []


def _runs_of(indices: NDArray[np.int64]) -> list[tuple[int, int]]:
    """``(first, last)`` of each stretch of consecutive integers in sorted ``indices``."""
    if not len(indices):
        return []
    breaks = np.flatnonzero(np.diff(indices) != 1)
    firsts = np.concatenate([indices[:1], indices[breaks + 1]])
    lasts = np.concatenate([indices[breaks], indices[-1:]])
    return list(zip(firsts.tolist(), lasts.tolist(), strict=True))


def parquet_available() -> bool:
    """True when pyarrow is installed (``runs.parquet`` is then written too)."""
    import importlib.util

    return importlib.util.find_spec("pyarrow") is not None
