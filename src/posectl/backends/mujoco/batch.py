"""Many P3DX simulations stepped together: MuJoCo's batch (``mujoco.batch``) on its threads.

:class:`MujocoBatchBackend` is the MuJoCo backend for N robots (the one backend
contract, :class:`~posectl.backends.base.Backend`), so the one loop
(:func:`posectl.loop.drive_batch`) closes it with any controller for all robots at
once. Each robot is reset exactly as a single run's, by one single-robot backend in turn
(:meth:`~posectl.backends.mujoco.backend.MujocoBackend.reset_pose`: placed, settled,
put back at its start), its whole integration state (``mjSTATE_INTEGRATION``: time,
positions, velocities, the solver's warm start, the controls) copied from that MjData
into its row of a :class:`mujoco.batch.Batch` of the same model. A control step writes
the running robots' wheel targets into their rows and advances them by the control
decimation (``dt / physics_dt`` calls of ``mj_step``) on MuJoCo's thread pool (C++, the
caller's thread among them, no GIL); the poses are read from the rows, no copies in or
out. Robots whose runs ended (``retire``) are no longer simulated.

The result is the single run's bit for bit: the batch runs ``mj_step`` on each row as
a single run's MjData would (MuJoCo guarantees it at any thread count), and the row
holds everything a step reads, the warm start included (tests/test_mujoco_batch.py
compares the reference cases exactly). The speed is the physics': a batch of 128
costs about 64 µs of CPU per robot and control step, of which the ten ``mj_step`` take
59 (docs/mujoco.md).

``mujoco.batch`` came with MuJoCo 4.0 (:data:`AVAILABLE`); the sweep runs its MuJoCo
runs one by one without it. Localization is the ground truth (``[mujoco]
localization = "truth"``); odometry needs the single-run backend.
"""

from __future__ import annotations

import math
import os
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from ...errors import BackendError
from ...geometry import Pose
from ..base import Backend, as_poses
from .backend import MujocoBackend, yaw_sine_cosine

try:  # MuJoCo 4.0 and later
    from mujoco.batch import Batch
except ImportError:  # pragma: no cover - older MuJoCo: the sweep runs one by one
    Batch = None

__all__ = ["AVAILABLE", "MujocoBatchBackend"]

AVAILABLE = Batch is not None
"""True when this MuJoCo has ``mujoco.batch`` (4.0 and later)."""

_STATE = mujoco.mjtState.mjSTATE_INTEGRATION  # what a Batch row holds
FloatArray = NDArray[np.float64]


class MujocoBatchBackend(Backend):
    """N MuJoCo P3DX robots, stepped together.

    Parameters
    ----------
    n : int
        Robots.
    single : MujocoBackend
        The single-robot backend whose model every robot shares and which resets each
        robot as a single run (localization ``truth``); closed with the batch.
    threads : int or None
        MuJoCo threads, the caller's included; None for one per CPU this process may
        use.
    """

    name = "mujoco"
    in_process = True
    max_robots = None

    def __init__(self, n: int, single: MujocoBackend, threads: int | None = None) -> None:
        if n < 1:
            raise ValueError("a batch needs at least one robot")
        if Batch is None:
            raise BackendError(
                f"MuJoCo {mujoco.__version__} has no mujoco.batch; MuJoCo in batches needs "
                "mujoco >= 4.0"
            )
        self.single = first = single
        if first.localization != "truth":
            raise ValueError("a batch localizes by the ground truth; odometry runs singly")
        self.robot = first.robot
        self.dt = first.dt
        self.substeps = first.substeps
        cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else 1
        self.threads = max(1, min(threads or cpus, n))
        self._count = n
        self._batch: Any = Batch(first.model, n, nthread=self.threads)
        self._rows = self._batch.state  # (N, nstate): each robot's state, live
        self._ctrl = self._batch.bind("ctrl")  # (N, 2) views of the rows
        free = first._free_qpos
        self._chassis = self._batch.bind("qpos")[:, free : free + 7]
        self._ids: NDArray[np.int32] | None = None  # the running robots; None: all
        self._poses = np.zeros((n, 3))
        self._steps = 0

    @property
    def n(self) -> int:
        return self._count

    def reset(self, starts: FloatArray | None) -> FloatArray:
        poses = None if starts is None else as_poses(starts)
        if poses is not None and len(poses) != self.n:
            raise ValueError(f"{len(poses)} starts for a batch of {self.n} robots")
        single = self.single
        for i in range(self.n):
            single.reset_pose(None if poses is None else Pose.from_row(poses[i]))
            mujoco.mj_getState(single.model, single.data, self._rows[i], _STATE)
        self._ids = None
        self._steps = 0
        self._measure()
        return self.localize()

    def _measure(self) -> None:
        """The poses after a reset or a step, from the chassis' free joint as
        :meth:`MujocoBackend.ground_truth_pose` reads it: a new array each time (the
        loop and the trace keep the arrays they are given)."""
        qpos = self._chassis
        sine, cosine = yaw_sine_cosine(qpos[:, 3], qpos[:, 4], qpos[:, 5], qpos[:, 6])
        poses = np.empty((self.n, 3))
        poses[:, :2] = qpos[:, :2]
        # math.atan2, as the single run takes it: NumPy's vectorized arctan2 may differ
        # in the last bit (0.15 µs a robot).
        poses[:, 2] = list(map(math.atan2, sine.tolist(), cosine.tolist()))
        self._poses = poses

    def localize(self) -> FloatArray:
        """Each robot's pose (N, 3): x m, y m, yaw rad (an ended robot's stays where its
        run ended)."""
        return self._poses

    def command(self, wheels: FloatArray) -> None:
        # MuJoCo clips the targets to the actuators' ctrlrange (the motors' limit).
        self._ctrl[:] = wheels

    def retire(self, ended: NDArray[np.bool_]) -> None:
        self._ids = np.flatnonzero(~np.asarray(ended, dtype=bool)).astype(np.int32)

    def step(self) -> None:
        if self._batch is None:
            raise BackendError("the MuJoCo batch is closed")
        ids = self._ids
        if ids is None or len(ids):
            self._batch.step(ids, nstep=self.substeps)
        self._steps += 1
        self._measure()

    @property
    def time(self) -> float:
        return self._steps * self.dt

    def info(self) -> dict[str, Any]:
        return {**self.single.info(), "batch": self.n, "threads": self.threads}

    def close(self) -> None:
        # The rows' views keep MuJoCo's batch alive: let go of them too (a command
        # after the close goes to an array of its own, as the single backend ignores it).
        self._batch = self._rows = self._chassis = None
        self._ctrl = np.zeros((self.n, 2))
        self.single.close()
