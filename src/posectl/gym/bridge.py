"""The bridge both ways: a posectl controller acting in the environment
(:class:`ControllerPolicy`), any policy acting as a posectl controller
(:class:`PolicyController`), and both graded on a suite as the bench grades a law
(:func:`grade`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..backends import make_backend
from ..config import Config
from ..control.common import command
from ..control.contract import Command, Controller, ControllerBase
from ..evaluate.metrics import CaseMetrics, measure
from ..evaluate.suites import resolve_suite
from ..jobs import control_setup, make_controller, make_progress
from ..loop import drive_batch
from .task import Task, poses_of

__all__ = ["ControllerPolicy", "Grade", "Policy", "PolicyController", "grade"]

FloatArray = NDArray[np.float64]
Policy = Callable[[Mapping[str, FloatArray]], Any]
"""A policy: observations (a dict of (N, ...) arrays, the env's) to actions (N, 2)."""


class ControllerPolicy:
    """A posectl controller acting in the environment: ``policy(obs) -> action``.

    Parameters
    ----------
    controller : Controller
        Any posectl controller (``posectl.jobs.make_controller(config, robot, plant)``).
    env : PoseControlEnv or PoseControlVectorEnv (or a wrapper of one)
        Where it acts: its wheel speed limit and action kind.

    The controller sees the poses and goals of the observation (yaw from its cos and
    sin) and its wheel speeds are turned into actions. Its state starts afresh (its
    ``reset``) whenever a robot's goal changes; the Controller contract resets every
    robot at once, so in a vector env a restarted robot restarts the others' latches.
    """

    def __init__(self, controller: Controller, env: Any) -> None:
        self.controller = controller
        self.task: Task = env.unwrapped.task if hasattr(env, "unwrapped") else env.task
        self._goals: FloatArray | None = None

    def __call__(self, observation: Mapping[str, Any]) -> FloatArray:
        achieved = np.asarray(observation["achieved_goal"], dtype=float)
        single = achieved.ndim == 1
        poses = poses_of(achieved)
        goals = poses_of(np.asarray(observation["desired_goal"], dtype=float))
        if (
            self._goals is None
            or self._goals.shape != goals.shape
            or not np.array_equal(self._goals, goals)
        ):
            self.controller.reset(goals)
            self._goals = goals
        wheels = self.controller.step(poses, self._goals).wheels
        actions = self.task.actions(wheels)
        return actions[0] if single else actions


class PolicyController(ControllerBase):
    """Any policy as a posectl controller (the Controller contract), so that the loop,
    ``run_batch``'s machinery and :func:`grade` drive it as they drive the lecture law.

    Parameters
    ----------
    policy : callable
        Observations (the env's dict of (N, ...) arrays) to actions (N, 2) in [-1, 1].
    task : Task
        The env's task (``env.unwrapped.task``): how actions become wheel speeds, and
        the goal check that ends a run (``reached``).

    It builds the observation the env would give at each pose (the wheel speeds it
    sent last included), so a policy sees in posectl's loop what it saw in training.
    """

    name = "policy"
    modes: tuple[str, ...] = ("drive", "reached", "stop")
    columns: tuple[str, ...] = ("action_0", "action_1")

    def __init__(self, policy: Policy, task: Task) -> None:
        self.policy = policy
        self.task = task
        self._sent = np.zeros((0, 2))

    def reset(self, goals: FloatArray) -> None:
        self._sent = np.zeros((len(goals), 2))

    def step(self, poses: FloatArray, goals: FloatArray) -> Command:
        if len(self._sent) != len(poses):
            self.reset(goals)
        observation = self.task.observe(poses, goals, self._sent)
        done = self.task.success(observation["achieved_goal"], observation["desired_goal"])
        actions = np.asarray(self.policy(observation), dtype=np.float64).reshape(-1, 2)
        wheels = np.where(done[:, None], 0.0, self.task.wheels(actions))
        self._sent = wheels
        columns = {"action_0": actions[:, 0], "action_1": actions[:, 1]}
        return command(wheels[:, 0], wheels[:, 1], self.task.robot, done.astype(np.int8), done,
                       1.0, columns)  # fmt: skip


@dataclass(frozen=True)
class Grade:
    """A controller's results on a suite, per case (the bench's metrics).

    Attributes
    ----------
    label : str
        What was graded.
    metrics : list of CaseMetrics
        One per case, as ``posectl bench`` measures a run.
    wall_time_s : float
        How long the runs took, s.
    """

    label: str
    metrics: list[CaseMetrics]
    wall_time_s: float

    @property
    def success_rate(self) -> float:
        """Fraction of the cases reached."""
        return float(np.mean([m.reached for m in self.metrics]))

    def quantile(self, q: float, name: str = "time_over_tlb") -> float:
        """The ``q`` quantile (0 to 1) of a metric over the reached cases (NaN where none)."""
        values = [getattr(m, name) for m in self.metrics if m.reached]
        return float(np.quantile(values, q)) if values else float("nan")

    def median(self, name: str = "time_over_tlb") -> float:
        """The median of a metric over the reached cases (NaN where none)."""
        return self.quantile(0.5, name)


def grade(
    config: Config,
    suite: str = "random:200:0",
    controller: Callable[[Any], Controller] | None = None,
    label: str = "",
) -> Grade:
    """Drive every case of ``suite`` at once on ``config``'s backend and measure each run
    as the bench does (:func:`posectl.evaluate.metrics.measure`: reached, time / T_LB, ...).

    ``controller`` builds the controller from the backend (for example ``lambda plant:
    PolicyController(policy, task)``); None: ``config``'s law (``make_controller``). The
    time limit and the divergence check are ``config``'s, as in ``posectl bench``.
    """
    cases = resolve_suite(suite).cases
    starts = np.concatenate([case.start_pose.as_row() for case in cases])
    goals = np.concatenate([case.goal_pose.as_row() for case in cases])
    plant = make_backend(config)
    try:
        law = (
            make_controller(config, plant.robot, plant) if controller is None else controller(plant)
        )
        batch = drive_batch(plant, law, goals, starts=starts, time_limit=config.run.time_limit,
                            progress=make_progress(config, law), record=True)  # fmt: skip
    finally:
        plant.close()
        limit = control_setup(config, plant.robot, plant).wheel_speed_max_rad_s
    metrics = [measure(batch.run(i), limit) for i in range(batch.n)]
    return Grade(label or getattr(law, "name", "controller"), metrics, batch.wall_time_s)
