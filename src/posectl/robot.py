"""The differential-drive robot description and its kinematics.

The description is a frozen value, apart from any state: it holds what never
changes during a run (wheel radius R, half wheel separation L, the wheels' speed
limit). Kinematics are functions of it.

Conventions (the handout's): ``phi_r``/``phi_l`` are the right/left wheel angular
velocities in rad/s, positive driving the robot forward; ``v`` is the forward speed
in m/s and ``omega`` the yaw rate in rad/s, counter-clockwise positive::

    v     = R/2 * (phi_r + phi_l)
    omega = R/(2L) * (phi_r - phi_l)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .geometry import wrap_angles
from .kernels import jitable, maximum, minimum, select

__all__ = [
    "P3DX",
    "DiffDriveRobot",
    "arc_step",
    "rate_limit",
    "twist_of",
    "twist_to_wheels",
    "wheels_of",
    "wheels_to_twist",
]


@jitable(inline=True)
def arc_step(x: Any, y: Any, yaw: Any, v: Any, omega: Any, dt: Any) -> tuple[Any, Any, Any]:
    """Move poses (x m, y m, yaw rad) by forward speed ``v`` (m/s) and yaw rate ``omega``
    (rad/s) held for ``dt`` seconds, exactly: constant wheel speeds drive an arc.

    The chord of the arc has length ``v*dt*sin(h)/h`` with h = omega*dt/2 (1 at h = 0)
    and points along the mean heading ``yaw + h``; this form is exact for every omega
    and has no singularity at omega = 0.
    """
    half_turn = 0.5 * omega * dt
    turning = half_turn != 0.0
    chord = v * dt * select(turning, np.sin(half_turn) / select(turning, half_turn, 1.0), 1.0)
    mid_yaw = yaw + half_turn
    return (
        x + chord * np.cos(mid_yaw),
        y + chord * np.sin(mid_yaw),
        wrap_angles(yaw + 2.0 * half_turn),
    )


@jitable
def rate_limit(target: Any, previous: Any, max_change: Any) -> Any:
    """``target`` approached from ``previous`` by at most ``max_change`` (>= 0; inf:
    none), elementwise: a wheel speed (rad/s) one step later under an acceleration limit
    (``max_change`` the limit times dt), or any command under a rate limit."""
    return previous + minimum(maximum(target - previous, -max_change), max_change)


@jitable
def twist_of(phi_r: Any, phi_l: Any, half_r: Any, spin: Any) -> tuple[Any, Any]:
    """Forward kinematics on its constants ``half_r`` = R/2 (m) and ``spin`` = R/(2L)
    (the form a law's kernel takes, the constants computed once a run): wheel speeds
    (phi_r, phi_l) rad/s to (v m/s, omega rad/s)."""
    return half_r * (phi_r + phi_l), spin * (phi_r - phi_l)


@jitable
def wheels_of(v: Any, omega: Any, half_track: Any, per_radius: Any) -> tuple[Any, Any]:
    """Inverse kinematics on its constants ``half_track`` = L (m) and ``per_radius`` =
    1/R (1/m): (v m/s, omega rad/s) to wheel speeds (phi_r, phi_l) rad/s."""
    turn = half_track * omega
    return (v + turn) * per_radius, (v - turn) * per_radius


@jitable
def wheels_to_twist(phi_r: Any, phi_l: Any, wheel_radius: Any, half_track: Any) -> tuple[Any, Any]:
    """Forward kinematics: wheel speeds (phi_r, phi_l) rad/s to (v m/s, omega rad/s),
    v = R/2 (phi_r + phi_l), omega = R/(2L) (phi_r - phi_l) (:func:`twist_of`)."""
    half_r = 0.5 * wheel_radius
    return twist_of(phi_r, phi_l, half_r, half_r / half_track)


@jitable
def twist_to_wheels(v: Any, omega: Any, wheel_radius: Any, half_track: Any) -> tuple[Any, Any]:
    """Inverse kinematics, the closed form of the handout's 2x2 inverse: (v m/s, omega
    rad/s) to (phi_r, phi_l) rad/s, phi_r = (v + L omega)/R, phi_l = (v - L omega)/R
    (:func:`wheels_of`)."""
    return wheels_of(v, omega, half_track, 1.0 / wheel_radius)


@dataclass(frozen=True, slots=True)
class DiffDriveRobot:
    """A differential-drive robot.

    Attributes
    ----------
    name : str
        A human name for reports.
    wheel_radius : float
        R, metres.
    half_track : float
        L, metres: the distance from the robot's centre (the midpoint of the wheel
        axle) to each wheel, i.e. half the wheel separation.
    max_wheel_speed : float
        The wheels' physical speed limit, rad/s (the motors cannot go faster).
    body_length, body_width : float
        Outline of the body, metres, centred on the wheel axle (for drawing only).
    """

    name: str
    wheel_radius: float
    half_track: float
    max_wheel_speed: float
    body_length: float = 0.485
    body_width: float = 0.381

    def __post_init__(self) -> None:
        for field, value in (
            ("wheel_radius", self.wheel_radius),
            ("half_track", self.half_track),
            ("max_wheel_speed", self.max_wheel_speed),
        ):
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{field} must be a finite number > 0, got {value!r}")

    @property
    def wheel_separation(self) -> float:
        """Distance between the two wheels, metres (2L)."""
        return 2.0 * self.half_track

    @property
    def max_speed(self) -> float:
        """Top forward speed at the wheel speed limit, m/s (R * max_wheel_speed)."""
        return self.wheel_radius * self.max_wheel_speed

    def forward_matrix(self) -> NDArray[np.float64]:
        """The 2x2 matrix M with [v, omega] = M [phi_r, phi_l]."""
        r, half_track = self.wheel_radius, self.half_track
        return np.array([[r / 2.0, r / 2.0], [r / (2.0 * half_track), -r / (2.0 * half_track)]])

    def forward(self, phi_r: Any, phi_l: Any) -> tuple[Any, Any]:
        """Forward kinematics: wheel speeds (rad/s; floats or arrays) to (v m/s,
        omega rad/s)."""
        return wheels_to_twist(phi_r, phi_l, self.wheel_radius, self.half_track)

    def inverse(self, v: Any, omega: Any) -> tuple[Any, Any]:
        """Inverse kinematics: (v m/s, omega rad/s) to wheel speeds (phi_r, phi_l), rad/s
        (:func:`twist_to_wheels`)."""
        return twist_to_wheels(v, omega, self.wheel_radius, self.half_track)


P3DX = DiffDriveRobot(
    name="Pioneer P3DX",
    wheel_radius=0.0975,  # 195 mm wheels
    half_track=0.1655,  # wheels 0.331 m apart
    max_wheel_speed=12.3,  # 1.2 m/s top speed / 0.0975 m
    body_length=0.485,  # 485 x 381 x 217 mm
    body_width=0.381,
)
"""The Pioneer P3DX preset (R = 0.0975 m, L = 0.1655 m, 12.3 rad/s ~ 1.2 m/s)."""
