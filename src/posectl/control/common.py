"""What the controllers share: their setup, their gains (fields of the one settings
schema, :mod:`posectl.schema`), and the elementwise kernels of a differential drive
(twist and wheels, one common normalization factor, stopping within a distance,
acceleration limits).

Every kernel here follows :mod:`posectl.kernels`: NumPy ufuncs and :func:`select`, no
Python ``if`` on values, so that it runs on arrays of N robots and, compiled by numba,
on floats. Per-robot parameters may be arrays of shape (N,) wherever a float is taken.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from ..geometry import wrap_angles
from ..kernels import jitable, maximum, minimum, select
from ..robot import DiffDriveRobot, rate_limit, twist_to_wheels, wheels_to_twist
from ..schema import Setting, setting_field
from .contract import Command, FloatArray

__all__ = [
    "LATCH_BAND_M",
    "ControlSetup",
    "brake_speed",
    "clamp",
    "command",
    "common_scale",
    "drifted",
    "gain",
    "rate_limit",
    "twist_to_wheels",
    "validate_gains",
    "wheels_to_twist",
    "wrap",
]

PI = np.pi
_TINY = 1e-12


@dataclass(frozen=True, slots=True)
class ControlSetup:
    """What every controller takes from the run, apart from its own gains. For N
    robots, e_tol_m, yaw_tol_rad and wheel_speed_max_rad_s may be arrays of shape (N,).

    Attributes
    ----------
    robot : DiffDriveRobot
        R and L as the backend knows them.
    dt_s : float
        Control period, seconds (a controller that lands on its goal in one step, or
        limits acceleration, needs it).
    e_tol_m : float
        Position tolerance, metres: a goal is reached within this Euclidean distance
        ([control] e_tol; a circle, not the lecture's square).
    yaw_tol_rad : float
        Heading tolerance, radians ([control] yaw_tol).
    wheel_speed_max_rad_s : float
        The wheel speed limit every command keeps to, rad/s:
        ``min(phi_norm, max_wheel_speed)``, the limit the bench's bounds use too.
    wheel_accel_max_rad_s2 : float
        The plant's wheel acceleration limit, rad/s^2 (``inf``: the wheels follow a
        command at once, as on the kinematic backend without a limit).
    response_lag_s : float
        How long the plant's wheels take on average to follow a new speed command,
        seconds: 0 where they change at once at the step (the kinematic backend), about
        dt / 2 where they ramp through the step (MuJoCo's torque-limited servos).
    """

    robot: DiffDriveRobot
    dt_s: float = 0.05
    e_tol_m: float = 0.02
    yaw_tol_rad: float = math.radians(1.0)
    wheel_speed_max_rad_s: float = 10.0
    wheel_accel_max_rad_s2: float = math.inf
    response_lag_s: float = 0.0

    def __post_init__(self) -> None:
        for name in ("dt_s", "e_tol_m", "yaw_tol_rad", "wheel_speed_max_rad_s"):
            value = getattr(self, name)
            if not np.all(np.isfinite(value) & (np.asarray(value) > 0.0)):
                raise ValueError(f"{name} = {value!r}: expected a finite number > 0")
        if not (math.isfinite(self.response_lag_s) and self.response_lag_s >= 0.0):
            raise ValueError(f"response_lag_s = {self.response_lag_s!r}: expected >= 0")
        if not self.wheel_accel_max_rad_s2 > 0.0:
            raise ValueError(
                f"wheel_accel_max_rad_s2 = {self.wheel_accel_max_rad_s2!r}: "
                "expected > 0 (inf: none)"
            )

    @property
    def omega_max_rad_s(self) -> float:
        """Fastest turn on the spot within the wheel limit, rad/s (R * phi_max / L)."""
        return self.robot.wheel_radius * self.wheel_speed_max_rad_s / self.robot.half_track

    @property
    def v_max_m_s(self) -> float:
        """Fastest straight drive within the wheel limit, m/s (R * phi_max)."""
        return self.robot.wheel_radius * self.wheel_speed_max_rad_s


# --- gains: each field a Setting (unit, help, bounds), read by the configuration -------------


def gain(
    default: Any,
    unit: str,
    help: str,
    *,
    minimum: float | None = None,
    exclusive: bool = False,
    maximum: float | None = None,
    kind: str = "float",
) -> Any:
    """A dataclass field for a gain: its default and its :class:`~posectl.schema.Setting`
    (``kind`` float or bool), the schema of every setting."""
    return setting_field(
        default, kind, unit, help, minimum=minimum, exclusive=exclusive, maximum=maximum
    )


def validate_gains(settings: Any) -> None:
    """Raise ValueError (one line) for the first gain of ``settings`` out of its schema
    (a gain of N robots, an array of shape (N,), value by value)."""
    for f in fields(settings):
        schema: Setting = f.metadata["setting"]
        given = getattr(settings, f.name)
        for value in given.tolist() if isinstance(given, np.ndarray) else [given]:
            why = schema.problem(value)
            if why is not None:
                unit = f" {schema.unit}" if schema.unit else ""
                raise ValueError(f"{f.name} = {value!r}{unit}: {why}; expected {schema.allowed()}")


# --- kernels ---------------------------------------------------------------------------------


wrap = wrap_angles
"""``angle`` (rad) wrapped to (-pi, pi]: the lecture law's own wrap
(:func:`posectl.geometry.wrap_angles`, exact; atan2 of sin and cos, which the laws took
before, cost three calls of libm and half of a law's step in the sweep engine)."""


@jitable
def common_scale(phi_r: Any, phi_l: Any, limit: Any) -> Any:
    """The one factor (<= 1) that brings both wheels within ``limit`` rad/s.

    Scaling both wheels by one factor keeps their ratio, hence the path's curvature:
    it slows the robot down along the same path (the lecture's normalization).
    """
    fastest = maximum(np.abs(phi_r), np.abs(phi_l))
    return minimum(1.0, limit / maximum(fastest, _TINY))


@jitable
def brake_speed(distance: Any, accel: Any, dt: Any) -> Any:
    """The fastest speed from which the plant still stops within ``distance``.

    Units are any one length (m, or wheel radians) with its speed and acceleration.
    Commands are held for a period ``dt`` (s) and the plant changes speed by at most
    ``accel * dt`` per period (``accel`` may be ``inf``). Decelerating from ``u`` in
    steps of ``accel * dt`` covers ``u**2 / (2 accel) + u dt / 2``; with an
    unlimited acceleration the answer is ``distance / dt``, the speed that lands on
    the goal in one period. Both are bounds: the smaller is taken.
    """
    distance = maximum(distance, 0.0)
    one_step = distance / dt
    x = 2.0 * distance / (accel * dt * dt)  # 0 when accel is inf
    staircase = (2.0 * distance / dt) / (np.sqrt(0.25 + x) + 0.5)
    return minimum(one_step, staircase)


@jitable
def clamp(value: Any, low: Any, high: Any) -> Any:
    """``value`` limited to [low, high] (``np.clip``, which numba lacks for floats)."""
    return minimum(maximum(value, low), high)


LATCH_BAND_M = 0.01
"""How far past e_tol a position may drift while a controller turns on the spot at the
goal before it drives again, metres (a latch, so the regime does not chatter)."""


@jitable
def drifted(distance: Any, e_yaw: Any, e_tol: Any, yaw_tol: Any) -> Any:
    """Whether a robot turning on the spot at its goal must drive again: ``distance`` (m)
    beyond e_tol + :data:`LATCH_BAND_M`, or beyond e_tol with the heading already met
    (``e_yaw`` within ``yaw_tol``, rad), where turning on would never end the run."""
    return (distance > e_tol + LATCH_BAND_M) | ((distance > e_tol) & (np.abs(e_yaw) <= yaw_tol))


def command(
    phi_r: FloatArray,
    phi_l: FloatArray,
    robot: DiffDriveRobot,
    mode: Any,
    done: Any,
    time_scale: Any,
    columns: Mapping[str, FloatArray],
) -> Command:
    """The :class:`Command` of wheel speeds (zero where ``done``), its twist and the rest."""
    done = np.asarray(done, dtype=bool)
    phi_r = select(done, 0.0, phi_r).astype(np.float64)
    phi_l = select(done, 0.0, phi_l).astype(np.float64)
    v, omega = wheels_to_twist(phi_r, phi_l, robot.wheel_radius, robot.half_track)
    n = phi_r.shape[0]
    return Command(
        wheels=np.stack([phi_r, phi_l], axis=1),
        v=np.asarray(v, dtype=np.float64),
        omega=np.asarray(omega, dtype=np.float64),
        mode=np.broadcast_to(np.asarray(mode, dtype=np.int8), (n,)).copy(),
        done=done,
        time_scale=np.broadcast_to(np.asarray(time_scale, dtype=np.float64), (n,)).copy(),
        columns={
            k: np.broadcast_to(np.asarray(c, np.float64), (n,)).copy() for k, c in columns.items()
        },
    )
