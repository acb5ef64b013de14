"""``summary.json``: what a run did, in numbers a reader can trust.

Poses are written as ``{x, y, yaw_deg}`` (metres, degrees); errors are measured on
the final ground-truth pose: the Euclidean position error (the handout's square
admits sqrt(2) e_tol along a diagonal) and the absolute wrapped heading error.
"""

from __future__ import annotations

import math
from typing import Any

from .. import __version__
from ..config import Config
from ..loop import RunResult

__all__ = ["make_summary"]


def make_summary(
    result: RunResult, config: Config, warnings: list[str] | None = None
) -> dict[str, Any]:
    """The ``summary.json`` content of ``result`` run with ``config``."""
    trace = result.trace
    robot = result.robot
    return {
        "reached": result.reached,
        "reason": result.reason,
        "detail": result.detail,
        "time_s": result.time_s,
        "steps": result.steps,
        "start": result.start.as_dict(),
        "goal": result.goal.as_dict(),
        "final": result.final.as_dict(),
        "position_error_m": result.position_error,
        "heading_error_deg": math.degrees(result.heading_error),
        "path_length_m": trace.path_length(),
        "max_wheel_speed_rad_s": trace.max_wheel_speed(),
        "backend": result.backend,
        "backend_info": result.backend_info,
        "formulation": config.control.formulation,
        "robot": {
            "name": robot.name,
            "wheel_radius_m": robot.wheel_radius,
            "half_track_m": robot.half_track,
            "max_wheel_speed_rad_s": robot.max_wheel_speed,
        },
        "wall_time_s": result.wall_time_s,
        "warnings": list(warnings or []),
        "config": config.to_dict(),
        "version": __version__,
    }
