"""The live view: when a window can open, and what it draws from the loop's steps."""

from __future__ import annotations

import math
from dataclasses import replace

import matplotlib
import numpy as np
import pytest
from _viz_fixtures import nearest_in_patch
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from posectl.config import load_config
from posectl.geometry import Pose
from posectl.jobs import run
from posectl.loop import LoopStep
from posectl.robot import P3DX
from posectl.views.drawing import REGIME_COLORS
from posectl.views.live import LiveView, live_view_unavailable
from posectl.views.scene import FIGSIZE_IN


def test_no_display_means_no_window_on_linux(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr("sys.platform", "linux")
    why = live_view_unavailable({})
    assert why is not None and "no display" in why


def test_a_non_interactive_backend_means_no_window(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(matplotlib.rcParams, "backend", "agg")
    why = live_view_unavailable({"DISPLAY": ":0"})
    assert why is not None and "agg" in why


class _Clock:
    """A wall clock the test moves by hand."""

    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def _agg_view(clock: _Clock) -> LiveView:
    figure = Figure(figsize=FIGSIZE_IN, dpi=100)
    FigureCanvasAgg(figure)
    return LiveView(figure, P3DX, e_tol=0.02, phi_norm=10.0, max_rate_hz=10.0, clock=clock)


def _drive(view: LiveView, clock: _Clock, goal: tuple[float, float, float], wall_dt: float) -> None:
    """A kinematic run whose steps go to the view, ``wall_dt`` wall seconds apart."""

    def on_step(step: LoopStep) -> None:
        clock.now += wall_dt
        view.update(step)

    config = load_config(overrides={"run": {"backend": "kinematic", "goal": list(goal)}})
    run(config, on_step=on_step)


def test_redraws_are_bounded_whatever_the_step_rate() -> None:
    clock = _Clock()
    view = _agg_view(clock)
    _drive(view, clock, (0.6, 0.3, 90.0), wall_dt=0.01)  # 100 steps per wall second
    assert view.steps > 150
    wall = clock.now
    # 10 Hz at most, plus the first frame.
    assert view.redraws <= math.floor(wall * 10.0) + 1
    assert view.redraws >= math.floor(wall * 10.0) - 1


def test_the_view_shows_the_latest_pose_and_finds_the_goal_itself() -> None:
    clock = _Clock()
    view = _agg_view(clock)
    _drive(view, clock, (0.1, 0.05, 45.0), wall_dt=0.15)  # slow steps: every one is drawn
    assert view.redraws == view.steps
    assert view.scene is not None
    gx, gy, gyaw = view.scene.spec.goal
    assert (gx, gy) == pytest.approx((0.1, 0.05)) and gyaw == pytest.approx(math.pi / 4)
    state = view.state()
    assert state is not None
    view.finish("done", Pose(state.x, state.y, state.yaw), "reached")
    frame = np.asarray(view.figure.canvas.buffer_rgba())  # type: ignore[attr-defined]
    wheel = (state.x - P3DX.half_track * math.sin(state.yaw),
             state.y + P3DX.half_track * math.cos(state.yaw))  # fmt: skip
    column, row = view.scene.world_to_pixel(*wheel)
    assert nearest_in_patch(frame, column, row, REGIME_COLORS["reached"], radius=0) < 12


def test_the_view_widens_when_the_robot_leaves_it() -> None:
    clock = _Clock()
    view = _agg_view(clock)
    steps: list[LoopStep] = []
    config = load_config(overrides={"run": {"backend": "kinematic", "goal": [0.6, 0.3, 0.0]}})
    run(config, on_step=steps.append)
    step = steps[0]
    view.update(step)
    assert view.scene is not None
    far = Pose(4.0, -3.0, 1.0)  # a robot pushed far away (a physics simulator can)
    assert not view.scene.contains(far.x, far.y)
    clock.now += 1.0
    view.update(replace(step, t=step.t + 0.05, poses=far.as_row()))
    assert view.scene.contains(far.x, far.y)
    assert view.scene.contains(0.6, 0.3)  # the goal stays in view


def test_no_ghost_robot_is_left_where_the_robot_was() -> None:
    # The background copy must not hold the moving robot: a goal behind the start makes
    # the view widen mid-run (a fresh background), and nothing may stay at the start.
    clock = _Clock()
    view = _agg_view(clock)
    _drive(view, clock, (-2.0, 0.0, 180.0), wall_dt=0.15)
    assert view.scene is not None
    state = view.state()
    assert state is not None and state.x < -1.5
    view.finish("done", Pose(state.x, state.y, state.yaw), "reached")
    frame = np.asarray(view.figure.canvas.buffer_rgba())[..., :3].astype(int)  # type: ignore[attr-defined]
    # Inside the start's body outline, off the trail and the start's dotted edge:
    # the figure's white, not the robot's fill.
    column, row = view.scene.world_to_pixel(0.12, 0.09)
    assert np.all(frame[row - 1 : row + 2, column - 1 : column + 2] >= 250)


def test_a_closed_or_failing_window_never_stops_the_run(monkeypatch: pytest.MonkeyPatch) -> None:
    clock = _Clock()
    view = _agg_view(clock)

    def broken(*args: object) -> None:
        raise RuntimeError("the window is gone")  # what a toolkit says after a close

    monkeypatch.setattr(view.figure.canvas, "blit", broken)
    steps: list[int] = []

    def on_step(step: LoopStep) -> None:
        clock.now += 1.0
        view.update(step)
        steps.append(1)

    config = load_config(overrides={"run": {"backend": "kinematic", "goal": [0.2, 0.1, 0.0]}})
    result = run(config, on_step=on_step)
    assert result.reason == "reached"
    assert view.closed and view.redraws == 0
    assert view.steps == len(steps) == result.steps


def test_closing_the_window_stops_the_drawing() -> None:
    clock = _Clock()
    view = _agg_view(clock)
    view.figure.canvas.callbacks.process("close_event", None)
    assert view.closed
    _drive(view, clock, (0.1, 0.0, 0.0), wall_dt=1.0)
    assert view.redraws == 0 and view.steps > 0
