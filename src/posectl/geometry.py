"""Planar poses and angles.

Inside the library every length is in metres and every angle in radians; degrees
appear only at the user's edge (command line, config file, summaries), in names
that say so (``yaw_deg``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .kernels import jitable, remainder

__all__ = ["Pose", "distance_m", "end_errors", "wrap_angle", "wrap_angles"]

_TWO_PI = 2.0 * math.pi


@jitable
def wrap_angles(angle: Any) -> Any:
    """Wrap angles (radians, any shape, or a float) to (-pi, pi], elementwise.

    The kernel behind :func:`wrap_angle`; exactly ``-pi`` maps to ``+pi``.
    """
    # remainder() is in [0, 2 pi): pi minus it is in (-pi, pi], and -pi lands on +pi.
    return np.pi - remainder(np.pi - angle, _TWO_PI)


@jitable
def distance_m(dx: Any, dy: Any) -> Any:
    """The length (m) of the offset (dx, dy) m, elementwise: sqrt(dx^2 + dy^2).

    The kernel of every per-step distance to the goal (progress check, path length):
    a square root costs a quarter of ``np.hypot``, whose guard against overflow is not
    needed for offsets within posectl's bound of 1e6 m (:mod:`posectl.limits`)."""
    return np.sqrt(dx * dx + dy * dy)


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
    return float(wrap_angles(angle))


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

    @classmethod
    def from_row(cls, row: Any) -> Pose:
        """The pose of one row ``[x m, y m, yaw rad]`` of an (N, 3) array."""
        return cls(float(row[0]), float(row[1]), float(row[2]))

    def as_row(self) -> np.ndarray[Any, np.dtype[np.float64]]:
        """``[[x, y, yaw]]``: this pose as an array of shape (1, 3) (m, m, rad)."""
        return np.array([[self.x, self.y, self.yaw]], dtype=float)

    def distance_to(self, other: Pose) -> float:
        """Euclidean distance between the two positions, metres."""
        return math.hypot(other.x - self.x, other.y - self.y)

    def __str__(self) -> str:
        return f"({self.x:.3f} m, {self.y:.3f} m, {self.yaw_deg:.1f}°)"


def _zero(value: float) -> float:
    """``value``, with float noise about zero (a yaw of -3.9e-32 degrees from a
    quaternion, -0.0) written as 0: 1e-12 m or degrees is far below any meaning."""
    return 0.0 if abs(value) < 1e-12 else value


def end_errors(final: Any, goal: Any) -> tuple[Any, Any]:
    """How far poses ``final`` are from ``goal`` (arrays (N, 3) or (3,); m, m, rad): the
    Euclidean position error (m; the handout's square admits sqrt(2) e_tol along a
    diagonal) and the absolute wrapped heading error (rad)."""
    final, goal = np.asarray(final, dtype=float), np.asarray(goal, dtype=float)
    position = np.hypot(goal[..., 0] - final[..., 0], goal[..., 1] - final[..., 1])
    return position, np.abs(wrap_angles(goal[..., 2] - final[..., 2]))
