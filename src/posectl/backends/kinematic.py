"""The exact kinematic simulator of N differential drives at once.

Wheel speeds are held constant over one step, so each robot moves along an arc of
constant curvature; the step integrates that arc in closed form (no Euler error,
:func:`posectl.robot.arc_step`). Optionally the wheels obey an acceleration limit
(applied per wheel at each step boundary, so each step is still an exact arc) and
the localization carries seeded Gaussian noise.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ..geometry import Pose, wrap_angles
from ..kernels import jitable, select
from ..robot import DiffDriveRobot, arc_step, rate_limit, wheels_to_twist
from .base import Backend, as_poses

if TYPE_CHECKING:
    from ..config import Config

__all__ = ["KinematicBackend", "control_period", "from_config", "integrate_arc", "plant_step"]

FloatArray = NDArray[np.float64]


def integrate_arc(pose: Pose, v: float, omega: float, dt: float) -> Pose:
    """Move ``pose`` by forward speed ``v`` (m/s) and yaw rate ``omega`` (rad/s) held for
    ``dt`` seconds, exactly (one pose; see :func:`posectl.robot.arc_step`)."""
    x, y, yaw = arc_step(pose.x, pose.y, pose.yaw, v, omega, dt)
    return Pose(float(x), float(y), float(yaw))


@jitable(inline=True)
def plant_step(
    x: Any, y: Any, yaw: Any, wheel_r: Any, wheel_l: Any, phi_r: Any, phi_l: Any,
    max_change: Any, limited: Any, wheel_radius: Any, half_track: Any, dt: Any,
) -> tuple[Any, Any, Any, Any, Any]:  # fmt: skip
    """One step of the kinematic plant: the wheels, turning at (``wheel_r``,
    ``wheel_l``) rad/s, follow the command (``phi_r``, ``phi_l``) rad/s at once, or where
    ``limited`` by at most ``max_change`` rad/s (the acceleration limit times ``dt``);
    their twist held for ``dt`` seconds moves the pose (x m, y m, yaw rad) along its exact
    arc. Returns the new (x, y, yaw, wheel_r, wheel_l).

    The kernel of :meth:`KinematicBackend.step` and of the compiled executor
    (:mod:`posectl.compiled`).
    """
    new_r = select(limited, rate_limit(phi_r, wheel_r, max_change), phi_r)
    new_l = select(limited, rate_limit(phi_l, wheel_l, max_change), phi_l)
    v, omega = wheels_to_twist(new_r, new_l, wheel_radius, half_track)
    new_x, new_y, new_yaw = arc_step(x, y, yaw, v, omega, dt)
    return new_x, new_y, new_yaw, new_r, new_l


class KinematicBackend(Backend):
    """Ideal differential drives: wheels roll without slip, commands take effect at once
    (or at a bounded acceleration). Simulates any number of robots at once.

    Parameters
    ----------
    robot : DiffDriveRobot
        The robot simulated (and reported to the controller).
    dt : float
        Control period, seconds (CoppeliaSim's default 0.05 s).
    wheel_accel_limit : float
        Largest change of a wheel's speed, rad/s^2; 0 for none.
    noise_xy : float
        Standard deviation of the localization noise on x and y, metres; 0 for none.
    noise_yaw : float
        Standard deviation of the localization noise on yaw, radians; 0 for none.
    seed : int
        Seed of the noise generator. Each step draws an (N, 3) block of standard
        normals, robot by robot: a single robot (N = 1) sees the sequence it always
        saw; robot i of a batch depends on the seed and on N.
    """

    name = "kinematic"
    in_process = True

    def __init__(
        self,
        robot: DiffDriveRobot,
        dt: float = 0.05,
        wheel_accel_limit: float = 0.0,
        noise_xy: float = 0.0,
        noise_yaw: float = 0.0,
        seed: int = 0,
    ) -> None:
        self.robot = robot
        self.dt = dt
        self._accel_limit = wheel_accel_limit
        self.wheel_accel_limit_rad_s2 = wheel_accel_limit if wheel_accel_limit > 0.0 else math.inf
        self._noise_xy = noise_xy
        self._noise_yaw = noise_yaw
        self._noisy = noise_xy > 0.0 or noise_yaw > 0.0
        self._seed = seed
        self._rng = np.random.default_rng(seed)
        self._pose = np.zeros((1, 3))
        self._seen = self._pose
        self._target = np.zeros((1, 2))
        self._wheels = np.zeros((1, 2))
        self._steps = 0

    @property
    def n(self) -> int:
        return len(self._pose)

    def reset(self, starts: FloatArray | None) -> FloatArray:
        if starts is not None:
            self._pose = as_poses(starts).copy()
        n = len(self._pose)
        self._rng = np.random.default_rng(self._seed)
        self._target = np.zeros((n, 2))
        self._wheels = np.zeros((n, 2))
        self._steps = 0
        self._observe()
        return self._seen

    def _observe(self) -> None:
        """Draw this step's localization (once per step, so repeated reads agree)."""
        if not self._noisy:
            self._seen = self._pose
            return
        noise = self._rng.normal(0.0, 1.0, size=(len(self._pose), 3))
        seen = np.empty_like(self._pose)
        seen[:, :2] = self._pose[:, :2] + self._noise_xy * noise[:, :2]
        seen[:, 2] = wrap_angles(self._pose[:, 2] + self._noise_yaw * noise[:, 2])
        self._seen = seen

    def localize(self) -> FloatArray:
        return self._seen

    def ground_truth(self) -> FloatArray:
        return self._pose

    def command(self, wheels: FloatArray) -> None:
        wheels = np.asarray(wheels, dtype=float)
        if wheels.shape != self._target.shape:
            raise ValueError(f"wheels of shape {wheels.shape}; expected {self._target.shape}")
        self._target = wheels.copy()

    def step(self) -> None:
        pose, wheels, target = self._pose, self._wheels, self._target
        moved = np.empty_like(pose)  # a new array: the loop may hold the last one
        turning = np.empty_like(wheels)
        (moved[:, 0], moved[:, 1], moved[:, 2], turning[:, 0], turning[:, 1]) = plant_step(
            pose[:, 0], pose[:, 1], pose[:, 2], wheels[:, 0], wheels[:, 1],
            target[:, 0], target[:, 1], self._accel_limit * self.dt, self._accel_limit > 0.0,
            self.robot.wheel_radius, self.robot.half_track, self.dt,
        )  # fmt: skip
        self._pose, self._wheels = moved, turning
        self._steps += 1
        self._observe()

    @property
    def time(self) -> float:
        return self._steps * self.dt

    def extras(self) -> Mapping[str, FloatArray]:
        columns: dict[str, FloatArray] = {}
        if self._accel_limit > 0.0:
            columns["phi_r_meas"], columns["phi_l_meas"] = self._wheels[:, 0], self._wheels[:, 1]
        if self._noisy:
            truth = self._pose
            columns.update(x_true=truth[:, 0], y_true=truth[:, 1], yaw_true=truth[:, 2])
        return columns

    def info(self) -> dict[str, Any]:
        return {
            "dt_s": self.dt,
            "wheel_accel_limit_rad_s2": self._accel_limit,
            "noise_xy_m": self._noise_xy,
            "noise_yaw_rad": self._noise_yaw,
            "seed": self._seed,
        }


def from_config(config: Config) -> KinematicBackend:
    """The kinematic backend of ``config`` ([kinematic], [robot], [run] seed)."""
    settings = config.kinematic
    return KinematicBackend(
        config.robot.description(),
        dt=settings.dt,
        wheel_accel_limit=settings.wheel_accel_limit,
        noise_xy=settings.noise_xy,
        noise_yaw=math.radians(settings.noise_yaw),
        seed=config.run.seed,
    )


def control_period(config: Config) -> float | None:
    """The control period of ``config`` on this backend, s, known before connecting
    (None: the scene decides)."""
    return config.kinematic.dt
