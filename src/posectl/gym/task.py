"""The task the environments pose, as arrays over N robots: observations, actions,
rewards and the goal check, from a posectl configuration.

Everything here is a function of arrays with the robot index first, so that the
single environment (N = 1), the vector environment (N robots stepping together) and
:class:`~posectl.gym.bridge.PolicyController` (a policy inside posectl's own loop)
compute the same observation from the same poses, and ``compute_reward`` on a batch
of relabelled goals (HER) gives what the steps gave.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from ..backends import Backend
from ..cases import Case, random_cases
from ..config import Config
from ..control.checks import GoalChecker
from ..control.common import common_scale, twist_to_wheels
from ..control.law import pose_error
from ..control.tolerance import SquareTolerance
from ..errors import ConfigError
from ..geometry import distance_m
from ..jobs import control_setup
from ..limits import LIMIT, pose_out_of_range
from ..robot import DiffDriveRobot

__all__ = ["ACTIONS", "OBSERVATION", "REWARDS", "CaseStream", "Task", "goal_vectors", "poses_of"]

FloatArray = NDArray[np.float64]

REWARDS = ("dense", "sparse")
"""``dense``: minus the time T_LB still needed to the goal, s (per step); ``sparse``:
0 on success, -1 otherwise (Gymnasium-Robotics' convention)."""

ACTIONS = ("wheels", "twist")
"""``wheels``: [phi_r, phi_l] as fractions of the wheel speed limit; ``twist``: (v,
omega) as fractions of their limits, brought within the wheel limit by one common
factor (the path's curvature kept, as the lecture's normalization does)."""

OBSERVATION = (
    "x_m", "y_m", "cos_yaw", "sin_yaw",  # achieved_goal
    "phi_r_frac", "phi_l_frac",  # the wheel speeds sent last, fractions of the limit
    "goal_forward_m", "goal_left_m",  # the goal's position in the robot's frame
    "cos_e_yaw", "sin_e_yaw",  # the heading still to turn
    "distance_m",  # to the goal
)  # fmt: skip
"""The ``observation`` vector's entries, in order (float64: x and y of a goal 1 km from
the origin keep millimetres)."""


def goal_vectors(poses: FloatArray) -> FloatArray:
    """Poses (N, 3) (x m, y m, yaw rad) as GoalEnv goals (N, 4): x, y, cos yaw, sin yaw."""
    out = np.empty((len(poses), 4))
    out[:, :2] = poses[:, :2]
    np.cos(poses[:, 2], out=out[:, 2])
    np.sin(poses[:, 2], out=out[:, 3])
    return out


def poses_of(goals: FloatArray) -> FloatArray:
    """GoalEnv goals (N, 4) back as poses (N, 3), yaw = atan2(sin, cos) rad."""
    goals = np.asarray(goals, dtype=float).reshape(-1, 4)
    return np.column_stack([goals[:, 0], goals[:, 1], np.arctan2(goals[:, 3], goals[:, 2])])


@dataclass(frozen=True)
class Task:
    """What the environment takes from a posectl configuration, as ``posectl run`` has it.

    Attributes
    ----------
    robot : DiffDriveRobot
        R and L as the backend knows them.
    dt_s : float
        Control period, s (the backend's).
    time_limit_s : float
        ``[run] time_limit``: an episode still running then is truncated.
    e_tol_m, yaw_tol_rad : float
        The goal check's tolerances: the handout's square of half-width e_tol, and the
        heading within yaw_tol.
    wheel_speed_limit_rad_s : float
        ``min(phi_norm, max_wheel_speed)``: what an action of 1 commands, and the
        limit of T_LB.
    reward, action : str
        One of :data:`REWARDS`, one of :data:`ACTIONS`.
    """

    robot: DiffDriveRobot
    dt_s: float
    time_limit_s: float
    e_tol_m: float
    yaw_tol_rad: float
    wheel_speed_limit_rad_s: float
    reward: str = "dense"
    action: str = "wheels"

    @classmethod
    def of(cls, config: Config, plant: Backend, reward: str, action: str) -> Task:
        """The task of ``config`` on ``plant`` (its robot, its control period)."""
        if reward not in REWARDS:
            raise ConfigError(f"reward {reward!r}: expected one of {', '.join(REWARDS)}")
        if action not in ACTIONS:
            raise ConfigError(f"action {action!r}: expected one of {', '.join(ACTIONS)}")
        setup = control_setup(config, plant.robot, plant)
        return cls(
            plant.robot,
            dt_s=setup.dt_s,
            time_limit_s=config.run.time_limit,
            e_tol_m=config.control.e_tol,
            yaw_tol_rad=setup.yaw_tol_rad,
            wheel_speed_limit_rad_s=setup.wheel_speed_max_rad_s,
            reward=reward,
            action=action,
        )

    # -- spaces -----------------------------------------------------------------------
    def observation_space(self) -> spaces.Dict:
        """One robot's observation space: GoalEnv's Dict of float64 boxes."""
        # positions within posectl's bounds on a pose (LIMIT m), offsets within 3 LIMIT
        goal_low = np.array([-LIMIT, -LIMIT, -1.0, -1.0])
        goal_high = -goal_low
        high = np.array([LIMIT, LIMIT, 1, 1, 1, 1, 3 * LIMIT, 3 * LIMIT, 1, 1, 3 * LIMIT], float)
        low = -high
        low[10] = 0.0
        return spaces.Dict(
            {
                "observation": spaces.Box(low, high, dtype=np.float64),
                "achieved_goal": spaces.Box(goal_low, goal_high, dtype=np.float64),
                "desired_goal": spaces.Box(goal_low, goal_high, dtype=np.float64),
            }
        )

    def action_space(self) -> spaces.Box:
        """One robot's action space: Box(-1, 1, (2,)) (see :data:`ACTIONS`), float64: a
        controller's wheel speeds pass through it to the last bit."""
        return spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float64)

    # -- actions ------------------------------------------------------------------------
    def wheels(self, actions: Any) -> FloatArray:
        """Actions (N, 2) (clipped to [-1, 1]) as wheel speeds (N, 2) [phi_r, phi_l], rad/s."""
        a = np.clip(np.asarray(actions, dtype=np.float64).reshape(-1, 2), -1.0, 1.0)
        limit = self.wheel_speed_limit_rad_s
        if self.action == "wheels":
            return a * limit
        r, half_track = self.robot.wheel_radius, self.robot.half_track
        v, omega = a[:, 0] * r * limit, a[:, 1] * r * limit / half_track
        phi_r, phi_l = twist_to_wheels(v, omega, r, half_track)
        scale = common_scale(phi_r, phi_l, limit)
        return np.column_stack([phi_r * scale, phi_l * scale])

    def actions(self, wheels: FloatArray) -> FloatArray:
        """Wheel speeds (N, 2) rad/s as the actions that command them (the inverse of
        :meth:`wheels` within the limits)."""
        fraction = np.asarray(wheels, dtype=np.float64) / self.wheel_speed_limit_rad_s
        if self.action == "wheels":
            return fraction
        # v / (R limit) and omega / (R limit / L): forward kinematics over the limits
        return np.column_stack(
            [0.5 * (fraction[:, 0] + fraction[:, 1]), 0.5 * (fraction[:, 0] - fraction[:, 1])]
        )

    # -- observations, goal check, rewards ---------------------------------------------------
    def observe(
        self,
        poses: FloatArray,
        goals: FloatArray,
        sent: FloatArray,
        desired: FloatArray | None = None,
    ) -> dict[str, Any]:
        """The observations (a dict of (N, ...) float64 arrays) of robots at ``poses``
        (N, 3) driving to ``goals`` (N, 3) that were last sent wheel speeds ``sent``
        (N, 2) rad/s (see :data:`OBSERVATION`); ``desired``: ``goal_vectors(goals)``
        where the caller keeps it."""
        x, y, yaw = poses[:, 0], poses[:, 1], poses[:, 2]
        e_x, e_y, e_yaw, _ = pose_error(x, y, yaw, goals[:, 0], goals[:, 1], goals[:, 2])
        vector = np.empty((len(poses), len(OBSERVATION)))
        vector[:, 0], vector[:, 1] = x, y
        cos_yaw, sin_yaw = np.cos(yaw, out=vector[:, 2]), np.sin(yaw, out=vector[:, 3])
        np.divide(sent, self.wheel_speed_limit_rad_s, out=vector[:, 4:6])
        vector[:, 6] = cos_yaw * e_x + sin_yaw * e_y
        vector[:, 7] = cos_yaw * e_y - sin_yaw * e_x
        np.cos(e_yaw, out=vector[:, 8])
        np.sin(e_yaw, out=vector[:, 9])
        vector[:, 10] = distance_m(e_x, e_y)
        wanted = goal_vectors(goals) if desired is None else desired.copy()
        return {
            "observation": vector,
            "achieved_goal": vector[:, :4].copy(),
            "desired_goal": wanted,
        }

    def errors(self, achieved: Any, desired: Any) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The lecture's pose errors (:func:`~posectl.control.law.pose_error`) of GoalEnv
        goals (..., 4): e_x, e_y (m, world frame) and e_yaw (rad), each of shape (...)."""
        a, d = np.asarray(achieved, dtype=float), np.asarray(desired, dtype=float)
        shape = np.broadcast_shapes(a.shape, d.shape)[:-1]
        a, d = np.broadcast_to(a, (*shape, 4)), np.broadcast_to(d, (*shape, 4))
        e_x, e_y, e_yaw, _ = pose_error(
            a[..., 0], a[..., 1], np.arctan2(a[..., 3], a[..., 2]),
            d[..., 0], d[..., 1], np.arctan2(d[..., 3], d[..., 2]),
        )  # fmt: skip
        return e_x, e_y, e_yaw

    def reached(self, e_x: Any, e_y: Any, e_yaw: Any) -> NDArray[np.bool_]:
        """posectl's goal check on pose errors: inside the handout's square of e_tol
        (:class:`~posectl.control.tolerance.SquareTolerance`) and the heading within
        yaw_tol (:class:`~posectl.control.checks.GoalChecker`)."""
        inside = SquareTolerance(self.e_tol_m).inside(e_x, e_y, None)
        return np.asarray(GoalChecker(self.yaw_tol_rad).reached(e_yaw, inside), dtype=bool)

    def tlb_s(self, e_x: Any, e_y: Any, e_yaw: Any) -> FloatArray:
        """T_LB still needed for pose errors, s (:func:`posectl.evaluate.bounds.tlb_time`
        over arrays: (distance + L |wrapped heading change|) / (R limit))."""
        speed = self.robot.wheel_radius * self.wheel_speed_limit_rad_s
        tlb = (distance_m(e_x, e_y) + self.robot.half_track * np.abs(e_yaw)) / speed
        return np.asarray(tlb, dtype=np.float64)

    def rewards(self, e_x: Any, e_y: Any, e_yaw: Any, reached: Any) -> FloatArray:
        """The rewards for pose errors (see :data:`REWARDS`), ``reached`` their goal check."""
        if self.reward == "sparse":
            return np.asarray(reached, dtype=np.float64) - 1.0
        return -self.tlb_s(e_x, e_y, e_yaw)

    def success(self, achieved: Any, desired: Any) -> NDArray[np.bool_]:
        """posectl's goal check (:meth:`reached`) on GoalEnv goals (..., 4)."""
        return self.reached(*self.errors(achieved, desired))

    def reward_of(self, achieved: Any, desired: Any) -> FloatArray:
        """The reward of reaching ``achieved`` with goal ``desired`` (batches of (..., 4))."""
        errors = self.errors(achieved, desired)
        return self.rewards(*errors, self.reached(*errors))

    def truncated(self, time_s: Any) -> NDArray[np.bool_]:
        """True where an episode's simulated time ``time_s`` has reached the time limit
        (as the loop ends a run with ``timeout``)."""
        return np.asarray(np.asarray(time_s, dtype=float) >= self.time_limit_s - 1e-9)


def info_column(info: Mapping[str, Any] | Sequence[Mapping[str, Any]] | None, key: str) -> Any:
    """``info[key]`` of a vector env's info dict, or stacked from a list of single infos
    (as HER implementations pass them); None where it is missing."""
    if info is None:
        return None
    if isinstance(info, Mapping):
        return info.get(key)
    values = [one.get(key) for one in info]
    return None if any(value is None for value in values) else np.asarray(values)


class CaseStream:
    """Random cases drawn as ``random:N:SEED`` draws them
    (:func:`posectl.cases.random_cases`): the k-th case drawn after a seed is case k of
    ``random:N:SEED`` for any N > k."""

    def __init__(self, seed: int) -> None:
        self.seed = seed
        self._cases: list[Case] = []
        self._next = 0

    def take(self, count: int) -> tuple[FloatArray, FloatArray]:
        """The next ``count`` cases as starts and goals, (count, 3) each (m, m, rad)."""
        end = self._next + count
        if end > len(self._cases):  # the suite's prefix is the shorter suite
            self._cases = random_cases(max(end, 2 * len(self._cases), 64), self.seed)
        drawn = self._cases[self._next : end]
        self._next = end
        starts = np.array([case.start for case in drawn], dtype=float).reshape(-1, 3)
        goals = np.array([case.goal for case in drawn], dtype=float).reshape(-1, 3)
        starts[:, 2], goals[:, 2] = np.radians(starts[:, 2]), np.radians(goals[:, 2])
        return starts, goals


def pose_option(value: Any, what: str) -> FloatArray:
    """A reset option's pose, (x m, y m, yaw degrees) or an (N, 3) array of them, as
    poses (N, 3) in radians; a one-line ConfigError otherwise."""
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"options[{what!r}]: {value!r}; expected (x m, y m, yaw deg)") from None
    array = array.reshape(1, 3) if array.shape == (3,) else array
    if array.ndim != 2 or array.shape[1] != 3 or not np.all(np.isfinite(array)):
        raise ConfigError(
            f"options[{what!r}]: shape {array.shape}; expected (x m, y m, yaw deg) "
            "finite numbers, or one row per robot"
        )
    for row in array:
        if why := pose_out_of_range(row.tolist()):
            raise ConfigError(f"options[{what!r}]: {why} (|value| <= {LIMIT:g})")
    out = array.copy()
    out[:, 2] = np.radians(out[:, 2])
    return out
