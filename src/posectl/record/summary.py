"""``summary.json``: what a run did, in numbers a reader can trust, computed in one place.

:class:`RunSummary` is the typed summary; :func:`summarize` computes it from a run's
outcome and trace, and every reader (the command line, the figure, the animation,
the live window, the bench) takes its numbers from it. Poses are written as
``{x, y, yaw_deg}`` (metres, degrees); errors are measured on the final ground-truth
pose: the Euclidean position error (the handout's square admits sqrt(2) e_tol along
a diagonal) and the absolute wrapped heading error.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from typing import Any, Protocol

from ..geometry import Pose, end_errors
from ..robot import P3DX, DiffDriveRobot
from .trace import Trace

__all__ = ["RunOutcome", "RunSummary", "summarize"]


class RunOutcome(Protocol):
    """What a finished run hands to :func:`summarize` (``posectl.loop.RunResult``)."""

    @property
    def reason(self) -> str: ...
    @property
    def detail(self) -> str: ...
    @property
    def time_s(self) -> float: ...
    @property
    def steps(self) -> int: ...
    @property
    def start(self) -> Pose: ...
    @property
    def goal(self) -> Pose: ...
    @property
    def final(self) -> Pose: ...
    @property
    def trace(self) -> Trace: ...
    @property
    def backend(self) -> str: ...
    @property
    def backend_info(self) -> dict[str, Any]: ...
    @property
    def robot(self) -> DiffDriveRobot: ...
    @property
    def wall_time_s(self) -> float: ...


def _pose(value: Any) -> Pose:
    return Pose.from_deg(float(value["x"]), float(value["y"]), float(value["yaw_deg"]))


def _robot(value: Any) -> DiffDriveRobot:
    try:
        return DiffDriveRobot(
            str(value.get("name", P3DX.name)),
            float(value["wheel_radius_m"]),
            float(value["half_track_m"]),
            float(value.get("max_wheel_speed_rad_s", P3DX.max_wheel_speed)),
        )
    except (AttributeError, KeyError, TypeError, ValueError):
        return P3DX


def _json_safe(value: Any) -> Any:
    """JSON has no NaN or infinity: write null for them."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_safe(v) for v in value]
    return value


@dataclass
class RunSummary:
    """A run's summary: the fields of ``summary.json``, typed.

    Times in s, lengths in m, the heading error in degrees (as written), wheel speeds
    in rad/s; ``config`` is the effective configuration as a dict (``Config.to_dict``).
    """

    reached: bool
    reason: str
    detail: str
    time_s: float
    steps: int
    start: Pose
    goal: Pose
    final: Pose
    position_error_m: float
    heading_error_deg: float
    path_length_m: float
    max_wheel_speed_rad_s: float
    backend: str
    backend_info: dict[str, Any]
    formulation: str
    robot: DiffDriveRobot
    wall_time_s: float
    warnings: list[str] = field(default_factory=list)
    config: dict[str, Any] = field(default_factory=dict)
    version: str = ""
    missing_files: dict[str, str] = field(default_factory=dict)

    def control(self, key: str, default: float) -> float:
        """A ``[control]`` setting of the run's configuration (``default`` if absent)."""
        try:
            return float(self.config["control"][key])
        except (KeyError, TypeError, ValueError):
            return default

    @property
    def law(self) -> str:
        """The controller that ran (``[control] law``; ``lecture`` for older runs)."""
        control = self.config.get("control", {})
        return str(control.get("law", "lecture")) if isinstance(control, dict) else "lecture"

    def to_dict(self) -> dict[str, Any]:
        """The ``summary.json`` content (today's fields, in today's order)."""
        robot = self.robot
        data: dict[str, Any] = {
            "reached": self.reached,
            "reason": self.reason,
            "detail": self.detail,
            "time_s": self.time_s,
            "steps": self.steps,
            "start": self.start.as_dict(),
            "goal": self.goal.as_dict(),
            "final": self.final.as_dict(),
            "position_error_m": self.position_error_m,
            "heading_error_deg": self.heading_error_deg,
            "path_length_m": self.path_length_m,
            "max_wheel_speed_rad_s": self.max_wheel_speed_rad_s,
            "backend": self.backend,
            "backend_info": self.backend_info,
            "formulation": self.formulation,
            "robot": {
                "name": robot.name,
                "wheel_radius_m": robot.wheel_radius,
                "half_track_m": robot.half_track,
                "max_wheel_speed_rad_s": robot.max_wheel_speed,
            },
            "wall_time_s": self.wall_time_s,
            "warnings": list(self.warnings),
            "config": self.config,
            "version": self.version,
        }
        data["missing_files"] = dict(self.missing_files)
        return data

    def to_json(self) -> str:
        """``summary.json``'s text (NaN and infinity as null)."""
        return json.dumps(_json_safe(self.to_dict()), indent=2) + "\n"

    @classmethod
    def from_dict(cls, data: dict[str, Any], trace: Trace | None = None) -> RunSummary:
        """A summary read back from its dict; missing fields get neutral values, and a
        missing start or goal is taken from ``trace`` when given (its first row: the
        true pose, and the pose plus the error)."""

        def number(key: str) -> float:
            value = data.get(key)
            return math.nan if value is None else float(value)

        origin = {"x": 0.0, "y": 0.0, "yaw_deg": 0.0}
        start_of, goal_of = origin, origin
        if trace is not None and len(trace):
            x, y, yaw = (float(column[0]) for column in trace.true_pose())
            start_of = Pose(x, y, yaw).as_dict()
            goal_of = Pose(
                float(trace["x"][0] + trace["e_x"][0]),
                float(trace["y"][0] + trace["e_y"][0]),
                float(trace["yaw"][0] + trace["e_yaw"][0]),
            ).as_dict()
        return cls(
            reached=bool(data.get("reached", False)),
            reason=str(data.get("reason", "?")),
            detail=str(data.get("detail", "")),
            time_s=number("time_s"),
            steps=int(data.get("steps") or 0),
            start=_pose(data.get("start") or start_of),
            goal=_pose(data.get("goal") or goal_of),
            final=_pose(data.get("final") or data.get("start") or start_of),
            position_error_m=number("position_error_m"),
            heading_error_deg=number("heading_error_deg"),
            path_length_m=number("path_length_m"),
            max_wheel_speed_rad_s=number("max_wheel_speed_rad_s"),
            backend=str(data.get("backend", "?")),
            backend_info=dict(data.get("backend_info") or {}),
            formulation=str(data.get("formulation", "?")),
            robot=_robot(data.get("robot") or {}),
            wall_time_s=number("wall_time_s"),
            warnings=list(data.get("warnings") or []),
            config=dict(data.get("config") or {}),
            version=str(data.get("version", "")),
            missing_files={
                str(k): str(v) for k, v in dict(data.get("missing_files") or {}).items()
            },
        )

    @classmethod
    def from_json(cls, text: str, trace: Trace | None = None) -> RunSummary:
        """A summary read back from ``summary.json``'s text (see :meth:`from_dict`)."""
        data = json.loads(text)
        if not isinstance(data, dict):
            raise ValueError("not a JSON object")
        return cls.from_dict(data, trace)


def summarize(
    result: RunOutcome,
    *,
    formulation: str,
    config: dict[str, Any],
    version: str,
    warnings: list[str] | None = None,
) -> RunSummary:
    """The summary of ``result``; the one place its metrics are computed."""
    position, heading = end_errors(result.final.as_row(), result.goal.as_row())
    trace = result.trace
    return RunSummary(
        reached=result.reason == "reached",
        reason=result.reason,
        detail=result.detail,
        time_s=result.time_s,
        steps=result.steps,
        start=result.start,
        goal=result.goal,
        final=result.final,
        position_error_m=float(position[0]),
        heading_error_deg=math.degrees(float(heading[0])),
        path_length_m=trace.path_length(),
        max_wheel_speed_rad_s=trace.max_wheel_speed(),
        backend=result.backend,
        backend_info=result.backend_info,
        formulation=formulation,
        robot=result.robot,
        wall_time_s=result.wall_time_s,
        warnings=list(warnings or []),
        config=config,
        version=version,
    )
