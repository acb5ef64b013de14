"""What a sweep runs: points (one value per axis) crossed with cases, cut into chunks.

Run ``r`` is case ``r % C`` at point ``r // C`` (C cases): points vary slowest, so
the runs of one point are contiguous and its aggregates can be taken as soon as
they are all in. A :class:`Chunk` is a contiguous range of runs with everything
needed to run it anywhere (a worker process, a Dask worker on another machine):
the base configuration, the axes, the values of the points it touches and the
cases. Its result depends on nothing else, so it is the same wherever it ran.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..cases import Case
from ..config import Config
from ..evaluate.suites import Suite
from .axes import Axis
from .points import Points

__all__ = [
    "ENGINES",
    "MAX_CELLS",
    "MAX_LINE",
    "MAX_SCATTERED",
    "RUN_FILE_BYTES",
    "TYPICAL_RUN_S",
    "Chunk",
    "PlanSize",
    "SweepPlan",
    "figures_skipped",
    "format_bytes",
    "format_duration",
]

ENGINES = ("runs", "vector", "mujoco-batch")
"""How a chunk is run: ``runs`` one ``posectl run`` after the other (any backend),
``vector`` the vectorized kinematic engine, ``mujoco-batch`` many MuJoCo robots
stepped together."""


@dataclass(frozen=True)
class Chunk:
    """A contiguous range of a sweep's runs, self-contained.

    Attributes
    ----------
    index : int
        The chunk's position in the sweep.
    start, stop : int
        Its runs, ``range(start, stop)``.
    first_point : int
        The point of run ``start``; ``values[i]`` is point ``first_point + i``.
    values : ndarray, shape (k, len(axes))
        The axis values of the points the chunk touches.
    base : Config
        The configuration every point starts from.
    axes : tuple of Axis
        What the columns of ``values`` set.
    cases : tuple of Case
        Every case of the suite (run ``r`` drives case ``r % len(cases)``).
    engine : str
        One of :data:`ENGINES`.
    """

    index: int
    start: int
    stop: int
    first_point: int
    values: NDArray[np.float64]
    base: Config
    axes: tuple[Axis, ...]
    cases: tuple[Case, ...]
    engine: str

    @property
    def runs(self) -> int:
        """Number of runs in the chunk."""
        return self.stop - self.start

    def point_of(self, run: int) -> int:
        """The point of run ``run`` (a sweep-wide index)."""
        return run // len(self.cases)

    def case_of(self, run: int) -> Case:
        """The case of run ``run``."""
        return self.cases[run % len(self.cases)]


RUN_FILE_BYTES = 600
"""Disk per run of ``runs.csv`` and ``runs.parquet`` together, bytes: 380 B a row of
runs.csv and 200 to 380 B of runs.parquet measured on kinematic and MuJoCo sweeps (the
parquet's share shrinks as its columns compress over many rows)."""


TYPICAL_RUN_S = {
    ("vector", "kinematic"): 1e-4,
    ("mujoco-batch", "mujoco"): 0.026,
    ("runs", "kinematic"): 0.05,
    ("runs", "mujoco"): 0.3,
}
"""A run's typical wall time on one process of this 2-core machine, s, per ``(engine,
backend)``, for a time estimated without running anything (a refused sweep): the
vector engine made 14 500 to 31 000 kinematic runs/s on two processes (65 to 140 us
a run each), a MuJoCo batch of 128 runs took 3.3 s, a kinematic ``posectl run`` 50 ms
and a MuJoCo one 0.3 s (docs/sweep.md). A run's cost grows with its steps: slow gains
and long cases cost several times these. ``--dry-run`` times the plan's own runs."""


@dataclass(frozen=True)
class PlanSize:
    """A sweep's size, known before its points are made.

    Attributes
    ----------
    points, cases : int
        Points of the axes, and cases of the suite each point runs.
    run_s : float
        A run's typical wall time on one process, s (:data:`TYPICAL_RUN_S`); 0 for
        no time estimate.
    workers : int
        Processes the runs share.
    """

    points: int
    cases: int
    run_s: float = 0.0
    workers: int = 1

    @property
    def runs(self) -> int:
        """Points times cases."""
        return self.points * self.cases

    @property
    def disk_bytes(self) -> int:
        """The runs files' estimated size (:data:`RUN_FILE_BYTES` a run), bytes."""
        return self.runs * RUN_FILE_BYTES

    @property
    def time_s(self) -> float:
        """The runs' estimated wall time, s (0 without :attr:`run_s`)."""
        return self.runs * self.run_s / max(1, self.workers)

    def describe(self) -> str:
        """``1,000,000,000 runs (1,000,000 points x 1000 cases), about 600 GB of runs
        files, about 14 h on 2 processes (0.1 ms a run, typical)``."""
        said = (
            f"{self.runs:,} runs ({self.points:,} points x {self.cases:,} cases), about "
            f"{format_bytes(self.disk_bytes)} of runs.csv and runs.parquet"
        )
        if self.run_s > 0:
            processes = f"{self.workers} process" + ("es" if self.workers != 1 else "")
            said += (
                f", about {format_duration(self.time_s)} on {processes} "
                f"({format_duration(self.run_s)} a run, typical)"
            )
        return said


def format_duration(seconds: float) -> str:
    """``seconds`` in ms, s, min, h or days, three figures (``13.9 h``, ``2.5 min``)."""
    for unit, size in (("days", 86_400.0), ("h", 3_600.0), ("min", 60.0), ("s", 1.0)):
        if seconds >= size:
            value = seconds / size
            return f"{value:,.0f} {unit}" if value >= 100 else f"{value:.3g} {unit}"
    return f"{seconds * 1000:.3g} ms"


def format_bytes(count: float) -> str:
    """``count`` bytes in kB, MB, GB, TB or PB, three figures (or whole ones)."""
    for unit in ("B", "kB", "MB", "GB", "TB", "PB"):
        if count < 1000 or unit == "PB":
            return f"{count:,.0f} {unit}" if count >= 100 else f"{count:.3g} {unit}"
        count /= 1000
    return ""  # not reached


@dataclass(frozen=True)
class SweepPlan:
    """Every run of a sweep.

    Attributes
    ----------
    axes : tuple of Axis
        The settings varied.
    points : Points
        The axis values of each point, made on demand (shape (P, len(axes))).
    suite : Suite
        The cases every point runs.
    base : Config
        Defaults, ``--config FILE`` and the command-line options.
    engine : str
        One of :data:`ENGINES`.
    chunk_runs : int
        Runs per chunk.
    """

    axes: tuple[Axis, ...]
    points: Points
    suite: Suite
    base: Config
    engine: str
    chunk_runs: int

    @property
    def runs(self) -> int:
        """Runs in all: points times cases."""
        return len(self.points) * len(self.suite.cases)

    @property
    def size(self) -> PlanSize:
        """Its size: points, cases, runs, the runs files' disk."""
        return PlanSize(len(self.points), len(self.suite.cases))

    @property
    def chunk_count(self) -> int:
        """Number of chunks."""
        return math.ceil(self.runs / self.chunk_runs) if self.runs else 0

    def chunks(self) -> Iterator[Chunk]:
        """The chunks, in order."""
        cases = len(self.suite.cases)
        for index in range(self.chunk_count):
            start = index * self.chunk_runs
            stop = min(start + self.chunk_runs, self.runs)
            first, last = start // cases, (stop - 1) // cases
            yield Chunk(
                index,
                start,
                stop,
                first,
                self.points.rows(first, last + 1),
                self.base,
                self.axes,
                self.suite.cases,
                self.engine,
            )


MAX_CELLS = 200
"""Most values per axis a heatmap draws (a cell of 2 to 3 pixels at its size)."""

MAX_SCATTERED, MAX_LINE = 40_000, 10_000
"""Most points a map of random axes, and a line plot, draws."""


def figures_skipped(plan: SweepPlan) -> str:
    """Why the sweep's figures are not drawn ("" when they are): more points than a
    figure can show (:data:`MAX_CELLS` per heatmap axis, :data:`MAX_SCATTERED` points
    of random axes, :data:`MAX_LINE` on a line), which would take minutes to draw."""
    points = len(plan.points)
    if len(plan.axes) == 2 and not any(a.random for a in plan.axes):
        large = [f"{a.name} has {a.count:,}" for a in plan.axes if a.count > MAX_CELLS]
        if large:
            return (
                f"no heatmap: {' and '.join(large)} values, more than the {MAX_CELLS} a "
                "heatmap shows per axis"
            )
    elif len(plan.axes) == 2 and points > MAX_SCATTERED:
        return f"no map: {points:,} points, more than the {MAX_SCATTERED:,} a map shows"
    elif len(plan.axes) == 1 and points > MAX_LINE:
        return f"no line plot: {points:,} points, more than the {MAX_LINE:,} a line shows"
    return ""
