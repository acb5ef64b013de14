"""The closed loop for N robots: localization -> controller -> motors -> step.

The loop owns the runs: it resets the backend, steps the controller once per
control period for all robots at once, and ends each robot's run with its own
reason (reached, timeout, diverged) and time while the others go on. Whatever ends
them all (the last goal, the time limit, Ctrl-C, the simulator, an error), the
wheels are commanded to zero and the result holds everything recorded so far.

It knows only the two contracts: :class:`~posectl.backends.base.Backend` and
:class:`~posectl.control.contract.Controller`. A single run is N = 1 (:func:`drive`).
"""

from __future__ import annotations

import contextlib
import html
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .backends.base import Backend, RunEnded, as_poses
from .control.checks import (
    CONTROLLER_ERROR,
    DIVERGED,
    REACHED,
    TIMEOUT,
    ProgressChecker,
    run_end,
)
from .control.contract import Command, Controller, end_rows
from .control.guard import ControllerError, StepGuard, is_builtin
from .errors import BackendError
from .geometry import Pose, distance_m, end_errors
from .record.trace import BatchTrace, Trace
from .robot import DiffDriveRobot

__all__ = ["END_REASONS", "BatchResult", "LoopStep", "RunResult", "drive", "drive_batch"]

END_REASONS = ("reached", "timeout", "diverged", "interrupted", "error", CONTROLLER_ERROR)
"""The loop's own end reasons; backends add theirs (``simulation-stopped``,
``connection-lost``)."""

FloatArray = NDArray[np.float64]

HTML_VIEWS: dict[type, Callable[[Any], str]] = {}
"""How a notebook shows each result class, as HTML: filled by the layer that draws
(``posectl/__init__.py`` registers :mod:`posectl.views.notebook`'s views), so that the
loop, below the views, draws nothing and imports nothing of them."""


def result_html(result: object) -> str:
    """``result`` as the HTML its registered view draws (its escaped repr without one)."""
    view = HTML_VIEWS.get(type(result))
    if view is None:
        return f"<pre>{html.escape(repr(result))}</pre>"
    return view(result)


@dataclass(frozen=True, slots=True)
class LoopStep:
    """One control step as the ``on_step`` callback sees it.

    Attributes
    ----------
    t : float
        Simulated time, s.
    poses, goals : ndarray (N, 3)
        The localized poses and the goals (m, m, rad).
    command : Command
        What the controller commanded.
    modes : tuple of str
        The controller's mode names (``command.mode`` indexes them).
    live : ndarray of bool (N,)
        The robots still running after this step.
    """

    t: float
    poses: FloatArray
    goals: FloatArray
    command: Command
    modes: tuple[str, ...]
    live: NDArray[np.bool_]

    def mode(self, index: int = 0) -> str:
        """Robot ``index``'s mode by name."""
        return self.modes[int(self.command.mode[index])]

    def pose(self, index: int = 0) -> Pose:
        """Robot ``index``'s localized pose."""
        return Pose.from_row(self.poses[index])

    def goal(self, index: int = 0) -> Pose:
        """Robot ``index``'s goal."""
        return Pose.from_row(self.goals[index])


StepCallback = Callable[[LoopStep], None]


@dataclass
class RunResult:
    """What one robot's run did.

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
    config : dict
        The effective configuration it ran with (``Config.to_dict``) where the caller
        knows it (:func:`posectl.run` sets it), for the summary a notebook shows; {}
        when not known.

    In a notebook the result shows itself: its headline, key numbers and figure
    (``_repr_html_``).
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
    config: dict[str, Any] = field(default_factory=dict, repr=False)

    @property
    def reached(self) -> bool:
        """True when the run reached its goal."""
        return self.reason == "reached"

    @property
    def position_error(self) -> float:
        """Euclidean distance from the final pose to the goal, metres."""
        return float(end_errors(self.final.as_row(), self.goal.as_row())[0][0])

    @property
    def heading_error(self) -> float:
        """Absolute wrapped heading error at the end, radians."""
        return float(end_errors(self.final.as_row(), self.goal.as_row())[1][0])

    def _repr_html_(self) -> str:
        """How a notebook shows the run (the view registered in :data:`HTML_VIEWS`)."""
        return result_html(self)


@dataclass
class BatchResult:
    """What the runs of N robots did, per robot (arrays of shape (N,) or (N, 3)).

    Attributes
    ----------
    reason : ndarray of str (N,)
        Each robot's end reason.
    detail : list of str
        Each robot's end sentence (or "").
    time_s : ndarray (N,)
        Simulated time at each robot's end, s.
    steps : ndarray of int (N,)
        Control steps each robot was driven.
    start, goal, final : ndarray (N, 3)
        Ground-truth starts after the reset, goals, ground-truth final poses (m, m, rad).
    traces : BatchTrace or None
        The per-robot records, when they were asked for.
    backend, backend_info, robot, wall_time_s, exception
        As in :class:`RunResult`, for the whole batch.
    """

    reason: NDArray[np.str_]
    detail: list[str]
    time_s: FloatArray
    steps: NDArray[np.int64]
    start: FloatArray
    goal: FloatArray
    final: FloatArray
    traces: BatchTrace | None
    backend: str
    backend_info: dict[str, Any]
    robot: DiffDriveRobot
    wall_time_s: float = 0.0
    exception: BaseException | None = field(default=None, repr=False)

    @property
    def n(self) -> int:
        """Number of robots."""
        return len(self.reason)

    @property
    def reached(self) -> NDArray[np.bool_]:
        """True where the robot reached its goal."""
        return np.asarray(self.reason == "reached")

    @property
    def position_error_m(self) -> FloatArray:
        """Euclidean distance from each final pose to its goal, m."""
        return np.asarray(end_errors(self.final, self.goal)[0])

    @property
    def heading_error_rad(self) -> FloatArray:
        """Absolute wrapped heading error of each final pose, rad."""
        return np.asarray(end_errors(self.final, self.goal)[1])

    def _repr_html_(self) -> str:
        """How a notebook shows the batch (the view registered in :data:`HTML_VIEWS`)."""
        return result_html(self)

    def run(self, index: int = 0) -> RunResult:
        """Robot ``index``'s run as a :class:`RunResult`."""
        trace = self.traces.trace(index) if self.traces is not None else Trace()
        return RunResult(
            reason=str(self.reason[index]),
            start=Pose.from_row(self.start[index]),
            goal=Pose.from_row(self.goal[index]),
            final=Pose.from_row(self.final[index]),
            time_s=float(self.time_s[index]),
            steps=int(self.steps[index]),
            trace=trace,
            backend=self.backend,
            backend_info=self.backend_info,
            robot=self.robot,
            detail=self.detail[index],
            wall_time_s=self.wall_time_s,
            exception=self.exception,
        )


def _stop_quietly(backend: Backend) -> None:
    """Zero the wheels; a backend that cannot be reached any more is left alone."""
    with contextlib.suppress(Exception):  # the runs are already ending on an error
        backend.stop()


def _stop_columns(controller: Controller) -> tuple[str, ...]:
    """The controller's columns that a stop row zeroes (all but those it keeps)."""
    return tuple(name for name in controller.columns if name not in controller.kept_when_stopped)


def drive_batch(
    backend: Backend,
    controller: Controller,
    goals: FloatArray | None,
    *,
    starts: FloatArray | None = None,
    time_limit: float = 60.0,
    progress: ProgressChecker | None = None,
    realtime: bool = False,
    on_step: StepCallback | None = None,
    record: bool = True,
    trace_file: Path | None = None,
) -> BatchResult:
    """Drive the robots of ``backend`` from ``starts`` to ``goals``; return what happened.

    Parameters
    ----------
    backend : Backend
        The simulator; the loop resets it, and stops (but does not close) it.
    controller : Controller
        The pose controller.
    goals : ndarray (N, 3) or None
        The goal poses (m, m, rad); None takes the scene's (``Backend.scene_goal``).
    starts : ndarray (N, 3) or None
        Where to put the robots first (the backend's policy decides); None leaves
        them where they stand.
    time_limit : float
        Simulated seconds after which the robots still running end with ``timeout``.
    progress : ProgressChecker or None
        Divergence detection; None for none.
    realtime : bool
        Let the backend pace the runs to the wall clock (``Backend.pace``).
    on_step : callable or None
        Called with a :class:`LoopStep` after each control step is commanded.
    record : bool
        Keep the per-robot traces (``BatchResult.traces``).
    trace_file : Path or None
        With one robot: stream its trace to this CSV file while the run goes, in
        chunks, so that a long run's memory stays flat (the trace kept is thinned;
        :attr:`~posectl.record.trace.Trace.streamed`).

    Each robot ends on its own: ``reached`` (the controller's goal check),
    ``diverged`` (the progress check, on the law's clock) or ``timeout``. Ctrl-C
    (KeyboardInterrupt) ends all robots still running with ``interrupted``; a
    :class:`BackendError` or :class:`RunEnded` with its own reason; an unexpected
    exception with ``error`` (the exception is kept in the result). The wheels are
    commanded to zero in every case.
    """
    wall_start = time.perf_counter()
    n = len(starts) if starts is not None else (len(goals) if goals is not None else backend.n)
    start_poses = np.zeros((n, 3)) if starts is None else as_poses(starts)
    goal_poses = np.zeros((n, 3)) if goals is None else as_poses(goals, "goals")
    ends = _Ends.of(start_poses)
    trace: BatchTrace | None = None
    exception: BaseException | None = None
    failure: tuple[str, str] | None = None
    truth: FloatArray | None = None
    iteration = 0  # control steps advanced
    # a controller of one's own is watched: what it breaks ends its runs (control.guard)
    guard = None if is_builtin(controller) else StepGuard(controller)
    broken: NDArray[np.bool_] | None = None
    try:
        backend.reset(starts)
        start_poses = np.array(backend.ground_truth(), dtype=float)
        if goals is None:
            scene_goal = backend.scene_goal()
            if scene_goal is None:
                raise BackendError("no goal given and the scene defines none")
            goal_poses = as_poses(scene_goal, "goals")
        if len(goal_poses) != len(start_poses):
            raise ValueError(f"{len(goal_poses)} goals for {len(start_poses)} robots")
        ends = _Ends.of(start_poses)
        if guard is None:
            controller.reset(goal_poses)
            stop_mode = controller.modes.index("stop")
        else:
            stop_mode = guard.reset(goal_poses)
        zeroed = _stop_columns(controller)
        checks = _Checks(progress, controller.modes, start_poses, goal_poses, backend.dt)
        if record:
            trace = BatchTrace(
                goal_poses,
                (*controller.columns, *backend.extras()),
                modes=controller.modes,
                csv_layout=controller.csv_layout,
                stream_to=trace_file,
            )
        while True:
            poses, t = backend.localize(), backend.time
            truth = backend.ground_truth()  # read now: where a robot ends, its final pose
            extras = backend.extras()
            if guard is None:
                command = controller.step(poses, goal_poses)
            else:  # its rows of NaN are stops, their robots end here
                command, broken, broke = guard.step(poses, goal_poses, iteration)
            live = ends.live
            code = checks.end(poses, command, t, time_limit)
            # count_nonzero: cheaper than any() on small arrays
            if broken is None and not np.count_nonzero(code):  # every code RUNNING
                ending = None
            else:
                going = live
                if broken is not None and np.count_nonzero(broken & live):
                    broken = broken & live
                    going = live & ~broken
                    ends.say(broken, CONTROLLER_ERROR, str(broke))
                    exception = exception or broke
                reached = (code == REACHED) & going
                diverged = (code == DIVERGED) & going
                timed_out = (code == TIMEOUT) & going
                ending = reached | diverged | timed_out
                if going is not live:
                    ending = ending | ~going & live
                if np.count_nonzero(diverged):
                    checks.say_why(diverged, ends)
                if np.count_nonzero(timed_out):
                    ends.say(timed_out, "timeout", f"time limit {time_limit:g} s reached")
            if ending is None or not np.count_nonzero(ending):  # the usual step
                backend.command(command.wheels)
                if trace is not None:
                    trace.record(t, poses, command, extras, live)
            else:
                ends.say(reached, "reached", "")
                still = ends.close(ending, t, iteration, truth)
                if np.count_nonzero(still):
                    backend.command(np.where(still[:, None], command.wheels, 0.0))
                else:
                    backend.stop()
                if trace is not None:  # end rows: nothing commanded, every rate zero
                    stopped = ending & ~reached
                    rows = end_rows(command, ending, stopped, zeroed, stop_mode)
                    trace.record(t, poses, rows, extras, live)
                if not np.count_nonzero(still):
                    break
                backend.retire(~still)  # a batch backend may stop simulating them
            if on_step is not None:
                on_step(LoopStep(t, poses, goal_poses, command, controller.modes, ends.live))
            backend.step()
            iteration += 1
            if realtime:
                backend.pace(wall_start)
    except KeyboardInterrupt as interrupt:  # Ctrl-C, or SIGTERM as errors.Terminated
        failure = ("interrupted", str(interrupt) or "interrupted by the user (Ctrl-C)")
    except RunEnded as ended:
        failure = (ended.reason, str(ended))
    except BackendError as error:
        failure, exception = (error.reason, str(error)), error
    except ControllerError as error:  # every robot of the call: which one broke is unknown
        failure, exception = (CONTROLLER_ERROR, str(error)), error
    except Exception as error:
        failure, exception = ("error", f"{type(error).__name__}: {error}"), error
    if failure is not None:
        _stop_quietly(backend)
        ends.fail(backend, failure, iteration, truth)
    return BatchResult(
        reason=ends.reasons.astype(str),
        detail=ends.details,
        time_s=ends.end_time,
        steps=ends.steps,
        start=start_poses,
        goal=goal_poses,
        final=ends.final,
        traces=trace,
        backend=backend.name,
        backend_info=_info(backend),
        robot=backend.robot,
        wall_time_s=time.perf_counter() - wall_start,
        exception=exception,
    )


@dataclass
class _Ends:
    """Each robot's end as far as it is known (arrays of shape (N,))."""

    final: FloatArray
    reasons: NDArray[np.object_]
    details: list[str]
    end_time: FloatArray
    steps: NDArray[np.int64]
    live: NDArray[np.bool_]

    @classmethod
    def of(cls, starts: FloatArray) -> _Ends:
        n = len(starts)
        return cls(
            starts.copy(), np.full(n, "error", dtype=object), [""] * n, np.zeros(n),
            np.zeros(n, dtype=np.int64), np.ones(n, dtype=bool),
        )  # fmt: skip

    def say(self, robots: NDArray[np.bool_], reason: str, detail: str) -> None:
        """The end reason and sentence of ``robots``."""
        self.reasons[robots] = reason
        for index in np.flatnonzero(robots):
            self.details[index] = detail

    def close(
        self, ending: NDArray[np.bool_], t: float, steps: int, truth: FloatArray
    ) -> NDArray[np.bool_]:
        """End ``ending``'s runs at time ``t`` (s) after ``steps`` steps, at the ground
        truth ``truth``; return the robots still running."""
        self.end_time[ending] = t
        self.steps[ending] = steps
        self.final[ending] = truth[ending]
        self.live = self.live & ~ending
        return self.live

    def fail(
        self, backend: Backend, failure: tuple[str, str], steps: int, truth: FloatArray | None
    ) -> None:
        """End every robot still running with ``failure`` (reason, sentence)."""
        live = self.live
        self.say(live, *failure)
        self.steps[live] = steps
        try:
            np.copyto(self.final, backend.ground_truth(), where=live[:, None])
        except Exception:  # a backend that cannot answer: the last pose it gave
            if truth is not None:
                np.copyto(self.final, truth, where=live[:, None])
        try:
            self.end_time[live] = backend.time
        except Exception:
            self.end_time[live] = steps * backend.dt
        self.live = np.zeros_like(live)


class _Checks:
    """The end decision of a batch (:func:`~posectl.control.checks.run_end`): the goal
    check's, then the progress check's on the law's clock (none without a checker, as
    a checker with every check off), then the time limit's."""

    def __init__(
        self,
        progress: ProgressChecker | None,
        modes: tuple[str, ...],
        starts: FloatArray,
        goals: FloatArray,
        dt: float,
    ) -> None:
        self.progress = progress if progress is not None else ProgressChecker(0.0, 0.0)
        self.goals = goals[:, 0], goals[:, 1]
        self.period = np.asarray(dt, dtype=float)  # 0-d: cheaper to combine than a float
        # The modes in which the stall clock pauses, by index (a lookup, not a search).
        self.paused_in = np.zeros(len(modes), dtype=bool)
        for name in self.progress.paused_modes:
            if name in modes:
                self.paused_in[modes.index(name)] = True
        self.paused_codes = np.flatnonzero(self.paused_in)
        self.state = self.progress.reset(end_errors(starts, goals)[0])
        self.grew = np.zeros(len(starts), dtype=bool)
        self.distance = np.zeros(len(starts))
        # One robot: its goal and fixed thresholds as floats (run_end on floats).
        self.single = (
            (*goals[0, :2].tolist(), float(self.period), float(self.state.limit[0]),
             float(self.state.stall_time))
            if len(starts) == 1 else None
        )  # fmt: skip

    def end(self, poses: FloatArray, command: Command, t: float, time_limit: float) -> Any:
        """The end code of each robot after one more step at ``t`` s (the progress
        check's state accounted). One robot's is decided on floats (the same operations,
        as :func:`~posectl.control.contract.step_kernel` does for a controller's step)."""
        state = self.state
        if self.single is not None:
            gx, gy, period, limit, stall_time = self.single
            (x, y, _), = poses.tolist()  # fmt: skip
            distance = distance_m(gx - x, gy - y)
            code, best, since, grew = run_end(
                command.done.item(), distance, bool(self.paused_in[command.mode.item()]),
                period * command.time_scale.item(), t, time_limit, limit,
                state.best.item(), state.since.item(), stall_time,
            )  # fmt: skip
            values = np.array((distance, best, since))
            self.distance, state.best, state.since = values[0:1], values[1:2], values[2:3]
            self.grew = np.array([grew])
            return np.array([code])
        gx, gy = self.goals
        self.distance = distance_m(gx - poses[:, 0], gy - poses[:, 1])
        if len(self.paused_codes) == 1:
            paused = command.mode == self.paused_codes[0]
        else:
            paused = self.paused_in[command.mode]
        code, state.best, state.since, self.grew = run_end(
            command.done, self.distance, paused, self.period * command.time_scale, t,
            time_limit, state.limit, state.best, state.since, state.stall_time,
        )  # fmt: skip
        return code

    def say_why(self, diverged: NDArray[np.bool_], ends: _Ends) -> None:
        """Tell ``ends`` why the ``diverged`` robots diverged."""
        for index in np.flatnonzero(diverged):
            why = self.progress.why(self.state, bool(self.grew[index]),
                                    float(self.distance[index]), int(index))  # fmt: skip
            ends.reasons[index], ends.details[index] = "diverged", why


def drive(
    backend: Backend,
    controller: Controller,
    goal: Pose | None,
    *,
    start: Pose | None = None,
    time_limit: float = 60.0,
    progress: ProgressChecker | None = None,
    realtime: bool = False,
    on_step: StepCallback | None = None,
    trace_file: Path | None = None,
) -> RunResult:
    """Drive one robot from ``start`` to ``goal``: :func:`drive_batch` with N = 1
    (``trace_file``: stream the trace there, see :func:`drive_batch`)."""
    batch = drive_batch(
        backend,
        controller,
        None if goal is None else goal.as_row(),
        starts=None if start is None else start.as_row(),
        time_limit=time_limit,
        progress=progress,
        realtime=realtime,
        on_step=on_step,
        trace_file=trace_file,
    )
    return batch.run(0)


def _info(backend: Backend) -> dict[str, Any]:
    try:
        return backend.info()
    except Exception:
        return {}
