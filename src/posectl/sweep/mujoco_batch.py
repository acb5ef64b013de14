"""The ``mujoco-batch`` engine: a chunk's MuJoCo runs stepped together.

The runs of a chunk that share their settings but for the controller's per-robot
values (:mod:`posectl.sweep.groups`) go as one batch through the one loop
(:func:`posectl.loop.drive_batch`) on :class:`~posectl.backends.mujoco.MujocoBackend`,
with one lecture controller whose gains are arrays; each run's metrics are then taken
from its trace as the bench takes them (:func:`posectl.bench.metrics.measure`).
"""

from __future__ import annotations

import math
import multiprocessing
import threading
import time

import numpy as np
from numpy.typing import NDArray

from ..backends.mujoco import from_config
from ..bench.metrics import measure
from ..control.lecture import LectureController
from ..jobs import make_controller, make_progress
from ..loop import drive_batch
from .columns import METRIC_COLUMNS, empty_columns
from .groups import CONTROLLER_ARRAYS, Batch, batches
from .plan import Chunk
from .vector import lecture_law

__all__ = ["BATCH_ROBOTS", "batch_controller", "mujoco_batch_engine"]

BATCH_ROBOTS = 128
"""Robots stepped together at most (a chunk's runs in batches of this many)."""


def batch_controller(batch: Batch, robot: object) -> LectureController:
    """One lecture controller for every run of ``batch``, its gains as arrays."""
    c = batch.config.control
    return LectureController.from_settings(
        robot,  # type: ignore[arg-type]
        k1=batch.values("control", "k1"),
        k2=batch.values("control", "k2"),
        k3=batch.values("control", "k3"),
        e_tol=batch.values("control", "e_tol"),
        yaw_tol=np.radians(batch.values("control", "yaw_tol")),
        phi_norm=batch.values("control", "phi_norm"),
        formulation=c.formulation,
        projection=c.projection,
        tolerance=c.tolerance,
        hysteresis=batch.values("control", "hysteresis"),
    )


def _threads() -> int | None:
    """Threads for a batch: one in a sweep's worker (a local process or a Dask worker's
    thread: the workers already use every core, and a thread more per batch only
    costs), every core in the sweep's own process."""
    worker = multiprocessing.parent_process() is not None
    return 1 if worker or threading.current_thread() is not threading.main_thread() else None


def mujoco_batch_engine(chunk: Chunk) -> dict[str, NDArray[np.generic]]:
    """Run a chunk's runs in MuJoCo batches; the metric columns.

    The lecture law's runs that differ only in its per-robot settings
    (:data:`~posectl.sweep.groups.CONTROLLER_ARRAYS`) share a batch, with one controller
    whose gains are arrays; another law's runs share a batch when all their settings
    agree (one controller of that law for all).
    """
    columns = empty_columns(chunk.runs)
    lecture = lecture_law(chunk.base)
    for batch in batches(chunk, CONTROLLER_ARRAYS if lecture else (), BATCH_ROBOTS):
        config = batch.config
        # The poses as a single run's configuration makes them (headings wrapped), so
        # that every run is that run's.
        starts = np.vstack([case.start_pose.as_row() for case in batch.cases])
        goals = np.vstack([case.goal_pose.as_row() for case in batch.cases])
        began = time.perf_counter()
        backend = from_config(config, threads=_threads())
        try:
            controller = (
                batch_controller(batch, backend.robot) if lecture
                else make_controller(config, backend.robot, backend)
            )  # fmt: skip
            result = drive_batch(
                backend, controller, goals, starts=starts, time_limit=config.run.time_limit,
                progress=make_progress(config, controller), record=True,
            )  # fmt: skip
        finally:
            backend.close()
        per_step_us = 1e6 * (time.perf_counter() - began) / max(1, int(result.steps.sum()))
        for i, offset in enumerate(batch.offsets):
            limit = min(batch.configs[i].control.phi_norm, batch.configs[i].robot.max_wheel_speed)
            metrics = measure(result.run(i), limit, per_step_us)
            for name, _ in METRIC_COLUMNS:
                columns[name][offset] = getattr(metrics, name)
            columns["wall_time_s"][offset] = math.nan  # runs share their batch's time
    return columns
