"""Gymnasium environments of posectl: learn a pose controller, and grade it with the
lecture law's yardstick (docs/gym.md). Needs the ``gym`` extra.

Importing the package registers ``posectl/PoseControl-v0`` (``gym.register_envs(
posectl.gym)`` also works)::

    import gymnasium as gym
    import posectl.gym

    env = gym.make("posectl/PoseControl-v0", backend="kinematic", reward="dense")
    envs = gym.make_vec("posectl/PoseControl-v0", 4096, vectorization_mode="vector_entry_point")

It sits above the loop, as the jobs do: nothing in posectl imports it.
"""

from __future__ import annotations

import gymnasium as gym

from .bridge import ControllerPolicy, Grade, Policy, PolicyController, grade
from .env import PoseControlEnv, PoseControlVectorEnv, env_config
from .task import ACTIONS, OBSERVATION, REWARDS, CaseStream, Task

__all__ = [
    "ACTIONS",
    "ENV_ID",
    "OBSERVATION",
    "REWARDS",
    "CaseStream",
    "ControllerPolicy",
    "Grade",
    "Policy",
    "PolicyController",
    "PoseControlEnv",
    "PoseControlVectorEnv",
    "Task",
    "env_config",
    "grade",
]

ENV_ID = "posectl/PoseControl-v0"
"""The environment's id in Gymnasium's registry."""

if ENV_ID not in gym.registry:
    gym.register(
        id=ENV_ID,
        entry_point="posectl.gym.env:PoseControlEnv",
        vector_entry_point="posectl.gym.env:PoseControlVectorEnv",
        disable_env_checker=False,
    )
