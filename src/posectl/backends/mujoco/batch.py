"""Many P3DX simulations stepped together: ``mujoco.rollout`` on its thread pool.

:class:`MujocoBatchBackend` is the MuJoCo backend for N robots (the one backend
contract, :class:`~posectl.backends.base.Backend`), so the one loop
(:func:`posectl.loop.drive_batch`) closes it with any controller for all robots at
once. Each robot is reset exactly as a single run's, by one single-robot backend in turn
(:meth:`~posectl.backends.mujoco.backend.MujocoBackend.reset_pose`: placed, settled,
put back at its start), its full physics state taken from that MjData; all robots share
that backend's model. A control
step hands every running robot's state and wheel targets to ``mujoco.rollout`` with
``nstep`` = the control decimation (``dt / physics_dt``): MuJoCo's own thread pool
(C++, no GIL) advances them on every core. Robots whose runs ended (``retire``) are
no longer simulated.

The result is the single run's to rounding: rollout starts each call from the full
physics state but with the solver warm start of the reset (it returns none), and the
constraint solver converges from either; on the reference cases the final poses agree
to 1e-9 m and better (tests/test_mujoco_batch.py). One MjData per robot on a Python
thread pool (``mj_step`` releases the GIL) was measured too: about 20 % slower per
core, every robot costing Python calls per step.

Localization is the ground truth (``[mujoco] localization = "truth"``); odometry needs
the single-run backend.
"""

from __future__ import annotations

import os
from typing import Any

import mujoco
import numpy as np
from mujoco import rollout
from numpy.typing import NDArray

from ...geometry import Pose
from ..base import Backend, as_poses
from .backend import MujocoBackend

__all__ = ["MujocoBatchBackend"]

_STATE = mujoco.mjtState.mjSTATE_FULLPHYSICS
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
        MuJoCo threads; None for one per CPU this process may use.
    """

    name = "mujoco"
    in_process = True
    max_robots = None

    def __init__(self, n: int, single: MujocoBackend, threads: int | None = None) -> None:
        if n < 1:
            raise ValueError("a batch needs at least one robot")
        self.single = first = single
        if first.localization != "truth":
            raise ValueError("a batch localizes by the ground truth; odometry runs singly")
        self.robot = first.robot
        self.dt = first.dt
        self.substeps = first.substeps
        cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else 1
        self.threads = max(1, min(threads or cpus, n))
        self._count = n
        self._datas = [mujoco.MjData(first.model) for _ in range(self.threads)]
        self._rollout: Any = rollout.Rollout(nthread=self.threads)
        size = mujoco.mj_stateSize(first.model, _STATE)
        # The running robots' rows come first, in the order of ``_live`` (their robot
        # indices): rollout takes the leading rows of these arrays as they are (views of
        # contiguous memory, no copies); ``retire`` moves the rows that go on up.
        self._live = np.arange(n)
        self._state = np.zeros((n, size))
        self._warm = np.zeros((n, first.model.nv))
        # The wheel targets held over the decimation's physics steps, one row per step
        # (whole, as rollout reads them without its checks).
        self._ctrl = np.zeros((n, self.substeps, first.model.nu))
        self._out = np.zeros((n, self.substeps, size))  # rollout's output, reused
        self._models = [first.model] * n  # rollout reads the first ones, as many as it steps
        self._qpos = 1 + first._free_qpos  # the state starts with the time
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
            mujoco.mj_getState(single.model, single.data, self._state[i], _STATE)
            self._warm[i] = single.data.qacc_warmstart
        self._live = np.arange(self.n)
        self._ctrl[:] = 0.0
        self._steps = 0
        self._measure()
        return self.localize()

    def _measure(self) -> None:
        """The poses after a reset or a step: the running robots' read from their
        states, the others' kept; a new array each time (the loop and the trace keep
        the arrays they are given)."""
        live = self._live
        qpos = self._state[: len(live), self._qpos : self._qpos + 7]
        w, x, y, z = qpos[:, 3], qpos[:, 4], qpos[:, 5], qpos[:, 6]
        yaw = np.arctan2(2.0 * (x * y + w * z), 1.0 - 2.0 * (y * y + z * z))
        if len(live) == self.n:  # all running: the rows are in robot order
            poses = np.empty((self.n, 3))
            poses[:, :2] = qpos[:, :2]
            poses[:, 2] = yaw
        else:
            poses = self._poses.copy()
            poses[live, :2] = qpos[:, :2]
            poses[live, 2] = yaw
        self._poses = poses

    def localize(self) -> FloatArray:
        """Each robot's pose (N, 3): x m, y m, yaw rad (the chassis' free joint, as
        :meth:`MujocoBackend.ground_truth_pose` reads it)."""
        return self._poses

    def command(self, wheels: FloatArray) -> None:
        # MuJoCo clips the targets to the actuators' ctrlrange (the motors' limit).
        live = self._live
        chosen = wheels if len(live) == self.n else wheels[live]
        self._ctrl[: len(live)] = chosen[:, None, :]

    def retire(self, ended: NDArray[np.bool_]) -> None:
        live = self._live
        going_on = ~ended[live]
        if np.count_nonzero(going_on) == len(live):
            return
        # Move the rows of the robots that go on up, in their order.
        for rows in (self._state, self._warm, self._ctrl):
            rows[: np.count_nonzero(going_on)] = rows[: len(live)][going_on]
        self._live = live[going_on]

    def step(self) -> None:
        running = len(self._live)
        if running:
            state = self._state[:running]
            out = self._out[:running]
            self._rollout.rollout(
                self._models, self._datas, state, self._ctrl[:running], nstep=self.substeps,
                initial_warmstart=self._warm[:running], state=out, skip_checks=True,
                chunk_size=-(-running // self.threads),  # one task per thread: fewer wake-ups
            )  # fmt: skip
            state[:] = out[:, -1, :]
        self._steps += 1
        self._measure()

    @property
    def time(self) -> float:
        return self._steps * self.dt

    def info(self) -> dict[str, Any]:
        return {**self.single.info(), "batch": self.n, "threads": self.threads}

    def close(self) -> None:
        if self._rollout is not None:
            self._rollout.close()
            self._rollout = None
        self.single.close()
