"""The closed loop: localization -> pose control -> generator -> normalization -> motors -> step.

The loop owns the run: it resets the backend, steps the controller once per
control period, and ends the run with a reason. Whatever ends it (the goal, a
limit, Ctrl-C, the simulator, an error), the wheels are commanded to zero and
the result holds everything recorded so far.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from .backends.base import Backend, RunEnded
from .control.checks import ProgressChecker
from .control.controller import ControlStep, PoseController
from .control.law import pose_error
from .errors import BackendError
from .geometry import Pose
from .record.trace import Trace
from .robot import DiffDriveRobot

__all__ = ["END_REASONS", "RunResult", "drive"]

END_REASONS = ("reached", "timeout", "diverged", "interrupted", "error")
"""The loop's own end reasons; backends add theirs (``simulation-stopped``,
``connection-lost``)."""

StepCallback = Callable[[float, Pose, ControlStep], None]


@dataclass
class RunResult:
    """What a run did.

    Attributes
    ----------
    reason : str
        Why it ended: one of :data:`END_REASONS` or a backend's own reason.
    start, goal, final : Pose
        Start (ground truth after the reset), goal, and final ground-truth pose.
    time_s : float
        Simulated time at the end, seconds.
    steps : int
        Control steps executed (simulation steps advanced).
    trace : Trace
        One row per control step, the last one the stop.
    backend : str
        The backend's name.
    backend_info : dict
        The backend's own facts (``Backend.info``).
    robot : DiffDriveRobot
        The robot description the controller used.
    detail : str
        A sentence on the end (why it diverged, the error's message), or "".
    wall_time_s : float
        Wall-clock duration of the run, seconds.
    exception : BaseException or None
        The unexpected exception that ended the run (reason ``error``), for callers
        who want to re-raise it.
    """

    reason: str
    start: Pose
    goal: Pose
    final: Pose
    time_s: float
    steps: int
    trace: Trace
    backend: str
    backend_info: dict[str, Any]
    robot: DiffDriveRobot
    detail: str = ""
    wall_time_s: float = 0.0
    exception: BaseException | None = field(default=None, repr=False)

    @property
    def reached(self) -> bool:
        """True when the run reached its goal."""
        return self.reason == "reached"

    @property
    def position_error(self) -> float:
        """Euclidean distance from the final pose to the goal, metres."""
        return self.final.distance_to(self.goal)

    @property
    def heading_error(self) -> float:
        """Absolute wrapped heading error at the end, radians."""
        return abs(pose_error(self.final, self.goal).e_yaw)


def _stop_quietly(backend: Backend) -> None:
    """Zero the wheels; a backend that cannot be reached any more is left alone."""
    with contextlib.suppress(Exception):  # the run is already ending on an error
        backend.stop()


def drive(
    backend: Backend,
    controller: PoseController,
    goal: Pose | None,
    *,
    start: Pose | None = None,
    time_limit: float = 60.0,
    progress: ProgressChecker | None = None,
    realtime: bool = False,
    on_step: StepCallback | None = None,
) -> RunResult:
    """Drive the robot of ``backend`` from ``start`` to ``goal``; return what happened.

    Parameters
    ----------
    backend : Backend
        The simulator; the loop resets it, and stops (but does not close) it.
    controller : PoseController
        The pose control system.
    goal : Pose or None
        The goal pose; None takes the scene's goal (``Backend.scene_goal``).
    start : Pose or None
        Where to put the robot first; None leaves it where it stands.
    time_limit : float
        Simulated seconds after which the run ends with ``timeout``.
    progress : ProgressChecker or None
        Divergence detection; None for none.
    realtime : bool
        Pace an embedded backend to the wall clock.
    on_step : callable or None
        Called with (t s, pose, step) after each control step is commanded.

    Ctrl-C (KeyboardInterrupt) ends the run with reason ``interrupted``; a
    :class:`BackendError` with its own reason; an unexpected exception with
    ``error`` (the exception is kept in the result). The wheels are commanded to
    zero in every case.
    """
    wall_start = time.perf_counter()
    trace = Trace()
    start_pose = final = start or Pose(0.0, 0.0, 0.0)
    reason, detail = "error", ""
    exception: BaseException | None = None
    steps = 0
    goal_pose = goal or Pose(0.0, 0.0, 0.0)
    try:
        backend.reset(start)
        start_pose = final = backend.ground_truth()
        if goal is None:
            scene_goal = backend.scene_goal()
            if scene_goal is None:
                raise BackendError("no goal given and the scene defines none")
            goal_pose = scene_goal
        controller.reset()
        if progress is not None:
            progress.reset(start_pose.distance_to(goal_pose))
        trace = Trace(tuple(backend.extras()))
        while True:
            pose, t = backend.localize(), backend.time
            final = backend.ground_truth()
            extras = backend.extras()
            step = controller.step(pose, goal_pose)
            end = "reached" if step.reached else ""
            if not end and progress is not None:
                law_dt = backend.dt * step.normalization_factor
                why = progress.update(law_dt, step.error, step.mode == "rotate")
                if why:
                    end, detail = "diverged", why
            if not end and t >= time_limit - 1e-9:
                end, detail = "timeout", f"time limit {time_limit:g} s reached"
            if end:
                backend.stop()
                trace.record(
                    t, pose, step if step.reached else controller.stopped(step.error), extras
                )
                reason = end
                break
            backend.command(step.phi_r_n, step.phi_l_n)
            trace.record(t, pose, step, extras)
            if on_step is not None:
                on_step(t, pose, step)
            backend.step()
            steps += 1
            if realtime and backend.embedded:
                lag = wall_start + backend.time - time.perf_counter()
                if lag > 0.0:
                    time.sleep(lag)
    except KeyboardInterrupt as interrupt:  # Ctrl-C, or SIGTERM as errors.Terminated
        reason, detail = "interrupted", str(interrupt) or "interrupted by the user (Ctrl-C)"
        _stop_quietly(backend)
    except RunEnded as ended:
        reason, detail = ended.reason, str(ended)
        _stop_quietly(backend)
    except BackendError as failure:
        reason, detail, exception = failure.reason, str(failure), failure
        _stop_quietly(backend)
    except Exception as failure:
        reason, detail, exception = "error", f"{type(failure).__name__}: {failure}", failure
        _stop_quietly(backend)
    if reason != "reached" or not len(trace):
        with contextlib.suppress(Exception):  # keep the last pose recorded
            final = backend.ground_truth()
    try:
        time_s = backend.time
    except Exception:
        time_s = steps * backend.dt
    return RunResult(
        reason=reason,
        start=start_pose,
        goal=goal_pose,
        final=final,
        time_s=time_s,
        steps=steps,
        trace=trace,
        backend=backend.name,
        backend_info=_info(backend),
        robot=backend.robot,
        detail=detail,
        wall_time_s=time.perf_counter() - wall_start,
        exception=exception,
    )


def _info(backend: Backend) -> dict[str, Any]:
    try:
        return backend.info()
    except Exception:
        return {}
