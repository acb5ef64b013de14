"""The one contract every simulator implements, for N robots.

A backend is the plant of the closed loop: the loop resets it to N start poses, and
then, once per control period, reads the robots' poses (localization, shape (N, 3):
metres, metres, radians), commands their wheel speeds (shape (N, 2): [phi_r, phi_l]
rad/s) and advances it one step. The kinematic and MuJoCo simulators run any N at
once; CoppeliaSim runs one robot (:class:`SingleRobotBackend`) and refuses more with a
clear error. The loop never knows which one runs.

Each backend owns its policies:

* where its robots start (:meth:`Backend.reset`: the kinematic and MuJoCo
  simulators put them at the starts; CoppeliaSim leaves its robot where it stands
  unless told to place it),
* pacing to the wall clock (:meth:`Backend.pace`: an embedded simulator sleeps,
  one that paces itself does nothing),
* its control period (:attr:`Backend.dt`, known once it is connected),
* whether its runs can go to other processes (:attr:`Backend.in_process`).
"""

from __future__ import annotations

import math
import time
from abc import ABC, abstractmethod
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import ConfigError
from ..geometry import Pose
from ..limits import LIMIT
from ..robot import DiffDriveRobot

__all__ = ["Backend", "RunEnded", "SingleRobotBackend", "as_poses"]

FloatArray = NDArray[np.float64]


class RunEnded(Exception):
    """Raised by :meth:`Backend.step` when the simulator ended the run itself.

    For example the user stopped CoppeliaSim's simulation. The loop records
    ``reason`` as the run's end reason (for every robot); it is not an error.
    """

    def __init__(self, reason: str, message: str = "") -> None:
        super().__init__(message or reason)
        self.reason = reason


def as_poses(value: Any, what: str = "starts") -> FloatArray:
    """``value`` as an array of poses of shape (N, 3), or a one-line error naming it:
    real, finite numbers, each coordinate within the bounds a configured pose is held
    to (:data:`posectl.limits.LIMIT` m, m, degrees)."""
    raw = np.asarray(value)
    if np.iscomplexobj(raw) or raw.dtype.kind not in "biuf":
        kind = "complex" if np.iscomplexobj(raw) else f"{raw.dtype} (not numbers)"
        raise ConfigError(
            f"{what}: values of type {kind}; expected real numbers (x m, y m, yaw rad)"
        )
    array = raw.astype(float)
    if array.ndim == 1 and array.shape == (3,):
        array = array[None, :]
    if array.ndim != 2 or array.shape[1] != 3 or array.shape[0] < 1:
        raise ConfigError(
            f"{what}: shape {array.shape}; expected (N, 3) poses (x m, y m, yaw rad), N >= 1"
        )
    if not np.all(np.isfinite(array)):
        raise ConfigError(f"{what}: not every value is a finite number")
    bounds = np.array([LIMIT, LIMIT, np.radians(LIMIT)])
    beyond = np.argwhere(np.abs(array) > bounds)
    if len(beyond):
        row, column = (int(k) for k in beyond[0])
        name = ("x", "y", "yaw")[column]
        raise ConfigError(
            f"{what}[{row}]: {name} = {array[row, column]:g} is out of range; expected each "
            f"within +-{LIMIT:g} (m, m; yaw +-{bounds[2]:g} rad)"
        )
    return array


class Backend(ABC):
    """N simulated (or real) differential-drive robots, stepped by the control loop.

    Attributes
    ----------
    name : str
        The backend's name as the command line knows it (``kinematic``, ``mujoco``,
        ``coppeliasim``); written to ``summary.json``.
    robot : DiffDriveRobot
        The robot description the controller must use: R and L as this backend
        knows them (measured from the scene where it can).
    dt : float
        Control period, seconds of simulated time per :meth:`step`.
    in_process : bool
        True when the simulator runs inside this process, so that runs can be farmed
        out to worker processes each with its own copy; False for an external
        simulator that one process drives.
    max_robots : int or None
        How many robots one backend can simulate at once (None: any number).
    wheel_accel_limit_rad_s2 : float
        How fast the plant's wheels can change speed, rad/s^2 (``inf``: at once). A
        physical fact of the plant that controllers planning at its limits use
        (:mod:`posectl.control.fastest`).
    response_lag_s : float
        How long the wheels take on average to follow a new speed command, seconds: 0
        where they change at the step (the kinematic simulator), about dt / 2 where
        they ramp through the period (MuJoCo's torque-limited servos).

    Failures raise :class:`posectl.errors.BackendError`; a simulator that ends
    the run by itself raises :class:`RunEnded` from :meth:`step`.

    The arrays a backend returns (poses, extras) are not changed afterwards: the
    trace keeps them by reference until it files them away (a backend makes new
    arrays at each step rather than writing into the old ones).
    """

    name: str
    robot: DiffDriveRobot
    dt: float
    in_process: bool = True
    max_robots: int | None = None
    wheel_accel_limit_rad_s2: float = math.inf
    response_lag_s: float = 0.0

    @property
    @abstractmethod
    def n(self) -> int:
        """Number of robots simulated (since the last :meth:`reset`)."""

    @abstractmethod
    def reset(self, starts: FloatArray | None) -> FloatArray:
        """Put the robots at rest at ``starts`` (N, 3) at time 0; ``None`` leaves them
        where they stand. Where the robots really start is the backend's policy.

        Returns the localized poses after the reset, (N, 3).
        """

    @abstractmethod
    def localize(self) -> FloatArray:
        """The robots' poses as the controller sees them, (N, 3) (world frame, m, rad)."""

    def ground_truth(self) -> FloatArray:
        """The robots' true poses, (N, 3); the same as :meth:`localize` unless the
        backend adds localization noise or dead reckoning."""
        return self.localize()

    @abstractmethod
    def command(self, wheels: FloatArray) -> None:
        """Set the wheel target speeds (N, 2) [phi_r, phi_l], rad/s, held until the
        next call."""

    @abstractmethod
    def step(self) -> None:
        """Advance the simulation by one control period :attr:`dt`."""

    @property
    @abstractmethod
    def time(self) -> float:
        """Simulated time since :meth:`reset`, seconds."""

    def scene_goal(self) -> FloatArray | None:
        """The goal poses (N, 3) the scene defines (a goal object), or ``None``."""
        return None

    def extras(self) -> Mapping[str, FloatArray]:
        """Extra per-step trace columns this backend measures (arrays of shape (N,),
        SI units, radians).

        Called once per control step after :meth:`localize`; the keys must be the
        same at every step.
        """
        return {}

    def info(self) -> dict[str, Any]:
        """Facts about this backend for ``summary.json`` (JSON-serializable)."""
        return {}

    def pace(self, wall_start: float) -> None:
        """Wait until the wall clock (``time.perf_counter``) has caught up with the
        simulated time since ``wall_start``: the ``realtime`` policy of a simulator in
        this process. A simulator that paces itself overrides this with nothing."""
        lag = wall_start + self.time - time.perf_counter()
        if lag > 0.0:
            time.sleep(lag)

    def retire(self, ended: NDArray[np.bool_]) -> None:  # noqa: B027 - a hint, may be ignored
        """The runs of the robots where ``ended`` holds are over: a backend may stop
        simulating them (their poses are not read again for their runs). Called by the
        loop each time robots end while others go on."""

    def stop(self) -> None:
        """Command every wheel to zero. Must not raise for a backend already closed."""
        self.command(np.zeros((self.n, 2)))

    def close(self) -> None:  # noqa: B027 - most backends hold nothing to release
        """Stop the robots and release the simulator; safe to call more than once."""

    def __enter__(self) -> Backend:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class SingleRobotBackend(Backend):
    """A backend that simulates one robot: it implements the contract for N = 1 on
    top of pose-valued methods, and refuses more robots with a one-line error."""

    max_robots = 1

    @property
    def n(self) -> int:
        return 1

    @abstractmethod
    def reset_pose(self, start: Pose | None) -> Pose:
        """Reset the one robot to ``start`` (None: where it stands); its localized pose."""

    @abstractmethod
    def localize_pose(self) -> Pose:
        """The one robot's pose as the controller sees it."""

    def ground_truth_pose(self) -> Pose:
        """The one robot's true pose."""
        return self.localize_pose()

    @abstractmethod
    def command_wheels(self, phi_r: float, phi_l: float) -> None:
        """Set the right and left wheel target speeds, rad/s."""

    def goal_pose(self) -> Pose | None:
        """The goal the scene defines, or None."""
        return None

    def extra_values(self) -> Mapping[str, float]:
        """The extra trace columns of the one robot, as floats."""
        return {}

    def one_start(self, starts: FloatArray) -> Pose:
        """The one start of ``starts`` (1, 3); a one-line error for more robots."""
        poses = as_poses(starts)
        if len(poses) != 1:
            raise ConfigError(
                f"the {self.name} backend simulates one robot: got {len(poses)} starts; "
                "use the kinematic backend for batches"
            )
        return Pose.from_row(poses[0])

    def reset(self, starts: FloatArray | None) -> FloatArray:
        start = None if starts is None else self.one_start(starts)
        return self.reset_pose(start).as_row()

    def localize(self) -> FloatArray:
        return self.localize_pose().as_row()

    def ground_truth(self) -> FloatArray:
        return self.ground_truth_pose().as_row()

    def command(self, wheels: FloatArray) -> None:
        wheels = np.asarray(wheels, dtype=float).reshape(-1)
        if wheels.shape != (2,):
            raise ConfigError(f"wheels: {wheels.size // 2} robots; the {self.name} backend has 1")
        self.command_wheels(float(wheels[0]), float(wheels[1]))

    def scene_goal(self) -> FloatArray | None:
        goal = self.goal_pose()
        return None if goal is None else goal.as_row()

    def extras(self) -> Mapping[str, FloatArray]:
        return {name: np.array([value]) for name, value in self.extra_values().items()}

    def stop(self) -> None:
        self.command_wheels(0.0, 0.0)
