"""Running one chunk of a sweep, wherever it is sent: columns of per-run metrics.

A chunk's result is a set of columns, one value per run: the bench's metrics
(:class:`~posectl.evaluate.metrics.CaseMetrics`, without the ``detail`` sentence),
as NumPy arrays, so that a million runs stay a few hundred megabytes at most and
travel cheaply between processes and machines.

The ``runs`` engine drives each run through :func:`posectl.evaluate.runs.run_case`,
the very path of ``posectl run`` and ``posectl bench``, on any backend; the other
engines are in :mod:`posectl.sweep.vector` and :mod:`posectl.sweep.mujoco_batch`.
"""

from __future__ import annotations

import os
import socket
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..config import Config
from ..control.guard import ControllerError
from .axes import point_config
from .columns import (
    CONTROLLER_ERRORS,
    METRIC_COLUMNS,
    ONE_BY_ONE,
    RUN_COLUMNS,
    add_derived,
    empty_columns,
    run_single,
)
from .plan import Chunk

__all__ = [
    "METRIC_COLUMNS",
    "RUN_COLUMNS",
    "ChunkResult",
    "empty_columns",
    "run_chunk",
    "run_single",
]


@dataclass(frozen=True)
class ChunkResult:
    """What one chunk did.

    Attributes
    ----------
    index, start, stop : int
        The chunk's position and runs (see :class:`~posectl.sweep.plan.Chunk`).
    columns : dict of str to ndarray
        One array per column of :data:`RUN_COLUMNS` (the engine's and the derived
        ones), ``stop - start`` values each.
    elapsed_s : float
        Wall-clock time the chunk took where it ran, s.
    robot_steps : int
        Control steps summed over the chunk's runs.
    worker : str
        ``host:pid`` of the process that ran it.
    one_by_one : int
        Runs that went one by one through ``posectl run``'s path (all of them on the
        ``runs`` engine; on the others, the runs the engine cannot take).
    broken : int
        Runs that ended with ``controller-error``.
    errors : tuple of (str, ControllerError)
        Their errors for the report, each distinct one once (``point P case NAME``).
    """

    index: int
    start: int
    stop: int
    columns: dict[str, NDArray[np.generic]]
    elapsed_s: float
    robot_steps: int
    worker: str
    one_by_one: int = 0
    broken: int = 0
    errors: tuple[tuple[str, ControllerError], ...] = ()


def _runs_engine(chunk: Chunk) -> dict[str, NDArray[np.generic]]:
    columns = empty_columns(chunk.runs)
    configs: dict[int, Config] = {}
    for offset, run in enumerate(range(chunk.start, chunk.stop)):
        point = chunk.point_of(run)
        if point not in configs:
            configs[point] = point_config(
                chunk.base, chunk.axes, chunk.values[point - chunk.first_point]
            )
        run_single(columns, offset, chunk.case_of(run), configs[point])
    return columns


def _engine(name: str) -> Callable[[Chunk], dict[str, NDArray[np.generic]]]:
    if name == "vector":
        from .vector import vector_engine

        return vector_engine
    if name == "mujoco-batch":
        from .mujoco_batch import mujoco_batch_engine

        return mujoco_batch_engine
    return _runs_engine


def run_chunk(chunk: Chunk) -> ChunkResult:
    """Run every run of ``chunk`` with its engine and collect the metrics."""
    began = time.perf_counter()
    columns = _engine(chunk.engine)(chunk)
    single = columns.pop(ONE_BY_ONE, None)
    one_by_one = int(np.count_nonzero(single)) if single is not None else 0
    broken, errors = _errors(chunk, columns.pop(CONTROLLER_ERRORS, None))
    add_derived(columns, [chunk.case_of(run) for run in range(chunk.start, chunk.stop)])
    elapsed = time.perf_counter() - began
    steps = int(np.sum(columns["steps"]))
    worker = f"{socket.gethostname()}:{os.getpid()}"
    return ChunkResult(chunk.index, chunk.start, chunk.stop, columns, elapsed, steps, worker,
                       one_by_one, broken, errors)  # fmt: skip


def _errors(
    chunk: Chunk, column: NDArray[np.generic] | None
) -> tuple[int, tuple[tuple[str, ControllerError], ...]]:
    """How many of the chunk's runs broke their controller, and each distinct error once
    (a controller that breaks on every case at one line travels back once)."""
    if column is None:
        return 0, ()
    kept: dict[tuple[str, str], tuple[str, ControllerError]] = {}
    broken = 0
    for offset, error in enumerate(column):
        if isinstance(error, ControllerError):
            broken += 1
            run = chunk.start + offset
            label = f"point {chunk.point_of(run)} case {chunk.case_of(run).name}"
            kept.setdefault((error.location, error.details or error.problem), (label, error))
    return broken, tuple(kept.values())
