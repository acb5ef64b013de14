"""``PoseControlEnv`` (one robot) and ``PoseControlVectorEnv`` (N robots stepped
together): the P3DX driving to a goal pose, in Gymnasium's GoalEnv shape (docs/gym.md).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numpy.typing import NDArray

from ..config import Config, load_config
from ..errors import ConfigError
from .render import Renderer
from .robots import Robots
from .task import Task, info_column

__all__ = ["RENDER_MODES", "PoseControlEnv", "PoseControlVectorEnv", "env_config"]

FloatArray = NDArray[np.float64]
RENDER_MODES = ("rgb_array", "human")
BACKENDS = ("kinematic", "mujoco")


def env_config(backend: str, config: Config | str | Path | None) -> Config:
    """The posectl configuration of an environment: ``config`` (a Config, a TOML path,
    or None for the defaults) on ``backend``."""
    if backend not in BACKENDS:
        raise ConfigError(f"backend {backend!r}: expected one of {', '.join(BACKENDS)}")
    if config is None:
        base = load_config()
    elif isinstance(config, Config):
        base = config
    else:
        base = load_config(Path(config))
    return base.updated({"run": {"backend": backend, "realtime": False}})


class _GoalFunctions:
    """GoalEnv's functions over batches, shared by both environments."""

    task: Task

    def compute_reward(self, achieved_goal: Any, desired_goal: Any, info: Any) -> Any:
        """The reward of ``achieved_goal`` under ``desired_goal`` ((..., 4) each; a batch
        of relabelled goals as HER passes them): what the steps gave."""
        return self.task.reward_of(achieved_goal, desired_goal)

    def compute_terminated(self, achieved_goal: Any, desired_goal: Any, info: Any) -> Any:
        """True where posectl's goal check holds (the episode ended: reached)."""
        return self.task.success(achieved_goal, desired_goal)

    def compute_truncated(self, achieved_goal: Any, desired_goal: Any, info: Any) -> Any:
        """True where the episode's time (``info["time_s"]``) reached the time limit and
        the goal is not reached; False where the info carries no time."""
        time_s = info_column(info, "time_s")
        reached = self.task.success(achieved_goal, desired_goal)
        if time_s is None:
            return np.zeros_like(reached)
        return self.task.truncated(np.broadcast_to(time_s, reached.shape)) & ~reached


class PoseControlEnv(_GoalFunctions, gym.Env[Any, Any]):
    """The P3DX driving to a goal pose on a posectl backend (``posectl/PoseControl-v0``).

    Parameters
    ----------
    backend : str
        ``kinematic`` (the default here) or ``mujoco``.
    config : Config, str, Path or None
        The posectl configuration or its TOML file: the robot, the control period,
        ``[run] time_limit`` (truncation), ``[control] e_tol`` and ``yaw_tol`` (the goal
        check), ``phi_norm`` (with max_wheel_speed, the wheel speed limit).
    reward : str
        ``dense`` (minus the T_LB still to go, s) or ``sparse`` (0 reached, else -1).
    action : str
        ``wheels`` ([phi_r, phi_l] / limit) or ``twist`` ((v, omega) / their limits).
    render_mode : str or None
        ``rgb_array`` or ``human`` (posectl's top-down view of the run).

    ``reset(seed=S)`` draws the cases of ``random:N:S`` in turn; ``options={"start":
    (x, y, yaw_deg), "goal": ...}`` gives either. ``info["is_success"]`` is the goal
    check; ``info["time_s"]`` the episode's simulated time.
    """

    metadata: dict[str, Any] = {"render_modes": list(RENDER_MODES), "render_fps": 20}  # noqa: RUF012

    def __init__(
        self,
        backend: str = "kinematic",
        config: Config | str | Path | None = None,
        reward: str = "dense",
        action: str = "wheels",
        render_mode: str | None = None,
    ) -> None:
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ConfigError(
                f"render_mode {render_mode!r}: expected one of {', '.join(RENDER_MODES)}"
            )
        self.config = env_config(backend, config)
        self.robots = Robots(self.config, 1, reward, action)
        self.task = self.robots.task
        self.render_mode = render_mode
        self.observation_space = self.task.observation_space()
        self.action_space = self.task.action_space()
        self.metadata = {**self.metadata, "render_fps": round(1.0 / self.task.dt_s)}
        self._renderer: Renderer | None = None

    @property
    def wheel_speed_limit(self) -> float:
        """What an action of 1 commands a wheel, rad/s (min(phi_norm, max_wheel_speed))."""
        return self.task.wheel_speed_limit_rad_s

    @property
    def backend(self) -> Any:
        """The posectl backend (:class:`posectl.backends.Backend`) the robot runs on."""
        return self.robots.backend

    def _one(self, observation: Mapping[str, FloatArray]) -> dict[str, FloatArray]:
        return {key: value[0].copy() for key, value in observation.items()}

    def _info(self, success: bool) -> dict[str, Any]:
        return {"is_success": success, "time_s": float(self.robots.time_s[0])}

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, FloatArray], dict[str, Any]]:
        super().reset(seed=seed)
        if seed is None and not self.robots.started:
            seed = int(self.np_random.integers(2**31))
        observation = self._one(self.robots.reset(None, seed, options))
        success = bool(self.task.success(observation["achieved_goal"], observation["desired_goal"]))
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self.render_mode == "human":
            self.render()
        return observation, self._info(success)

    def step(self, action: Any) -> tuple[dict[str, FloatArray], float, bool, bool, dict[str, Any]]:
        observation, reward, terminated, truncated = self.robots.step(np.reshape(action, (1, 2)))
        if self._renderer is not None:
            self._renderer.add(self.robots)
        if self.render_mode == "human":
            self.render()
        success = bool(terminated[0])
        return (self._one(observation), float(reward[0]), success, bool(truncated[0]),
                self._info(success))  # fmt: skip

    def render(self) -> NDArray[np.uint8] | None:
        """The frame of the robot now (``rgb_array``: an RGB array; ``human``: shown in a
        window); None without a render mode."""
        if self.render_mode is None:
            gym.logger.warn("render() without a render_mode: pass render_mode='rgb_array'")
            return None
        if self._renderer is None:
            self._renderer = Renderer(self.robots, human=self.render_mode == "human")
        frame = self._renderer.frame(self.robots)
        return frame if self.render_mode == "rgb_array" else None

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        self.robots.close()


class PoseControlVectorEnv(_GoalFunctions, VectorEnv[dict[str, FloatArray], Any, Any]):
    """``num_envs`` robots stepped together on one posectl backend (the kinematic
    arrays, MuJoCo's packed groups): ``gym.make_vec("posectl/PoseControl-v0", n,
    vectorization_mode="vector_entry_point")``.

    Autoreset is Gymnasium's NEXT_STEP: the step after a robot's episode ended starts
    its next one (its action then is ignored; reward 0, not terminated, not
    truncated). ``reset(options={"reset_mask": mask})`` restarts the robots where
    ``mask`` holds. The keyword arguments are :class:`PoseControlEnv`'s.
    """

    metadata: dict[str, Any] = {  # noqa: RUF012 - Gymnasium reads it off the class
        "autoreset_mode": AutoresetMode.NEXT_STEP,
        "render_modes": [],
    }

    def __init__(
        self,
        num_envs: int = 1,
        backend: str = "kinematic",
        config: Config | str | Path | None = None,
        reward: str = "dense",
        action: str = "wheels",
        render_mode: str | None = None,
        max_episode_steps: int | None = None,
    ) -> None:
        if render_mode is not None:
            raise ConfigError("render_mode: the vector env does not render; use PoseControlEnv")
        if max_episode_steps is not None:
            raise ConfigError(
                "max_episode_steps: the episodes end at [run] time_limit of the config"
            )
        self.config = env_config(backend, config)
        self.robots = Robots(self.config, int(num_envs), reward, action)
        self.task = self.robots.task
        self.num_envs = int(num_envs)
        self.single_observation_space = self.task.observation_space()
        self.single_action_space = self.task.action_space()
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._autoreset = np.zeros(self.num_envs, dtype=bool)

    @property
    def wheel_speed_limit(self) -> float:
        """What an action of 1 commands a wheel, rad/s (min(phi_norm, max_wheel_speed))."""
        return self.task.wheel_speed_limit_rad_s

    def _infos(self, success: NDArray[np.bool_]) -> dict[str, Any]:
        every = np.ones(self.num_envs, dtype=bool)
        return {"is_success": success, "_is_success": every,
                "time_s": self.robots.time_s, "_time_s": every}  # fmt: skip

    def reset(
        self,
        *,
        seed: int | Sequence[int] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[dict[str, FloatArray], dict[str, Any]]:
        """Start every robot's episode (or those of ``options["reset_mask"]``); ``seed``
        (one int) restarts the stream of cases drawn as ``random:N:SEED``."""
        if seed is not None and not isinstance(seed, int | np.integer):
            raise ConfigError("seed: one integer for the vector env (the cases' stream)")
        super().reset(seed=None if seed is None else int(seed))
        if seed is None and not self.robots.started:
            seed = int(self.np_random.integers(2**31))
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        observation = self.robots.reset(mask, None if seed is None else int(seed), options)
        chosen = np.ones(self.num_envs, dtype=bool) if mask is None else np.asarray(mask)
        self._autoreset = self._autoreset & ~chosen
        success = self.task.success(observation["achieved_goal"], observation["desired_goal"])
        return observation, self._infos(success)

    def step(
        self, actions: Any
    ) -> tuple[dict[str, FloatArray], FloatArray, NDArray[np.bool_], NDArray[np.bool_],
               dict[str, Any]]:  # fmt: skip
        restart = self._autoreset
        actions = np.asarray(actions, dtype=np.float64).reshape(self.num_envs, 2)
        if np.count_nonzero(restart):
            actions = np.where(restart[:, None], 0.0, actions)
        observation, reward, terminated, truncated = self.robots.step(actions)
        if np.count_nonzero(restart):
            observation = self.robots.reset(restart)
            reward = np.where(restart, 0.0, reward)
            terminated, truncated = terminated & ~restart, truncated & ~restart
        self._autoreset = terminated | truncated
        return observation, reward, terminated, truncated, self._infos(terminated)

    def close_extras(self, **kwargs: Any) -> None:
        self.robots.close()
