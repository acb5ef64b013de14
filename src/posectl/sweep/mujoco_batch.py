"""The ``mujoco-batch`` engine: a chunk's MuJoCo runs stepped together.

The runs of a chunk that share their settings but for the controller's per-robot
values (:mod:`posectl.sweep.groups`) go as one batch through the one loop
(:func:`posectl.loop.drive_batch`) on :class:`~posectl.backends.mujoco.MujocoBackend`,
with one controller whose gains are arrays (:func:`posectl.jobs.make_controller`); each
run's metrics are then taken from its trace as the bench takes them
(:func:`posectl.evaluate.metrics.measure`).
"""

from __future__ import annotations

import math
import multiprocessing
import threading
import time

import numpy as np
from numpy.typing import NDArray

from ..backends.mujoco import from_config
from ..control.checks import CONTROLLER_ERROR
from ..control.guard import ControllerError
from ..crash import raise_internal
from ..evaluate.metrics import measure
from ..jobs import make_controller, make_progress
from ..loop import drive_batch
from .columns import CONTROLLER_ERRORS, METRIC_COLUMNS, empty_columns
from .groups import CONTROLLER_ARRAYS, batches
from .plan import Chunk

__all__ = ["BATCH_ROBOTS", "mujoco_batch_engine"]

BATCH_ROBOTS = 128
"""Robots stepped together at most (a chunk's runs in batches of this many)."""


def _threads() -> int | None:
    """Threads for a batch: one in a sweep's worker (a local process or a Dask worker's
    thread: the workers already use every core, and a thread more per batch only
    costs), every core in the sweep's own process."""
    worker = multiprocessing.parent_process() is not None
    return 1 if worker or threading.current_thread() is not threading.main_thread() else None


def mujoco_batch_engine(chunk: Chunk) -> dict[str, NDArray[np.generic]]:
    """Run a chunk's runs in MuJoCo batches; the metric columns.

    Runs that differ only in the controller's per-robot settings
    (:data:`~posectl.sweep.groups.CONTROLLER_ARRAYS`) share a batch, with one controller
    whose gains are arrays.
    """
    columns = empty_columns(chunk.runs)
    for batch in batches(chunk, CONTROLLER_ARRAYS, BATCH_ROBOTS):
        config = batch.config
        # The poses as a single run's configuration makes them (headings wrapped), so
        # that every run is that run's.
        starts = np.vstack([case.start_pose.as_row() for case in batch.cases])
        goals = np.vstack([case.goal_pose.as_row() for case in batch.cases])
        began = time.perf_counter()
        backend = from_config(config, threads=_threads())
        try:
            controller = make_controller(batch.configs, backend.robot, backend)
            result = drive_batch(
                backend, controller, goals, starts=starts, time_limit=config.run.time_limit,
                progress=make_progress(config, controller), record=True,
            )  # fmt: skip
        finally:
            backend.close()
        raise_internal(result.exception)  # a bug ends the sweep (wheels stopped)
        per_step_us = 1e6 * (time.perf_counter() - began) / max(1, int(result.steps.sum()))
        broke = result.exception if isinstance(result.exception, ControllerError) else None
        for i, offset in enumerate(batch.offsets):
            limit = min(batch.configs[i].control.phi_norm, batch.configs[i].robot.max_wheel_speed)
            metrics = measure(result.run(i), limit, per_step_us)
            for name, _ in METRIC_COLUMNS:
                columns[name][offset] = getattr(metrics, name)
            if metrics.reason == CONTROLLER_ERROR:
                columns[CONTROLLER_ERRORS][offset] = broke  # type: ignore[assignment]
            columns["wall_time_s"][offset] = math.nan  # runs share their batch's time
    return columns
