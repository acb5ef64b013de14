"""The run's end decisions: goal reached, and progress (divergence).

Separate from the law so that either can be swapped without touching it, as Nav2
splits its goal checker and progress checker from the controller. Both are written
as elementwise kernels over N robots; the progress checker's state (per robot: the
distance limit, the best distance, the time since it improved) is passed explicitly.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..kernels import jitable, maximum, select
from .contract import PAUSED_MODES

__all__ = [
    "CONTROLLER_ERROR",
    "DIVERGED",
    "DIVERGE_MARGIN_M",
    "END_CODES",
    "REACHED",
    "RUNNING",
    "TIMEOUT",
    "GoalChecker",
    "ProgressChecker",
    "ProgressState",
    "goal_reached",
    "progress_start",
    "progress_update",
    "run_end",
]

RUNNING, REACHED, TIMEOUT, DIVERGED = 0, 1, 2, 3
"""The codes :func:`run_end` decides: still running, or why a run ends."""

END_CODES = ("", "reached", "timeout", "diverged")
"""The end reasons by their code (:data:`RUNNING` has none)."""

CONTROLLER_ERROR = "controller-error"
"""The end reason of runs whose controller broke: it raised, or answered with NaN,
infinity or arrays of the wrong shape or dtype (:mod:`posectl.control.guard`)."""

DIVERGE_MARGIN_M = 1.0
"""The distance always allowed on top of the start distance times the divergence
factor, m (:class:`ProgressChecker`'s default)."""

TIME_SLACK_S = 1e-9
"""What the time limit and the stall time are read short by (sums of dt round down)."""


@jitable
def goal_reached(e_yaw: Any, inside: Any, yaw_tol: Any) -> Any:
    """Reached = inside the position tolerance and |e_yaw| <= yaw_tol (radians)."""
    return inside & (np.abs(e_yaw) <= yaw_tol)


@dataclass(frozen=True, slots=True)
class GoalChecker:
    """Reached = inside the position tolerance and the heading error within yaw_tol.

    The handout stops translating inside e_tol and turns with K3 e_yaw, which only
    converges exponentially; this heading tolerance ends the run.

    Attributes
    ----------
    yaw_tol : float or ndarray
        Heading tolerance, radians, > 0.
    """

    yaw_tol: Any

    def reached(self, e_yaw: Any, inside: Any) -> Any:
        """True where the run has reached its goal."""
        return goal_reached(e_yaw, inside, self.yaw_tol)


@jitable(inline=True)
def progress_update(
    distance: Any,
    paused: Any,
    law_dt: Any,
    limit: Any,
    best: Any,
    since: Any,
    stall_time: Any,
) -> tuple[Any, Any, Any, Any]:
    """One control period of ``law_dt`` seconds on the law's clock.

    ``distance`` (m) to the goal; ``paused`` where the stall clock does not run (the
    robot turns in place inside the tolerance); ``limit`` (m) and ``stall_time`` (s)
    infinite where a check is off (``stall_time`` less 1e-9 s: sums of dt round down).
    Returns the new (best, since) and whether the distance grew past its limit, and
    whether it stalled (never both).
    """
    grew = distance > limit
    active = np.logical_not(grew | paused)
    improved = active & (distance < best - maximum(1e-4, 1e-3 * best))
    new_best = select(improved, distance, best)
    # The clock runs while active and restarts on a new best (exact: since >= 0, and
    # adding or multiplying by the masks' 0 or 1 rounds nothing).
    new_since = (since + active * law_dt) * np.logical_not(improved)
    stalled = (new_since >= stall_time) & active
    return new_best, new_since, grew, stalled


@jitable(inline=True)
def progress_start(
    start_distance: Any, diverge_factor: Any, stall_time: Any, diverge_margin: Any
) -> tuple[Any, Any, Any, Any]:
    """The progress check's state (limit m, best m, since s, stall time s) of runs that
    start ``start_distance`` metres from their goals (:class:`ProgressChecker`'s
    settings; a factor <= 0 turns both checks off, a stall time <= 0 the stall's: an
    infinite threshold never trips)."""
    checking = diverge_factor > 0.0
    limit = select(checking, diverge_factor * start_distance + diverge_margin, np.inf)
    stall = select(checking & (stall_time > 0.0), stall_time - TIME_SLACK_S, np.inf)
    return limit, start_distance + 0.0, start_distance * 0.0, stall


@jitable(inline=True)
def run_end(
    done: Any, distance: Any, paused: Any, law_dt: Any, t: Any, time_limit: Any,
    limit: Any, best: Any, since: Any, stall_time: Any,
) -> tuple[Any, Any, Any, Any]:  # fmt: skip
    """The end decision of one control step at time ``t`` (s), in its order: the goal
    reached (``done``, the controller's check), else diverged (:func:`progress_update`
    of ``distance`` m, ``paused``, ``law_dt`` s), else the time limit (``time_limit`` s).

    Returns the code (:data:`RUNNING`, :data:`REACHED`, :data:`DIVERGED`,
    :data:`TIMEOUT`), the progress check's new (best, since), and whether a divergence
    was the distance growing past its limit (else a stall). The loop of
    :func:`posectl.loop.drive_batch` and the compiled executor both decide with it.
    """
    new_best, new_since, grew, stalled = progress_update(
        distance, paused, law_dt, limit, best, since, stall_time
    )
    later = TIMEOUT if t >= time_limit - TIME_SLACK_S else RUNNING  # one time for all
    code = select(done, REACHED, select(grew | stalled, DIVERGED, later))
    return code, new_best, new_since, grew


@dataclass(slots=True)
class ProgressState:
    """The progress checker's state for N robots (arrays of shape (N,)).

    Attributes
    ----------
    limit : distance past which a robot has diverged, m
    best : the closest each robot came, m
    since : law's seconds since ``best`` last improved
    stall_time : the law's seconds without a new best that end a run (0-d; less 1e-9 s,
        as sums of dt round down; infinite where the check is off)
    """

    limit: NDArray[np.float64]
    best: NDArray[np.float64]
    since: NDArray[np.float64]
    stall_time: NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class ProgressChecker:
    """Detects runs that will not reach their goal while they translate.

    Two signs: the distance grows past ``diverge_factor`` times the start distance
    (plus ``diverge_margin`` metres, so that a start at the goal is not judged), or
    the distance has not made a new minimum for ``stall_time`` seconds (an orbit).
    A minimum counts as new when it improves on the best by more than 0.1 % (and
    at least 0.1 mm).

    The stall is timed on the law's own clock: the loop passes each period
    multiplied by the command's time scale (the normalization's factor).
    Normalization rescales time, not the path, so a far goal driven at the wheel
    speed limit takes longer in simulated time but not in the law's, and is not
    judged stalled for it. The stall clock pauses in the controller's modes named
    in ``paused_modes`` (turning in place makes no progress in distance).

    Attributes
    ----------
    diverge_factor : float
        Allowed growth of the distance over the start distance (> 1), or 0 to
        disable both checks.
    stall_time : float
        Seconds without progress in the translate regime that end the run; 0 disables.
    diverge_margin : float
        Metres always allowed on top of the start distance times the factor.
    paused_modes : tuple of str
        Modes of the controller in which the stall clock pauses.
    """

    diverge_factor: float
    stall_time: float
    diverge_margin: float = DIVERGE_MARGIN_M
    paused_modes: tuple[str, ...] = PAUSED_MODES

    def reset(self, start_distance: NDArray[np.float64]) -> ProgressState:
        """The state for runs whose starts are ``start_distance`` (N,) metres from
        their goals."""
        start = np.asarray(start_distance, dtype=float)
        limit, best, since, stall_time = progress_start(
            start, self.diverge_factor, self.stall_time, self.diverge_margin
        )
        return ProgressState(limit, best, since, np.asarray(stall_time, dtype=float))

    def update(
        self, state: ProgressState, law_dt: Any, distance: Any, paused: Any
    ) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
        """Account for one control period (``law_dt`` s on the law's clock) in place;
        return per robot whether the distance grew past its limit, and whether it
        stalled."""
        state.best, state.since, grew, stalled = progress_update(
            distance, paused, law_dt, state.limit, state.best, state.since, state.stall_time
        )
        return grew, stalled

    def why(self, state: ProgressState, grew: bool, distance: float, index: int) -> str:
        """Why robot ``index`` diverged at ``distance`` metres (``grew``: past its limit,
        else stalled)."""
        if grew:
            return (
                f"distance {distance:.2f} m grew past {float(state.limit[index]):.2f} m "
                f"({self.diverge_factor:g} x the start distance + {self.diverge_margin:g} m)"
            )
        return (
            f"no progress for {float(state.since[index]):.1f} s of the law's time (closest "
            f"{float(state.best[index]):.3f} m, now {distance:.3f} m)"
        )
