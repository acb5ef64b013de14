"""Planar poses and angles.

Inside the library every length is in metres and every angle in radians; degrees
appear only at the user's edge (command line, config file, summaries), in names
that say so (``yaw_deg``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["Pose", "wrap_angle"]

_TWO_PI = 2.0 * math.pi


def wrap_angle(angle: float) -> float:
    """Wrap an angle to the half-open interval (-pi, pi].

    Parameters
    ----------
    angle : float
        Any finite angle, radians.

    Returns
    -------
    float
        The same direction, radians, in (-pi, pi]. Exactly ``-pi`` maps to ``+pi``,
        so a robot facing exactly away from its target always turns the same way
        (counter-clockwise).
    """
    wrapped = math.fmod(angle + math.pi, _TWO_PI)
    if wrapped <= 0.0:
        wrapped += _TWO_PI
    return wrapped - math.pi


@dataclass(frozen=True, slots=True)
class Pose:
    """A planar pose in the world frame.

    Attributes
    ----------
    x, y : float
        Position, metres.
    yaw : float
        Heading gamma, radians, counter-clockwise positive, 0 along world +x.
    """

    x: float
    y: float
    yaw: float

    @classmethod
    def from_deg(cls, x: float, y: float, yaw_deg: float) -> Pose:
        """Make a pose from metres and a heading in degrees (wrapped to (-180, 180])."""
        return cls(float(x), float(y), wrap_angle(math.radians(yaw_deg)))

    @property
    def yaw_deg(self) -> float:
        """Heading in degrees."""
        return math.degrees(self.yaw)

    def as_dict(self) -> dict[str, float]:
        """``{x, y, yaw_deg}``: metres and degrees, as written in summaries."""
        return {"x": _zero(self.x), "y": _zero(self.y), "yaw_deg": _zero(self.yaw_deg)}

    def distance_to(self, other: Pose) -> float:
        """Euclidean distance between the two positions, metres."""
        return math.hypot(other.x - self.x, other.y - self.y)

    def __str__(self) -> str:
        return f"({self.x:.3f} m, {self.y:.3f} m, {self.yaw_deg:.1f}°)"


def _zero(value: float) -> float:
    """``value``, with float noise about zero (a yaw of -3.9e-32 degrees from a
    quaternion, -0.0) written as 0: 1e-12 m or degrees is far below any meaning."""
    return 0.0 if abs(value) < 1e-12 else value
