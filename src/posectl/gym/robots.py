"""N robots of one posectl backend as N episodes: what both environments step.

The single environment is N = 1; the vector environment N robots stepped together on
the backend :func:`posectl.jobs.make_backend` gives for N (the kinematic arrays, MuJoCo's
packed groups). Each robot keeps its own episode clock, so that robots restarted at
different steps are each truncated at the time limit of their own episode.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..backends import Backend, make_backend
from ..backends.kinematic import KinematicBackend
from ..config import Config
from ..errors import ConfigError
from .task import CaseStream, Task, goal_vectors, pose_option

__all__ = ["Robots", "Step"]

FloatArray = NDArray[np.float64]
Step = tuple[dict[str, FloatArray], FloatArray, NDArray[np.bool_], NDArray[np.bool_]]
"""Observations, rewards, terminations, truncations of N robots."""


def _fresh_seed() -> int:
    """A seed from the operating system's entropy (Gymnasium's ``reset(seed=None)``)."""
    return int(np.random.SeedSequence().generate_state(1)[0])


class Robots:
    """N robots driving to their goals on one backend (see the module docstring).

    Parameters
    ----------
    config : Config
        The posectl configuration (its backend, robot, control period, time limit,
        tolerances).
    n : int
        Robots (episodes) stepped together.
    reward, action : str
        See :data:`~posectl.gym.task.REWARDS`, :data:`~posectl.gym.task.ACTIONS`.
    """

    def __init__(self, config: Config, n: int, reward: str, action: str) -> None:
        if n < 1:
            raise ConfigError(f"num_envs = {n}: expected an integer >= 1")
        if n > 1 and config.run.backend == KinematicBackend.name:
            k = config.kinematic
            if k.wheel_accel_limit > 0.0 or k.noise_xy > 0.0 or k.noise_yaw > 0.0:
                # A kinematic robot's whole state is then more than its pose, and the
                # contract resets all robots at once (see _reset_robots).
                raise ConfigError(
                    "the vector env on the kinematic backend needs [kinematic] "
                    "wheel_accel_limit, noise_xy and noise_yaw = 0"
                )
        self.config = config
        self.backend: Backend = make_backend(config)
        if self.backend.max_robots is not None and n > self.backend.max_robots:
            self.backend.close()
            raise ConfigError(
                f"the {self.backend.name} backend simulates {self.backend.max_robots} robot(s): "
                f"num_envs = {n}; use the kinematic or mujoco backend"
            )
        self.task = Task.of(config, self.backend, reward, action)
        self.n = n
        self.starts = np.zeros((n, 3))
        self.goals = np.zeros((n, 3))
        self.desired = goal_vectors(self.goals)
        self.poses = np.zeros((n, 3))
        self.sent = np.zeros((n, 2))
        self.steps = np.zeros(n, dtype=np.int64)
        self.cases = CaseStream(_fresh_seed())
        self.started = False

    @property
    def time_s(self) -> FloatArray:
        """Each episode's simulated time, s."""
        return np.asarray(self.steps * self.task.dt_s, dtype=np.float64)

    def reset(
        self,
        mask: NDArray[np.bool_] | None = None,
        seed: int | None = None,
        options: Mapping[str, Any] | None = None,
    ) -> dict[str, FloatArray]:
        """Start new episodes for the robots where ``mask`` holds (None: all).

        ``seed`` restarts the stream of random cases (:class:`CaseStream`); options
        ``start`` and ``goal`` (x m, y m, yaw deg; one row for all, or one per robot
        reset) replace the drawn ones. Returns the observations of all robots.
        """
        options = dict(options or {})
        unknown = set(options) - {"start", "goal", "reset_mask"}
        if unknown:
            raise ConfigError(
                f"reset options {sorted(unknown)}: unknown; expected start, goal, reset_mask"
            )
        every = mask is None or bool(np.all(mask))
        if not self.started and not every:
            raise ConfigError("reset_mask: the first reset starts every robot (no mask)")
        chosen = np.ones(self.n, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
        if chosen.shape != (self.n,):
            raise ConfigError(f"reset_mask of shape {chosen.shape}: expected ({self.n},) bools")
        if seed is not None:
            self.cases = CaseStream(int(seed))
        count = int(np.count_nonzero(chosen))
        starts, goals = self.cases.take(count)
        for key, target in (("start", starts), ("goal", goals)):
            if key in options:
                given = pose_option(options[key], key)
                if len(given) not in (1, count):
                    raise ConfigError(
                        f"options[{key!r}]: {len(given)} rows for {count} robots reset"
                    )
                target[:] = given
        self.starts[chosen], self.goals[chosen] = starts, goals
        self.desired = goal_vectors(self.goals)
        self.poses = _reset_robots(self.backend, chosen, self.starts, every)
        self.sent = np.where(chosen[:, None], 0.0, self.sent)
        self.steps[chosen] = 0
        self.started = True
        return self.task.observe(self.poses, self.goals, self.sent, self.desired)

    def step(self, actions: Any) -> Step:
        """Command every robot's action (N, 2), advance one control period; each robot's
        observation, reward, termination (posectl's goal check) and truncation (the
        time limit)."""
        wheels = self.task.wheels(actions)
        if wheels.shape[0] != self.n:
            raise ValueError(f"actions for {wheels.shape[0]} robots; expected {self.n}")
        self.backend.command(wheels)
        self.backend.step()
        self.poses = self.backend.localize()
        self.sent = wheels
        self.steps += 1
        observation = self.task.observe(self.poses, self.goals, self.sent, self.desired)
        # the reward and the goal check of the observed goals, as compute_reward has them
        errors = self.task.errors(observation["achieved_goal"], observation["desired_goal"])
        terminated = self.task.reached(*errors)
        truncated = self.task.truncated(self.time_s) & ~terminated
        return observation, self.task.rewards(*errors, terminated), terminated, truncated

    def close(self) -> None:
        """Stop the robots and release the simulator."""
        self.backend.close()


def _reset_robots(
    backend: Backend, chosen: NDArray[np.bool_], starts: FloatArray, every: bool
) -> FloatArray:
    """Put the ``chosen`` robots at rest at their ``starts`` (N, 3); the others go on
    untouched. Returns every robot's localized pose.

    The Backend contract resets all robots at once (``Backend.reset``), which is a
    partial reset where a robot's whole state is its pose: the kinematic backend
    without an acceleration limit or noise, the others reset where they stand. MuJoCo
    keeps velocities, contacts and the solver's warm start per robot: its
    ``reset_robots`` settles the chosen robots as its reset does and leaves the others.
    """
    if every:
        return np.array(backend.reset(starts), dtype=float)
    from ..backends.kinematic import KinematicBackend

    if isinstance(backend, KinematicBackend):
        where = np.where(chosen[:, None], starts, backend.ground_truth())
        return np.array(backend.reset(where), dtype=float)
    from ..backends.mujoco import MujocoBackend

    if isinstance(backend, MujocoBackend):
        return np.array(backend.reset_robots(chosen, starts), dtype=float)
    raise ConfigError(f"the {backend.name} backend cannot restart some robots alone")
