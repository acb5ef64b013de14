"""The physical reference of a case: how fast could any controller have done it?

Both figures depend on the case and the robot only, not on the controller, so every
setting is measured against the same yardstick. The wheel speed limit is
``min(phi_norm, max_wheel_speed)``: the normalization never commands more than
phi_norm, and the motors cannot turn faster than their own limit.
"""

from __future__ import annotations

import math

from ..geometry import Pose, wrap_angle
from ..robot import DiffDriveRobot

__all__ = ["rtr_time", "tlb_time", "wheel_bound_time", "wheel_points"]


def wheel_points(pose: Pose, robot: DiffDriveRobot) -> tuple[tuple[float, float], ...]:
    """World positions (m) of the right and left wheels' contact points at ``pose``.

    The wheels sit at ``+-L`` across the heading: the left one at
    ``(x - L sin yaw, y + L cos yaw)``, the right one opposite.
    """
    dx, dy = robot.half_track * math.sin(pose.yaw), robot.half_track * math.cos(pose.yaw)
    return (pose.x + dx, pose.y - dy), (pose.x - dx, pose.y + dy)


def wheel_bound_time(
    start: Pose, goal: Pose, robot: DiffDriveRobot, wheel_speed_rad_s: float
) -> float:
    """A lower bound on the time from ``start`` to ``goal``, seconds.

    Each wheel's contact point travels at least the straight line between its start
    and end positions, at no more than ``R * wheel_speed_rad_s`` (rolling without
    slip), so no run can take less than ``max(d_R, d_L) / (R * wheel_speed_rad_s)``.
    """
    speed = robot.wheel_radius * wheel_speed_rad_s
    distances = (
        math.dist(a, b)
        for a, b in zip(wheel_points(start, robot), wheel_points(goal, robot), strict=True)
    )
    return max(distances) / speed


def tlb_time(start: Pose, goal: Pose, robot: DiffDriveRobot, wheel_speed_rad_s: float) -> float:
    """T_LB, the tighter lower bound on the time from ``start`` to ``goal``, seconds.

    Both wheels within the limit means ``|v| + L |omega| <= R * wheel_speed_rad_s``;
    integrated over a run, the path length plus L times the total rotation is at most
    ``R * wheel_speed_rad_s * T``, and they are at least the distance ``d`` and the
    wrapped heading change, so ``T >= (d + L |wrap(dtheta)|) / (R * wheel_speed_rad_s)``.
    It is met exactly by rotate-translate-rotate at full wheel speed when its two turns
    go the same way (their sum is then ``|wrap(dtheta)|``), never otherwise; a run may
    end slightly before it where the goal check accepts a pose within the tolerances.
    """
    speed = robot.wheel_radius * wheel_speed_rad_s
    turn = abs(wrap_angle(goal.yaw - start.yaw))
    return (start.distance_to(goal) + robot.half_track * turn) / speed


def rtr_time(start: Pose, goal: Pose, robot: DiffDriveRobot, wheel_speed_rad_s: float) -> float:
    """Time of rotate-translate-rotate at full wheel speed, seconds.

    Turn in place to face the goal position, drive straight to it, turn in place to
    the goal heading; turning in place at wheel speeds ``+-w`` gives
    ``omega = R w / L``, driving gives ``v = R w``, speed changes are instant. The
    better of driving forwards and backwards is taken. This is a feasible plan, not
    a bound: a controller that blends turning and driving can beat it.
    """
    speed = robot.wheel_radius * wheel_speed_rad_s
    distance = start.distance_to(goal)
    if distance == 0.0:
        return robot.half_track * abs(wrap_angle(goal.yaw - start.yaw)) / speed
    bearing = math.atan2(goal.y - start.y, goal.x - start.x)
    turns = min(
        abs(wrap_angle(facing - start.yaw)) + abs(wrap_angle(goal.yaw - facing))
        for facing in (bearing, bearing + math.pi)
    )
    return (robot.half_track * turns + distance) / speed
