"""MuJoCo in batches: robots stepped together by mujoco.rollout follow the trajectories
they follow alone."""

from __future__ import annotations

import numpy as np

from posectl.backends.mujoco.backend import MujocoBackend
from posectl.backends.mujoco.batch import MujocoBatch
from posectl.geometry import Pose


def test_a_batch_steps_each_robot_as_it_steps_alone() -> None:
    starts = [Pose(0.0, 0.0, 0.0), Pose(100.0, -50.0, 0.5), Pose(-250.0, 400.0, -3.0)]
    singles = [MujocoBackend() for _ in starts]
    batch = MujocoBatch([MujocoBackend() for _ in starts], threads=2)
    try:
        for single, start in zip(singles, starts, strict=True):
            single.reset(start)
        poses = batch.reset(starts)
        first = np.array([[p.x, p.y, p.yaw] for p in (s.ground_truth() for s in singles)])
        assert np.abs(poses - first).max() < 1e-15  # the same reset
        commands = np.random.default_rng(7).uniform(-2.0, 6.0, (120, len(starts), 2))
        active = np.array([True, True, False])
        for k, wheels in enumerate(commands):
            moving = active if k >= 100 else np.ones(3, dtype=bool)  # the last one stops
            for i, single in enumerate(singles):
                if moving[i]:
                    single.command(*wheels[i])
                    single.step()
            batch.command(wheels)
            batch.step(moving)
        alone = np.array([[p.x, p.y, p.yaw] for p in (s.ground_truth() for s in singles)])
        assert np.abs(batch.localize() - alone).max() < 1e-9
        assert list(batch.steps) == [120, 120, 100]
        assert np.hypot(*(alone[0, :2] - first[0, :2])) > 0.5  # it did move
    finally:
        batch.close()
        for single in singles:
            single.close()
