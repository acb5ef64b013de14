"""The handout's pose control law: errors, the bearing theta and the two regimes.

Outside the position tolerance the law translates towards the goal::

    xc_dot = K1 * e_x,  yc_dot = K2 * e_y,  yawc_dot = wrap(theta - yaw)

and inside it stops translating and turns to the goal heading::

    xc_dot = 0,  yc_dot = 0,  yawc_dot = K3 * e_yaw

with theta = atan2(e_y, e_x) (the handout's tg^-1(e_y/e_x) in its two-argument form,
which gives the right quadrant and survives e_x = 0).

Both are elementwise kernels (:mod:`posectl.kernels`): arrays of shape (N,) for N
robots, or floats.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..geometry import distance_m, wrap_angles
from ..kernels import jitable, maximum, select

__all__ = ["PoseControlLaw", "bearing_direction", "pose_control", "pose_error"]


@jitable
def pose_error(
    x: Any, y: Any, yaw: Any, goal_x: Any, goal_y: Any, goal_yaw: Any
) -> tuple[Any, Any, Any, Any]:
    """Errors of the pose (x m, y m, yaw rad) against the goal (step 2 of the chain).

    Returns
    -------
    e_x, e_y : goal minus robot position, metres, world frame
    e_yaw : goal heading minus robot heading, wrapped to (-pi, pi], radians
    theta : bearing from the robot to the goal, atan2(e_y, e_x), radians
    """
    e_x = goal_x - x
    e_y = goal_y - y
    return e_x, e_y, wrap_angles(goal_yaw - yaw), np.arctan2(e_y, e_x)


@jitable
def bearing_direction(e_x: Any, e_y: Any) -> tuple[Any, Any]:
    """(cos theta, sin theta) of the bearing theta = atan2(e_y, e_x) to the goal, as
    (e_x, e_y) / rho with rho the distance (m): what the generators' matrices hold,
    without a cosine and a sine. At the goal (rho = 0), where atan2 gives theta = 0,
    (1, 0)."""
    rho = distance_m(e_x, e_y)
    away = rho > 0.0
    scale = 1.0 / maximum(rho, 1e-300)
    return select(away, e_x * scale, 1.0), select(away, e_y * scale, 0.0)


@jitable
def pose_control(
    e_x: Any, e_y: Any, e_yaw: Any, theta: Any, yaw: Any, inside: Any, k1: Any, k2: Any, k3: Any
) -> tuple[Any, Any, Any]:
    """The commanded world velocity (xc_dot m/s, yc_dot m/s, yawc_dot rad/s) of a robot
    with heading ``yaw`` (rad); ``inside`` (bool) is the tolerance's regime decision."""
    xc_dot = select(inside, 0.0, k1 * e_x)
    yc_dot = select(inside, 0.0, k2 * e_y)
    yawc_dot = select(inside, k3 * e_yaw, wrap_angles(theta - yaw))
    return xc_dot, yc_dot, yawc_dot


@dataclass(frozen=True, slots=True)
class PoseControlLaw:
    """The handout's pose control, with its gains (floats, or arrays of shape (N,)
    for one gain per robot).

    Attributes
    ----------
    k1, k2 : float or ndarray
        Position gains on e_x and e_y, 1/s.
    k3 : float or ndarray
        Final heading gain on e_yaw, 1/s.
    """

    k1: Any
    k2: Any
    k3: Any

    def __call__(
        self, e_x: Any, e_y: Any, e_yaw: Any, theta: Any, yaw: Any, inside: Any
    ) -> tuple[Any, Any, Any]:
        """(xc_dot, yc_dot, yawc_dot) for errors from :func:`pose_error`, see
        :func:`pose_control`."""
        return pose_control(e_x, e_y, e_yaw, theta, yaw, inside, self.k1, self.k2, self.k3)
