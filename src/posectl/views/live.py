"""The live view: a window that follows a run as it happens (``posectl run --show``).

It is the animation's view (:mod:`posectl.views.scene`) on an interactive
matplotlib figure, fed from the loop's ``on_step`` callback. Drawing is bounded to
:data:`MAX_RATE_HZ` redraws per wall-clock second whatever the control rate, so
that the window never slows the run down much: steps in between only extend the
trail.

Where no window can open (no display, or only a non-interactive matplotlib backend)
:func:`live_view_unavailable` says why, and the command line writes the animation
instead.
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
import time
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.figure import Figure

from ..geometry import Pose, wrap_angle
from ..robot import DiffDriveRobot
from .scene import FIGSIZE_IN, FrameState, RunScene, SceneSpec, world_extent

if TYPE_CHECKING:  # the loop hands its steps in; the view needs only their shape
    from ..loop import LoopStep

__all__ = [
    "MAX_RATE_HZ",
    "LiveView",
    "live_view_unavailable",
    "open_live_view",
    "wait_until_closed",
]

MAX_RATE_HZ = 15.0
"""Most redraws of the live window per wall-clock second."""

_NON_INTERACTIVE = ("agg", "cairo", "pdf", "pgf", "ps", "svg", "template")


def live_view_unavailable(environ: dict[str, str] | None = None) -> str | None:
    """Why a live window cannot open here, as a phrase, or None when it can.

    On Linux and the BSDs a window needs an X11 or Wayland display (``DISPLAY`` or
    ``WAYLAND_DISPLAY``); everywhere it needs an interactive matplotlib backend
    (``MPLBACKEND=Agg`` or a missing GUI toolkit leave only a non-interactive one).
    """
    env = os.environ if environ is None else environ
    if sys.platform.startswith(("linux", "freebsd", "openbsd", "netbsd")) and not (
        env.get("DISPLAY") or env.get("WAYLAND_DISPLAY")
    ):
        return "no display (DISPLAY and WAYLAND_DISPLAY are not set)"
    import matplotlib

    backend = str(matplotlib.get_backend()).lower()
    if backend in _NON_INTERACTIVE or "inline" in backend:
        return f"matplotlib's backend {backend!r} cannot open a window"
    return None


class LiveView:
    """The view of a run drawn on ``figure`` as its steps arrive.

    Parameters
    ----------
    figure : Figure
        An empty figure (an interactive one for a window; any for tests).
    robot : DiffDriveRobot
        The robot being driven.
    e_tol : float
        Half-width of the tolerance square, metres.
    phi_norm : float
        The normalization's wheel speed limit, rad/s.
    title : str
        The line above the view.
    max_rate_hz : float
        Most redraws per second of ``clock``.
    clock : callable
        Wall clock, seconds (replaceable for tests).

    The goal is not asked for: the first step carries it (pose plus error), which
    also holds for a goal that a simulator's scene defines.
    """

    def __init__(
        self,
        figure: Figure,
        robot: DiffDriveRobot,
        *,
        e_tol: float,
        phi_norm: float,
        title: str = "",
        max_rate_hz: float = MAX_RATE_HZ,
        clock: Callable[[], float] = time.perf_counter,
    ) -> None:
        self.figure = figure
        self.robot = robot
        self.e_tol = e_tol
        self.phi_norm = phi_norm
        self.title = title
        self.min_interval = 1.0 / max_rate_hz
        self.clock = clock
        self.scene: RunScene | None = None
        self.redraws = 0
        self.steps = 0
        self._trail_x: list[float] = []
        self._trail_y: list[float] = []
        self._last_draw = -math.inf
        self._latest: tuple[float, Pose, LoopStep] | None = None
        self._ending: tuple[str, Pose | None, str] = ("", None, "")
        self._goal: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self._blit = bool(getattr(figure.canvas, "supports_blit", False))
        self.closed = False
        """True once the window is closed or drawing failed: the run goes on unwatched."""
        figure.canvas.mpl_connect("close_event", self._on_close)

    # -- the loop's callback ---------------------------------------------------------
    def update(self, step: LoopStep) -> None:
        """Record one control step (robot 0's); redraw when the last redraw is old enough."""
        t, pose = step.t, step.pose(0)
        self.steps += 1
        self._trail_x.append(pose.x)
        self._trail_y.append(pose.y)
        self._latest = (t, pose, step)
        if self.closed:
            return
        if self.scene is None:
            goal = step.goal(0)
            self._goal = (goal.x, goal.y, goal.yaw)
            try:
                self._build((pose.x, pose.y, pose.yaw))
            except Exception:
                # As in redraw: a window that cannot draw is given up, the run goes on.
                self.closed = True
                return
        now = self.clock()
        if now - self._last_draw >= self.min_interval:
            self._last_draw = now
            self.redraw()

    def finish(self, result: str = "", final: Pose | None = None, mode: str = "") -> None:
        """Draw the run's end: the final pose and mode where given, the outcome line."""
        self._ending = (result, final, mode)
        self.redraw()

    def state(self) -> FrameState | None:
        """What the view shows now (the latest step, and the end once finished)."""
        if self._latest is None:
            return None
        t, pose, step = self._latest
        result, final, mode = self._ending
        at = final or pose
        goal = step.goal(0)
        sent = step.command.wheels[0]
        columns = step.command.columns  # before normalization where the controller has it
        phi_r = float(columns["phi_r"][0]) if "phi_r" in columns else float(sent[0])
        phi_l = float(columns["phi_l"][0]) if "phi_l" in columns else float(sent[1])
        return FrameState(
            t=t, x=at.x, y=at.y, yaw=at.yaw, e_x=goal.x - pose.x, e_y=goal.y - pose.y,
            e_yaw=wrap_angle(goal.yaw - pose.yaw),
            mode=mode or step.mode(0), phi_r=phi_r, phi_l=phi_l,
            phi_r_n=float(sent[0]), phi_l_n=float(sent[1]),
            # Arrays from the lists only here, at most MAX_RATE_HZ times a second.
            trail_x=np.asarray(self._trail_x), trail_y=np.asarray(self._trail_y),
            pace="live", result=result,
        )  # fmt: skip

    # -- drawing ---------------------------------------------------------------------
    def _build(self, start: tuple[float, float, float]) -> None:
        distance = math.hypot(self._goal[0] - start[0], self._goal[1] - start[1])
        # Room around start and goal for a path that bulges sideways on the way.
        bulge = 0.25 * distance
        xs = [start[0], self._goal[0], min(start[0], self._goal[0]) - bulge,
              max(start[0], self._goal[0]) + bulge]  # fmt: skip
        ys = [start[1], self._goal[1], min(start[1], self._goal[1]) - bulge,
              max(start[1], self._goal[1]) + bulge]  # fmt: skip
        spec = SceneSpec(
            robot=self.robot,
            start=start,
            goal=self._goal,
            e_tol=self.e_tol,
            phi_norm=self.phi_norm,
            extent=world_extent(xs, ys, self.robot),
            title=self.title,
        )
        self.scene = RunScene(spec, self.figure, blit=self._blit)
        if self._blit:
            # A resized or exposed window is redrawn whole: take the new background.
            self.figure.canvas.mpl_connect("draw_event", self._on_draw)
        self.scene.draw_background()

    def _on_draw(self, event: object) -> None:
        if self.scene is not None and not self.closed and not self.scene.drawing_background:
            self.scene.capture_background()
            # Redraw the moving artists too, or a resized window would lose them.
            self.scene.draw_animated()

    def _on_close(self, event: object) -> None:
        self.closed = True

    def _follow(self, state: FrameState) -> None:
        """Widen the world view when the robot is about to leave it."""
        assert self.scene is not None
        reach = 0.5 * math.hypot(self.robot.body_length, self.robot.body_width)
        corners = [(state.x + dx, state.y + dy) for dx in (-reach, reach) for dy in (-reach, reach)]
        if all(self.scene.contains(x, y) for x, y in corners):
            return
        x_min, x_max = self.scene.world.get_xlim()
        y_min, y_max = self.scene.world.get_ylim()
        xs = [x_min, x_max, state.x - reach, state.x + reach]
        ys = [y_min, y_max, state.y - reach, state.y + reach]
        self.scene.set_extent(world_extent(xs, ys, self.robot))

    def redraw(self) -> None:
        """Draw the latest state now (the rate bound is :meth:`update`'s business).

        A window that fails to draw (closed under it, a toolkit error) is given up,
        never passed on: watching must not end the run.
        """
        state = self.state()
        if self.scene is None or state is None or self.closed:
            return
        try:
            self._follow(state)
            self.scene.update(state)
            canvas = self.figure.canvas
            if self._blit:
                self.scene.draw_frame()
                canvas.blit(self.figure.bbox)
            else:
                canvas.draw_idle()
            canvas.flush_events()
        except Exception:
            self.closed = True
            return
        self.redraws += 1


def open_live_view(
    robot: DiffDriveRobot, *, e_tol: float, phi_norm: float, title: str = ""
) -> LiveView:
    """A live window (pyplot figure, shown without blocking); check
    :func:`live_view_unavailable` first."""
    import matplotlib.pyplot as plt

    figure = plt.figure(figsize=FIGSIZE_IN)
    manager = figure.canvas.manager
    if manager is not None:
        manager.set_window_title("posectl live view")
    plt.show(block=False)
    plt.pause(0.001)  # let the window appear before the run starts
    return LiveView(figure, robot, e_tol=e_tol, phi_norm=phi_norm, title=title)


def wait_until_closed(view: LiveView) -> None:
    """Keep the window up, handling its events, until the user closes it."""
    import matplotlib.pyplot as plt

    if plt.fignum_exists(view.figure.number):
        # Ctrl-C here only closes the window: the run and its files are done.
        with contextlib.suppress(KeyboardInterrupt):
            plt.show(block=True)
