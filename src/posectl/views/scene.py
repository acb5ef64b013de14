"""The top-down view of a run, shared by the animation and the live view.

The view is a fixed layout: the world (the P3DX to scale, its trail, the goal with
its heading and the tolerance square), a readout (time, errors, regime), the wheel
speeds against ``phi_norm``, and a zoom on the goal where the tolerance square is
large enough to see the robot enter it.

Everything that does not move is drawn once; the moving artists are ``animated``
and drawn over a saved copy of the background (blitting), so that a frame costs a
few patches and two texts, not a whole figure.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from matplotlib.artist import Artist
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Polygon, Rectangle
from matplotlib.text import Text
from numpy.typing import NDArray

from ..robot import DiffDriveRobot
from .drawing import REGIME_COLORS, RobotSprite, tolerance_square

__all__ = [
    "FIGSIZE_IN",
    "FrameState",
    "RunScene",
    "SceneSpec",
    "fit_aspect",
    "pose_label",
    "world_extent",
]

FIGSIZE_IN = (9.6, 5.4)
"""Figure size, inches; at the default 100 dpi a 960 x 540 px (16:9) frame."""

_GOAL_COLOR = "tab:red"
_TRAIL_COLOR = "#34495e"
_WORLD_BOX = (0.07, 0.085, 0.515, 0.83)  # figure fractions: left, bottom, width, height
_MONO = "DejaVu Sans Mono"  # ships with matplotlib, so the readout never reflows


@dataclass(frozen=True)
class SceneSpec:
    """What the view shows that does not change during a run.

    Attributes
    ----------
    robot : DiffDriveRobot
        Outline and wheel geometry.
    start, goal : tuple of float
        (x m, y m, yaw rad).
    e_tol : float
        Half-width of the tolerance square, metres.
    phi_norm : float
        The normalization's wheel speed limit, rad/s.
    extent : tuple of float
        World area to show (x_min, x_max, y_min, y_max), metres; widened to the
        axes' aspect ratio.
    title : str
        The line above the view.
    measured : bool
        Show measured wheel speeds next to the commanded ones.
    """

    robot: DiffDriveRobot
    start: tuple[float, float, float]
    goal: tuple[float, float, float]
    e_tol: float
    phi_norm: float
    extent: tuple[float, float, float, float]
    title: str = ""
    measured: bool = False

    @property
    def zoom_half_width(self) -> float:
        """Half-width of the goal zoom, metres: the tolerance square fills 40 % of it."""
        return max(2.5 * self.e_tol, 0.025)


@dataclass(frozen=True)
class FrameState:
    """What one frame shows.

    Attributes
    ----------
    t : float
        Simulated time, seconds.
    x, y, yaw : float
        Pose drawn (m, m, rad).
    e_x, e_y, e_yaw : float
        The controller's errors (m, m, rad).
    mode : str
        The regime (``translate``, ``rotate``, ``reached``, ``stop``).
    phi_r, phi_l : float
        Wheel speeds before normalization, rad/s.
    phi_r_n, phi_l_n : float
        Wheel speeds sent, rad/s.
    trail_x, trail_y : array of float
        The path travelled so far, metres.
    phi_r_meas, phi_l_meas : float or None
        Measured wheel speeds, rad/s, where the backend reports them.
    pace : str
        How the view runs against the clock ("1× real time", "live").
    result : str
        A closing line (the run's outcome), shown when not empty.
    """

    t: float
    x: float
    y: float
    yaw: float
    e_x: float
    e_y: float
    e_yaw: float
    mode: str
    phi_r: float
    phi_l: float
    phi_r_n: float
    phi_l_n: float
    trail_x: NDArray[np.float64]
    trail_y: NDArray[np.float64]
    phi_r_meas: float | None = None
    phi_l_meas: float | None = None
    pace: str = ""
    result: str = ""


def world_extent(
    xs: Sequence[float] | NDArray[np.float64],
    ys: Sequence[float] | NDArray[np.float64],
    robot: DiffDriveRobot,
) -> tuple[float, float, float, float]:
    """The world area that holds the points (x, y) with the robot drawn at any of them.

    The margin is the robot's reach (half its diagonal, or its heading arrow if
    longer) plus 8 % of the span, so that a body turning at the edge of the path
    stays inside the view; the area is at least 3.5 body lengths across, so that a
    turn on the spot is still seen in some surroundings.
    """
    reach = max(0.5 * math.hypot(robot.body_length, robot.body_width), 0.7 * robot.body_length)
    x_min, x_max = float(np.min(xs)), float(np.max(xs))
    y_min, y_max = float(np.min(ys)), float(np.max(ys))
    pad = reach + 0.05 + 0.08 * max(x_max - x_min, y_max - y_min)
    least = 3.5 * robot.body_length / 2
    x_mid, y_mid = (x_min + x_max) / 2, (y_min + y_max) / 2
    x_half = max((x_max - x_min) / 2 + pad, least)
    y_half = max((y_max - y_min) / 2 + pad, least)
    return (x_mid - x_half, x_mid + x_half, y_mid - y_half, y_mid + y_half)


def fit_aspect(
    extent: tuple[float, float, float, float], ratio: float
) -> tuple[float, float, float, float]:
    """``extent`` widened about its centre to width / height = ``ratio``."""
    x_min, x_max, y_min, y_max = extent
    width, height = x_max - x_min, y_max - y_min
    if width < ratio * height:
        grow = (ratio * height - width) / 2
        return (x_min - grow, x_max + grow, y_min, y_max)
    grow = (width / ratio - height) / 2
    return (x_min, x_max, y_min - grow, y_max + grow)


def pose_label(x: float, y: float, yaw_deg: float) -> str:
    """ "(x, y, yaw°)" in metres to the centimetre and whole degrees, never "-0"."""
    return f"({round(x, 2) + 0.0:.2f}, {round(y, 2) + 0.0:.2f}, {round(yaw_deg)}°)"


def _signed(value: float, digits: int) -> str:
    """``value`` with a sign, rounded first so that -0.0004 shows as +0.000, not -0.000."""
    return f"{round(value, digits) + 0.0:+.{digits}f}"


def _fmt_speed(value: float | None) -> str:
    return "    -" if value is None or not math.isfinite(value) else f"{_signed(value, 2):>6}"


class RunScene:
    """The view of one run on ``figure``, updated frame by frame.

    Parameters
    ----------
    spec : SceneSpec
        What does not change.
    figure : Figure
        An empty figure of :data:`FIGSIZE_IN` (any canvas: Agg for files, an
        interactive one for the live view).
    blit : bool
        Draw the moving artists over a saved background (the canvas must support
        it); False leaves them to ordinary full redraws.
    """

    def __init__(self, spec: SceneSpec, figure: Figure, *, blit: bool = True) -> None:
        self.spec = spec
        self.figure = figure
        self.blit = blit
        self._background: object | None = None
        self.drawing_background = False
        """True while :meth:`draw_background` draws (draw_event handlers must wait)."""
        self.world = figure.add_axes(_WORLD_BOX)
        self.readout_ax = figure.add_axes((0.615, 0.595, 0.38, 0.34))
        self.wheels_ax = figure.add_axes((0.665, 0.405, 0.31, 0.10))
        self.zoom = figure.add_axes((0.665, 0.05, 0.19, 0.265))
        self.legend_ax = figure.add_axes((0.86, 0.05, 0.135, 0.265))
        figure.text(0.055, 0.955, spec.title, fontsize=11, fontweight="bold", va="center")
        self._animated: list[Artist] = []
        self._build_world()
        self._build_readout()
        self._build_wheels()
        self._build_zoom()
        self._build_legend()

    # -- layout ------------------------------------------------------------------
    def _animate(self, *artists: Artist) -> None:
        for artist in artists:
            artist.set_animated(self.blit)
            self._animated.append(artist)

    def _build_world(self) -> None:
        ax, spec = self.world, self.spec
        self._set_world_limits(spec.extent)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.grid(True, alpha=0.3)
        ax.tick_params(labelsize=8)
        gx, gy, gyaw = spec.goal
        RobotSprite(ax, spec.robot, color="0.55", fill=False, linestyle=":", zorder=2).set_pose(
            *spec.start
        )
        RobotSprite(
            ax, spec.robot, color=_GOAL_COLOR, fill=False, linestyle="--", zorder=2
        ).set_pose(gx, gy, gyaw)
        square = tolerance_square(gx, gy, spec.e_tol)
        ax.add_patch(Polygon(square, closed=True, facecolor=_GOAL_COLOR, alpha=0.35, zorder=2))
        (self._trail,) = ax.plot([], [], color=_TRAIL_COLOR, linewidth=1.8, zorder=3)
        self._robot = RobotSprite(ax, spec.robot, zorder=4, animated=True)
        self._animate(self._trail, *self._robot.artists)

    def _set_world_limits(self, extent: tuple[float, float, float, float]) -> None:
        width_in, height_in = self.figure.get_size_inches()
        x_min, x_max, y_min, y_max = fit_aspect(
            extent, _WORLD_BOX[2] * width_in / (_WORLD_BOX[3] * height_in)
        )
        self.world.set_xlim(x_min, x_max)
        self.world.set_ylim(y_min, y_max)
        # Equal scale is what "to scale" means; the limits already fit the box.
        self.world.set_aspect("equal", adjustable="box")

    def set_extent(self, extent: tuple[float, float, float, float]) -> None:
        """Show another world area (x_min, x_max, y_min, y_max, metres); redraws the
        background."""
        self._set_world_limits(extent)
        self.draw_background()

    def _build_readout(self) -> None:
        """Static labels (in the background) and one animated value per row."""
        ax = self.readout_ax
        ax.set_axis_off()
        labels = (
            "time",
            "regime",
            r"$e_x$, $e_y$",
            "distance",
            r"$e_\gamma$",
            r"$\dot\varphi_{R}$ sent",
            r"$\dot\varphi_{L}$ sent",
            "",  # the run's outcome, on the last frame, across the whole width
        )
        # One more slot than rows: the outcome takes two lines.
        slots = len(labels) + 1
        self._values: list[Text] = []
        for row, label in enumerate(labels):
            y = 1.0 - row / slots
            ax.text(0.0, y, label, fontsize=9.5, va="top", ha="left", color="0.25")
            value = ax.text(0.25 if label else 0.0, y, "", family=_MONO, fontsize=9.5,
                            va="top", ha="left")  # fmt: skip
            self._values.append(value)
        self._values[1].set_fontweight("bold")
        self._values[-1].set_fontweight("bold")
        self._animate(*self._values)

    def _build_wheels(self) -> None:
        ax, spec = self.wheels_ax, self.spec
        self._bar_limit = 1.3 * spec.phi_norm
        ax.set_xlim(-self._bar_limit, self._bar_limit)
        ax.set_ylim(-0.6, 1.6)
        ax.set_yticks([1, 0], [r"$\dot\varphi_R$", r"$\dot\varphi_L$"])
        ax.tick_params(labelsize=8)
        title = "wheel speeds [rad/s]: bar sent, ○ before normalization"
        if spec.measured:
            title = "wheel speeds [rad/s]\nbar sent, ○ before normalization, red | measured"
        # pad: room for the phi_norm label above the axes.
        ax.set_title(title, fontsize=8, loc="left", pad=14, linespacing=1.1)
        ax.axvline(0.0, color="0.3", linewidth=0.8)
        for sign in (1, -1):
            ax.axvline(sign * spec.phi_norm, color="red", linestyle="--", linewidth=1.0)
        ax.text(spec.phi_norm, 1.62, r"$\dot\varphi_{norm}$", color="red", fontsize=8,
                ha="center", va="bottom")  # fmt: skip
        ax.grid(True, axis="x", alpha=0.3)
        self._bars = [
            Rectangle((0.0, row - 0.3), 0.0, 0.6, color="0.35", zorder=3) for row in (1, 0)
        ]
        for bar in self._bars:
            ax.add_patch(bar)
        (self._before,) = ax.plot([], [], "o", markerfacecolor="none", markeredgecolor="black",
                                  markersize=7, zorder=4, clip_on=False)  # fmt: skip
        (self._measured,) = ax.plot([], [], "|", color="tab:red", markersize=14,
                                    markeredgewidth=2, zorder=5)  # fmt: skip
        self._animate(*self._bars, self._before, self._measured)

    def _build_zoom(self) -> None:
        ax, spec = self.zoom, self.spec
        gx, gy, gyaw = spec.goal
        half = spec.zoom_half_width
        ax.set_xlim(gx - half, gx + half)
        ax.set_ylim(gy - half, gy + half)
        ax.set_aspect("equal", adjustable="box")
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title(f"goal zoom (±{half * 1000:.0f} mm)", fontsize=8, loc="left")
        square = tolerance_square(gx, gy, spec.e_tol)
        ax.add_patch(Polygon(square, closed=True, facecolor=_GOAL_COLOR, alpha=0.15,
                             edgecolor=_GOAL_COLOR, linewidth=1.0))  # fmt: skip
        length = 0.8 * half
        ax.annotate("", xy=(gx + length * math.cos(gyaw), gy + length * math.sin(gyaw)),
                    xytext=(gx, gy), arrowprops={"arrowstyle": "->", "color": _GOAL_COLOR,
                                                 "linestyle": "--", "lw": 1.2})  # fmt: skip
        ax.plot([gx], [gy], "+", color=_GOAL_COLOR, markersize=10)
        (self._zoom_trail,) = ax.plot([], [], color=_TRAIL_COLOR, linewidth=1.2)
        (self._zoom_heading,) = ax.plot([], [], linewidth=2.0)
        (self._zoom_dot,) = ax.plot([], [], "o", markersize=6)
        self._animate(self._zoom_trail, self._zoom_heading, self._zoom_dot)

    def _build_legend(self) -> None:
        ax = self.legend_ax
        ax.set_axis_off()
        handles = [
            Line2D([], [], color=REGIME_COLORS[name], linewidth=6, label=name)
            for name in ("translate", "rotate", "reached", "stop")
        ] + [
            Line2D([], [], color=_GOAL_COLOR, linestyle="--", marker="+", markersize=8,
                   label="goal, heading"),
            Rectangle((0, 0), 1, 1, color=_GOAL_COLOR, alpha=0.35,
                      label=f"e_tol {self.spec.e_tol * 1000:g} mm"),
            Line2D([], [], color=_TRAIL_COLOR, linewidth=1.8, label="trail"),
            Line2D([], [], color="0.55", linestyle=":", label="start"),
            Line2D([], [], color="0.3", linewidth=2.0, marker="o", markersize=5,
                   label="robot, heading"),
        ]  # fmt: skip
        ax.legend(handles=handles, loc="center left", fontsize=7.5, frameon=False,
                  title="robot colour = regime", title_fontsize=7.5,
                  labelspacing=0.35)  # fmt: skip

    # -- frames ------------------------------------------------------------------
    def update(self, state: FrameState) -> None:
        """Move the animated artists to ``state`` (draws nothing)."""
        color = REGIME_COLORS.get(state.mode, "tab:blue")
        self._robot.set_pose(state.x, state.y, state.yaw)
        self._robot.set_color(color)
        self._trail.set_data(state.trail_x, state.trail_y)
        values = (
            f"{state.t:7.2f} s  {state.pace}",
            state.mode,
            f"{_signed(state.e_x, 3):>7} m  {_signed(state.e_y, 3):>7} m",
            f"{math.hypot(state.e_x, state.e_y):7.3f} m",
            f"{_signed(math.degrees(state.e_yaw), 1):>7}°",
            f"{_fmt_speed(state.phi_r_n)} rad/s (before {_fmt_speed(state.phi_r)})",
            f"{_fmt_speed(state.phi_l_n)} rad/s (before {_fmt_speed(state.phi_l)})",
            state.result,
        )
        for text, value in zip(self._values, values, strict=True):
            text.set_text(value)
        self._values[1].set_color(color)
        # The outcome: green when the goal was reached, red for any other end.
        self._values[-1].set_color(REGIME_COLORS["reached"] if state.mode == "reached" else "red")
        limit = self._bar_limit
        sent = (state.phi_r_n, state.phi_l_n)
        for bar, speed in zip(self._bars, sent, strict=True):
            bar.set_width(float(np.clip(speed, -limit, limit)))
        # A wheel speed beyond the panel sits on its edge, so it is still seen.
        before = np.clip([state.phi_r, state.phi_l], -limit, limit)
        self._before.set_data(before, [1, 0])
        if self.spec.measured and state.phi_r_meas is not None and state.phi_l_meas is not None:
            measured = np.clip([state.phi_r_meas, state.phi_l_meas], -limit, limit)
            self._measured.set_data(measured, [1, 0])
        else:
            self._measured.set_data([], [])
        half = 0.7 * self.spec.zoom_half_width
        self._zoom_trail.set_data(state.trail_x, state.trail_y)
        self._zoom_dot.set_data([state.x], [state.y])
        self._zoom_dot.set_color(color)
        self._zoom_heading.set_data(
            [state.x, state.x + half * math.cos(state.yaw)],
            [state.y, state.y + half * math.sin(state.yaw)],
        )
        self._zoom_heading.set_color(color)

    def draw_background(self) -> None:
        """Draw the whole figure; with blitting, keep a copy of what does not move."""
        # A window's draw_event handler (the live view's) paints the moving artists
        # after each full draw; during this draw it must not, or the copy taken below
        # would hold them and leave a ghost robot behind.
        self.drawing_background = True
        try:
            self.figure.canvas.draw()
        finally:
            self.drawing_background = False
        self.capture_background()

    def capture_background(self) -> None:
        """Keep a copy of the canvas as it is now as the background (after a draw,
        which leaves the animated artists out)."""
        if self.blit:
            canvas = self.figure.canvas
            self._background = canvas.copy_from_bbox(self.figure.bbox)  # type: ignore[attr-defined]

    def draw_frame(self) -> None:
        """Draw the animated artists over the saved background (a full draw without
        blitting)."""
        if not self.blit:
            self.figure.canvas.draw()
            return
        if self._background is None:
            self.draw_background()
        canvas = self.figure.canvas
        canvas.restore_region(self._background)  # type: ignore[attr-defined]
        self.draw_animated()

    def draw_animated(self) -> None:
        """Draw the moving artists onto the canvas as it is."""
        for artist in self._animated:
            self.figure.draw_artist(artist)

    def render(self, state: FrameState, *, copy: bool = True) -> NDArray[np.uint8]:
        """The frame of ``state`` from an Agg canvas: an RGB array (height x width x 3),
        or with ``copy=False`` the canvas's own RGBA buffer (height x width x 4), valid
        until the next frame, which saves a copy per frame."""
        self.update(state)
        self.draw_frame()
        rgba = np.asarray(self.figure.canvas.buffer_rgba())  # type: ignore[attr-defined]
        return np.ascontiguousarray(rgba[..., :3]) if copy else rgba

    def world_to_pixel(self, x: float, y: float) -> tuple[int, int]:
        """Image (column, row) of the world point (x m, y m), row 0 at the top."""
        px, py = self.world.transData.transform((x, y))
        height = self.figure.bbox.height
        return round(px), round(height - py)

    def contains(self, x: float, y: float) -> bool:
        """True when the world point (x m, y m) lies in the visible world area."""
        x_min, x_max = self.world.get_xlim()
        y_min, y_max = self.world.get_ylim()
        return x_min <= x <= x_max and y_min <= y <= y_max
