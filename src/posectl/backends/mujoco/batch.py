"""Many P3DX simulations stepped together: ``mujoco.rollout`` on its thread pool.

Each robot is reset exactly as a single run's
(:meth:`~posectl.backends.mujoco.backend.MujocoBackend.reset`: placed, settled, put
back at its start); its full physics state is then taken from that MjData. A control
step hands every active robot's state and wheel targets to ``mujoco.rollout`` with
``nstep`` = the control decimation (``dt / physics_dt``): MuJoCo's own thread pool
(C++, no GIL) advances them on every core, and the loop is closed between calls, by
the caller, for all robots at once.

The result is the single run's to rounding: rollout starts each call from the full
physics state but with the solver warm start of the reset (it returns no warm start),
and the constraint solver converges from either; on the reference cases the final
poses agree to 1e-12 m and better (tests/test_mujoco_batch.py). One MjData per robot
on a Python thread pool (``mj_step`` releases the GIL) was measured too: about 20 %
slower per core, as every robot costs Python calls per step.

Localization is the ground truth (``[mujoco] localization = "truth"``); odometry needs
the single-run backend.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

import mujoco
import numpy as np
from mujoco import rollout
from numpy.typing import NDArray

from ...geometry import Pose
from .backend import MujocoBackend

__all__ = ["MujocoBatch"]

_STATE = mujoco.mjtState.mjSTATE_FULLPHYSICS


class MujocoBatch:
    """N MuJoCo P3DX robots, stepped together.

    Parameters
    ----------
    robots : sequence of MujocoBackend
        One backend per robot (same ``dt`` and ``physics_dt``, localization ``truth``),
        used to reset each robot as a single run resets it.
    threads : int or None
        MuJoCo threads; None for one per CPU this process may use.
    """

    def __init__(self, robots: Sequence[MujocoBackend], threads: int | None = None) -> None:
        if not robots:
            raise ValueError("a batch needs at least one robot")
        if len({(robot.dt, robot.physics_dt) for robot in robots}) != 1:
            raise ValueError("the robots of a batch share one dt and one physics_dt")
        if any(robot.localization != "truth" for robot in robots):
            raise ValueError("a batch localizes by the ground truth; odometry runs singly")
        self.robots = tuple(robots)
        self.dt = robots[0].dt
        self.substeps = robots[0].substeps
        cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else 1
        self.threads = max(1, min(threads or cpus, len(robots)))
        self._models = [robot.model for robot in robots]
        self._datas = [mujoco.MjData(self._models[0]) for _ in range(self.threads)]
        self._rollout: Any = rollout.Rollout(nthread=self.threads)
        size = mujoco.mj_stateSize(self._models[0], _STATE)
        self._state = np.zeros((len(robots), size))
        self._warm = np.zeros((len(robots), self._models[0].nv))
        self._ctrl = np.zeros((len(robots), 1, self._models[0].nu))
        self._qpos = 1 + robots[0]._free_qpos  # the state starts with the time
        self.steps = np.zeros(len(robots), dtype=np.int64)

    def __len__(self) -> int:
        return len(self.robots)

    def reset(self, starts: Sequence[Pose]) -> NDArray[np.float64]:
        """Put every robot at its start (as :meth:`MujocoBackend.reset`); the poses
        (N, 3) they then localize at."""
        for i, (robot, start) in enumerate(zip(self.robots, starts, strict=True)):
            robot.reset(start)
            mujoco.mj_getState(robot.model, robot.data, self._state[i], _STATE)
            self._warm[i] = robot.data.qacc_warmstart
        self._ctrl[:] = 0.0
        self.steps[:] = 0
        return self.localize()

    def localize(self) -> NDArray[np.float64]:
        """Each robot's pose (N, 3): x m, y m, yaw rad (the chassis' free joint, as
        :meth:`MujocoBackend.ground_truth` reads it)."""
        qpos = self._state[:, self._qpos : self._qpos + 7]
        w, x, y, z = qpos[:, 3], qpos[:, 4], qpos[:, 5], qpos[:, 6]
        yaw = np.arctan2(2.0 * (x * y + w * z), 1.0 - 2.0 * (y * y + z * z))
        return np.asarray(np.column_stack([qpos[:, 0], qpos[:, 1], yaw]), dtype=np.float64)

    ground_truth = localize

    @property
    def time(self) -> NDArray[np.float64]:
        """Each robot's simulated time since its reset, s (N,)."""
        seconds: NDArray[np.float64] = self.steps.astype(np.float64) * self.dt
        return seconds

    def command(self, wheels: NDArray[np.float64]) -> None:
        """Wheel speed targets (N, 2), [phi_r, phi_l] rad/s per robot (MuJoCo clips them
        to the motors' range)."""
        self._ctrl[:, 0, :] = wheels

    def step(self, active: NDArray[np.bool_] | None = None) -> None:
        """Advance the robots (those where ``active`` holds) by one control period."""
        chosen = np.arange(len(self.robots)) if active is None else np.flatnonzero(active)
        if not len(chosen):
            return
        models = [self._models[i] for i in chosen]
        state, _ = self._rollout.rollout(
            models, self._datas, self._state[chosen], self._ctrl[chosen],
            nstep=self.substeps, initial_warmstart=self._warm[chosen],
        )  # fmt: skip
        self._state[chosen] = state[:, -1, :]
        self.steps[chosen] += 1

    def close(self) -> None:
        """Stop MuJoCo's threads and every robot."""
        if self._rollout is not None:
            self._rollout.close()
            self._rollout = None
        for robot in self.robots:
            robot.close()
