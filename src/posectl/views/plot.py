"""``plot.png``: the figure of a run, drawn from its saved trace and summary alone
(so ``posectl plot RUN_DIR`` reproduces it from a run folder).

Panels (:data:`PANELS`): the path with the robot drawn to scale at intervals and a
zoom on the goal's tolerance square; position errors and the heading error, each
with its tolerance band; wheel speeds before and after the normalization with
``+-phi_norm``; v and omega as sent. The controller's rotate regime is shaded on
every time axis.

The error axes are *symmetric-log*: linear inside the tolerance band, logarithmic
outside. A linear axis scaled to a 2 m start flattens the last centimetres into a
line, and that is where the interesting things happen (the approach into the square,
chattering at its border, the final turn).

The figure is drawn on its own Agg canvas, without pyplot, so that importing this
module changes no global matplotlib state (a live window may be open).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Polygon
from matplotlib.ticker import SymmetricalLogLocator
from numpy.typing import NDArray

from ..geometry import Pose
from ..record.summary import RunSummary
from ..record.trace import Trace
from ..robot import DiffDriveRobot
from .drawing import REGIME_COLORS, draw_robot, regime_spans, tolerance_square
from .outcome import GoalCheck, controller_label, millimetres
from .scene import fit_aspect, pose_label, world_extent

__all__ = ["PANELS", "make_figure", "outline_indices", "plot_run", "robot_of"]

PANELS = ("path", "position error", "heading error", "wheel speeds", "body velocity")
"""The panel titles of the figure, in order (the path on the left, the rest stacked
on the right)."""

Array = NDArray[np.float64]


def robot_of(summary: RunSummary) -> DiffDriveRobot:
    """The robot description a summary records (the P3DX when it records none)."""
    return summary.robot


def outline_indices(
    x: Array, y: Array, spacing: float, most: int = 12, yaw: Array | None = None,
    turn_radius: float = 0.0,
) -> list[int]:  # fmt: skip
    """Trace rows at which to draw the robot along its path, excluding the start and
    the end: one each ``spacing`` metres of travel, at most ``most``.

    Travel counts turning too when ``yaw`` is given: ``turn_radius`` metres per
    radian (the body's corners sweep that much), so that a turn on the spot gets
    its outlines like a drive does.
    """
    steps = np.hypot(np.diff(x), np.diff(y))
    if yaw is not None and turn_radius > 0.0:
        turns = np.abs(np.angle(np.exp(1j * np.diff(yaw))))
        steps = steps + turn_radius * turns
    travelled = np.concatenate([[0.0], np.cumsum(steps)])
    total = float(travelled[-1])
    if total <= spacing:
        return []
    step = max(spacing, total / (most + 1))
    marks = np.arange(step, total - 0.5 * step, step)
    return sorted({int(i) for i in np.searchsorted(travelled, marks)})


def _control(summary: RunSummary, key: str, default: float) -> float:
    return summary.control(key, default)


def _goal_of(summary: RunSummary) -> tuple[float, float, float]:
    goal = summary.goal
    return goal.x, goal.y, goal.yaw


def _shade_rotate(ax: Axes, t: Array, modes: list[str]) -> None:
    for index, (begin, end) in enumerate(regime_spans(t, modes, "rotate")):
        ax.axvspan(begin, end, color=REGIME_COLORS["rotate"], alpha=0.13, linewidth=0,
                   label="rotate regime" if index == 0 else None)  # fmt: skip


def _time_axis(ax: Axes, t: Array, label: bool) -> None:
    ax.set_xlim(float(t[0]), float(t[-1]) if t[-1] > t[0] else float(t[0]) + 1.0)
    ax.grid(True, alpha=0.3)
    if label:
        ax.set_xlabel("t [s]")
    else:
        ax.tick_params(labelbottom=False)


def _inset_corner(ax: Axes, x: Array, y: Array, size: float) -> tuple[float, float]:
    """Lower-left corner (axes fraction) of the corner box of side ``size`` that the
    path crosses least, for the goal zoom."""
    points = ax.transAxes.inverted().transform(ax.transData.transform(np.column_stack([x, y])))
    corners = [(0.02, 0.02), (0.98 - size, 0.02), (0.02, 0.98 - size), (0.98 - size, 0.98 - size)]

    def crossings(corner: tuple[float, float]) -> int:
        inside = (
            (points[:, 0] > corner[0] - 0.03) & (points[:, 0] < corner[0] + size + 0.03)
            & (points[:, 1] > corner[1] - 0.03) & (points[:, 1] < corner[1] + size + 0.03)
        )  # fmt: skip
        return int(np.count_nonzero(inside))

    return min(corners, key=crossings)


def _goal_zoom(
    ax: Axes, trace: Trace, summary: RunSummary, goal: tuple[float, float, float],
    e_tol: float,
) -> None:  # fmt: skip
    """An inset on the goal where the tolerance square is large enough to read."""
    x, y, yaw = trace.true_pose()
    gx, gy, gyaw = goal
    final_distance = math.hypot(float(x[-1]) - gx, float(y[-1]) - gy)
    half = max(2.5 * e_tol, min(1.3 * final_distance, 10 * e_tol), 0.025)
    size = 0.34
    corner = _inset_corner(ax, x, y, size)
    inset = ax.inset_axes((corner[0], corner[1], size, size))
    inset.set_xlim(gx - half, gx + half)
    inset.set_ylim(gy - half, gy + half)
    inset.set_aspect("equal", adjustable="box")
    # The title gives the scale; tick labels in millimetres of 8 m would be noise.
    inset.set_xticks([])
    inset.set_yticks([])
    _set_title(inset, f"goal zoom ±{half * 1000:.0f} mm", fontsize=7, pad=2)
    square = tolerance_square(gx, gy, e_tol)
    inset.add_patch(Polygon(square, closed=True, facecolor="tab:red", alpha=0.15,
                            edgecolor="tab:red", linewidth=1.0,
                            label="e_tol square"))  # fmt: skip
    if trace.has("x_true"):
        inset.plot(trace["x"], trace["y"], color="tab:gray", linewidth=0.8, alpha=0.8,
                   label="localized")  # fmt: skip
    inset.plot(x, y, color="tab:blue", linewidth=1.2, label="path")
    length = 0.7 * half
    inset.annotate("", xy=(gx + length * math.cos(gyaw), gy + length * math.sin(gyaw)),
                   xytext=(gx, gy), arrowprops={"arrowstyle": "->", "color": "tab:red",
                                                "linestyle": "--", "lw": 1.0})  # fmt: skip
    inset.plot([gx], [gy], "+", color="tab:red", markersize=8)
    end_color = REGIME_COLORS["reached"] if summary.reached else "tab:blue"
    inset.plot([x[-1]], [y[-1]], "o", color=end_color, markersize=5)
    heading_x = [x[-1], x[-1] + length * math.cos(yaw[-1])]
    heading_y = [y[-1], y[-1] + length * math.sin(yaw[-1])]
    inset.plot(heading_x, heading_y, color=end_color, linewidth=1.5)
    # The marks stand for what they mark: the goal's + and dashed heading, the
    # final position's dot and its heading line; only what the zoom shows.
    handles, _ = inset.get_legend_handles_labels()
    near = np.maximum(np.abs(x - gx), np.abs(y - gy)) <= half
    if not np.any(near):
        handles = [h for h in handles if h.get_label() == "e_tol square"]
    handles.append(Line2D([], [], color="tab:red", linestyle="--", marker="+", markersize=7,
                          label="goal, heading"))  # fmt: skip
    if near[-1]:
        handles.append(Line2D([], [], color=end_color, linewidth=1.5, marker="o", markersize=4,
                              label="final, heading"))  # fmt: skip
    inset.legend(handles=handles, loc="best", fontsize=6, framealpha=0.85, handlelength=1.6,
                 borderpad=0.3, labelspacing=0.25)  # fmt: skip


def _fit_limits(
    ax: Axes, x: Array, y: Array, goal: tuple[float, float, float], robot: DiffDriveRobot
) -> None:
    """World limits holding the path, the goal and the robot drawn anywhere on them, at
    equal scale in the axes' (fixed) box: limits chosen here, not by autoscaling, so
    that nothing is cut when the figure is saved."""
    extent = world_extent(np.append(x, goal[0]), np.append(y, goal[1]), robot)
    box = ax.get_position()
    width_in, height_in = ax.get_figure().get_size_inches()  # type: ignore[union-attr]
    x_min, x_max, y_min, y_max = fit_aspect(extent, box.width * width_in / (box.height * height_in))
    ax.set_xlim(x_min, x_max)
    ax.set_ylim(y_min, y_max)
    ax.set_aspect("equal", adjustable="box")


def _path_panel(ax: Axes, trace: Trace, summary: RunSummary, robot: DiffDriveRobot) -> None:
    x, y, yaw = trace.true_pose()
    t = trace["t"]
    goal = _goal_of(summary)
    gx, gy, gyaw = goal
    outlines = outline_indices(x, y, spacing=robot.body_length, yaw=yaw,
                               turn_radius=0.5 * robot.body_length)  # fmt: skip
    for index in outlines:
        draw_robot(ax, x[index], y[index], yaw[index], robot, color="tab:blue", alpha=0.22,
                   fill=False, zorder=2)  # fmt: skip
    if trace.has("x_true"):
        ax.plot(trace["x"], trace["y"], color="tab:gray", linewidth=0.8, alpha=0.7,
                label="localized")  # fmt: skip
    ax.plot(x, y, color="tab:blue", linewidth=1.6, label="path")
    draw_robot(ax, x[0], y[0], yaw[0], robot, color="tab:green", zorder=4)
    draw_robot(ax, gx, gy, gyaw, robot, color="tab:red", fill=False, linestyle="--", zorder=4)
    draw_robot(ax, x[-1], y[-1], yaw[-1], robot, color="tab:blue", zorder=5)
    e_tol = _control(summary, "e_tol", 0.02)
    square = tolerance_square(gx, gy, e_tol)
    ax.fill(square[:, 0], square[:, 1], color="tab:red", alpha=0.35, zorder=6,
            label=f"e_tol {e_tol * 1000:g} mm")  # fmt: skip
    ax.plot([], [], color="tab:green", linewidth=6, alpha=0.5, label="start")
    ax.plot([], [], color="tab:red", linestyle="--", label="goal")
    ax.plot([], [], color="tab:blue", linewidth=6, alpha=0.5, label="end")
    if outlines:
        ax.plot([], [], color="tab:blue", alpha=0.4, label="robot on the way (time)")
    _fit_limits(ax, x, y, goal, robot)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=7)
    # Times at the outlines let the path be read against the time panels (every
    # other one when there are many, so that they stay readable).
    for index in outlines[1::2] if len(outlines) > 6 else outlines:
        ax.annotate(f"{t[index]:.1f} s", (x[index], y[index]), xytext=(0, -2),
                    textcoords="offset points", fontsize=6.5, color="tab:blue", ha="center",
                    va="top", zorder=7)  # fmt: skip
    _goal_zoom(ax, trace, summary, goal, e_tol)


def _set_title(ax: Axes, text: str, **style: Any) -> None:
    """A title right above ``ax`` (``pad`` points), at a height given, not searched for.

    Left to place itself, a title lays out the ticks of its axes, of their twin and of
    their inset once more at each draw and measures their labels, to clear what sits
    above the axes (about a tenth of the figure's drawing time). Nothing does here:
    ticks and x labels are below, no axis has an offset text, so the height it would
    find is this one (the same pixels).
    """
    ax.set_title(text, y=1.0, **style)


def _symlog(ax: Axes, band: float, values: Array) -> None:
    """Linear inside +-band, logarithmic outside; limits that hold ``values`` and the
    band with room to spare (a one-signed error does not get an empty mirror half)."""
    finite = values[np.isfinite(values)]
    low = min(float(finite.min()) if finite.size else 0.0, -band)
    high = max(float(finite.max()) if finite.size else 0.0, band)
    # Padding of a factor 2 on the log side, a band's width on the linear side.
    bottom = low * 2.0 if low < -band else -2.0 * band
    top = high * 2.0 if high > band else 2.0 * band
    # The linear band (2 linscale decades high) keeps a third of the height when many
    # decades are shown, so that its three tick labels (-band, 0, band) stay apart.
    decades = math.log10(max(-bottom, band) / band) + math.log10(max(top, band) / band)
    ax.set_yscale("symlog", linthresh=band, linscale=max(1.0, 0.25 * decades))
    ax.set_ylim(bottom, top)
    # Fewer decades ticked when one per decade would not leave 14 points per label
    # (8-point labels: a power of ten with its exponent is 11 points tall).
    ax.tick_params(axis="y", labelsize=8)
    figure = ax.get_figure()
    assert isinstance(figure, Figure)
    height_pt = ax.get_position().height * figure.get_size_inches()[1] * 72
    locator = ax.yaxis.get_major_locator()
    assert isinstance(locator, SymmetricalLogLocator)
    locator.set_params(numticks=max(3, int(height_pt // 14)))


def _symlog_note(ax: Axes, band: str) -> None:
    """Say on the panel how to read its axis."""
    _set_title(ax, f"symlog axis: linear inside {band}, logarithmic outside", fontsize=7.5,
               loc="right", color="0.35")  # fmt: skip


def _position_panel(ax: Axes, trace: Trace, summary: RunSummary) -> None:
    t, modes = trace["t"], trace.modes()
    e_tol = _control(summary, "e_tol", 0.02)
    distance = np.hypot(trace["e_x"], trace["e_y"])
    _shade_rotate(ax, t, modes)
    ax.axhspan(-e_tol, e_tol, color="tab:green", alpha=0.18, label=f"±e_tol {e_tol * 1000:g} mm")
    ax.plot(t, trace["e_x"], color="tab:blue", label="$e_x$")
    ax.plot(t, trace["e_y"], color="tab:orange", label="$e_y$")
    ax.plot(t, distance, color="black", linewidth=1.0, label="distance")
    _symlog(ax, e_tol, np.concatenate([trace["e_x"], trace["e_y"], distance]))
    ax.set_ylabel("[m] (symlog)")
    _symlog_note(ax, "±e_tol")
    ax.legend(loc="upper right", fontsize=7, ncol=3)


def _heading_panel(ax: Axes, trace: Trace, summary: RunSummary) -> None:
    t, modes = trace["t"], trace.modes()
    yaw_tol = _control(summary, "yaw_tol", 1.0)
    e_yaw = np.degrees(trace["e_yaw"])
    _shade_rotate(ax, t, modes)
    ax.axhspan(-yaw_tol, yaw_tol, color="tab:purple", alpha=0.18, label=f"±yaw_tol {yaw_tol:g}°")
    ax.plot(t, e_yaw, color="tab:purple", label=r"$e_\gamma$")
    _symlog(ax, yaw_tol, e_yaw)
    ax.set_ylabel("[°] (symlog)")
    _symlog_note(ax, "±yaw_tol")
    ax.legend(loc="upper right", fontsize=7, ncol=3)


def _wheels_panel(ax: Axes, trace: Trace, summary: RunSummary) -> None:
    t, modes = trace["t"], trace.modes()
    phi_norm = _control(summary, "phi_norm", 10.0)
    _shade_rotate(ax, t, modes)
    before = trace.has("phi_r") and trace.has("phi_l")  # a controller of one's own may not say
    if before:
        ax.plot(t, trace["phi_r"], color="tab:blue", linestyle=":",
                label=r"$\dot\varphi_R$ before")  # fmt: skip
        ax.plot(t, trace["phi_l"], color="tab:orange", linestyle=":",
                label=r"$\dot\varphi_L$ before")  # fmt: skip
    ax.plot(t, trace["phi_r_n"], color="tab:blue", label=r"$\dot\varphi_{RN}$ sent")
    ax.plot(t, trace["phi_l_n"], color="tab:orange", label=r"$\dot\varphi_{LN}$ sent")
    if trace.has("phi_r_meas"):
        ax.plot(
            t,
            trace["phi_r_meas"],
            color="tab:cyan",
            linewidth=0.8,
            label=r"$\dot\varphi_R$ measured",
        )
        ax.plot(
            t,
            trace["phi_l_meas"],
            color="tab:brown",
            linewidth=0.8,
            label=r"$\dot\varphi_L$ measured",
        )
    for sign in (1, -1):
        ax.axhline(sign * phi_norm, color="red", linestyle="--", linewidth=1.0,
                   label=r"$\pm\dot\varphi_{norm}$" if sign > 0 else None)  # fmt: skip
    # Room for what the generator asked before normalization, up to 4x phi_norm: past
    # that the sent speeds would be squashed into a flat line.
    sent = np.concatenate([trace["phi_r_n"], trace["phi_l_n"]])
    top = max(phi_norm * 1.15, float(np.nanmax(np.abs(sent))) * 1.15, 1.0)
    pre = (
        float(np.nanmax(np.abs(np.concatenate([trace["phi_r"], trace["phi_l"]]))))
        if before
        else 0.0
    )
    limit = max(top, min(pre * 1.05, 4 * top))
    ax.set_ylim(-limit, limit)
    ax.set_ylabel("[rad/s]")
    ax.legend(loc="upper right", fontsize=7, ncol=3)


def _zero_aligned(series: list[tuple[Array, float]]) -> list[tuple[float, float]]:
    """Limits for twin axes that put zero at the same height on each.

    Each entry is (values, smallest full scale): a series that is all but zero
    (v during a turn on the spot) gets that scale instead of a 1e-16 axis.
    """
    scales, highs, lows = [], [], []
    for values, floor in series:
        finite = values[np.isfinite(values)]
        high = max(float(finite.max()), 0.0) if finite.size else 0.0
        low = max(-float(finite.min()), 0.0) if finite.size else 0.0
        scale = max(high, low, floor)
        scales.append(scale)
        highs.append(high / scale)
        lows.append(low / scale)
    top, bottom = max(max(highs), 0.1) * 1.1, max(max(lows), 0.05) * 1.1
    return [(-bottom * scale, top * scale) for scale in scales]


def _velocity_panel(ax: Axes, trace: Trace, robot: DiffDriveRobot) -> None:
    t, modes = trace["t"], trace.modes()
    _shade_rotate(ax, t, modes)
    v, omega = trace.sent_velocity(robot)
    ax.plot(t, v, color="tab:blue", label="$v$ [m/s]")
    ax.set_ylabel("$v$ [m/s]", color="tab:blue")
    twin = ax.twinx()
    twin.plot(t, omega, color="tab:red", label=r"$\omega$ [rad/s]")
    (v_low, v_high), (w_low, w_high) = _zero_aligned([(v, 0.05), (omega, 0.05)])
    ax.set_ylim(v_low, v_high)
    twin.set_ylim(w_low, w_high)
    twin.set_ylabel(r"$\omega$ [rad/s]", color="tab:red")
    lines = ax.get_legend_handles_labels()
    twin_lines = twin.get_legend_handles_labels()
    ax.legend(lines[0] + twin_lines[0], lines[1] + twin_lines[1], loc="upper right", fontsize=7,
              ncol=3)  # fmt: skip


def _title(summary: RunSummary) -> str:
    def pose(p: Pose) -> str:
        return pose_label(p.x, p.y, p.yaw_deg)

    check = GoalCheck.of(summary)
    return (
        f"posectl · {summary.backend} · {controller_label(summary)}"
        f" · {pose(summary.start)} → {pose(summary.goal)} · {summary.reason} in "
        f"{_number(summary.time_s):.2f} s · position error "
        f"{millimetres(_number(summary.position_error_m))} "
        f"(bound {millimetres(check.position_bound_m)}) · heading error "
        f"{_number(summary.heading_error_deg):.2f}° (bound {check.yaw_tol_deg:g}°)"
    )


def _number(value: float) -> float:
    """0 for a value the summary does not know (NaN)."""
    return value if math.isfinite(value) else 0.0


_PATH_BOX = (0.058, 0.065, 0.42, 0.865)  # figure fractions: left, bottom, width, height
_TIME_LEFT, _TIME_WIDTH = 0.545, 0.405
_TIME_BOTTOM, _TIME_TOP, _TIME_GAP = 0.065, 0.93, 0.035


def make_figure(trace: Trace, summary: RunSummary) -> Figure:
    """The run's figure (see :data:`PANELS`), on an Agg canvas of its own.

    The layout is fixed, not computed by a layout engine, because the path's limits
    are fitted to its box at equal scale and must not change after that.
    """
    robot = robot_of(summary)
    figure = Figure(figsize=(14, 8.5))
    FigureCanvasAgg(figure)
    path_ax = figure.add_axes(_PATH_BOX)
    height = (_TIME_TOP - _TIME_BOTTOM - 3 * _TIME_GAP) / 4
    time_axes: list[Axes] = []
    for row in range(4):
        bottom = _TIME_TOP - (row + 1) * height - row * _TIME_GAP
        share = time_axes[0] if time_axes else None
        time_axes.append(figure.add_axes((_TIME_LEFT, bottom, _TIME_WIDTH, height), sharex=share))
    if len(trace):
        t = trace["t"]
        _path_panel(path_ax, trace, summary, robot)
        _position_panel(time_axes[0], trace, summary)
        _heading_panel(time_axes[1], trace, summary)
        _wheels_panel(time_axes[2], trace, summary)
        _velocity_panel(time_axes[3], trace, robot)
        for index, ax in enumerate(time_axes):
            _time_axis(ax, t, label=index == 3)
    for ax, title in zip([path_ax, *time_axes], PANELS, strict=True):
        _set_title(ax, title, fontsize=10, loc="left")
    figure.suptitle(_title(summary), fontsize=11, y=0.985)
    return figure


def plot_run(trace: Trace, summary: RunSummary, path: Path) -> None:
    """Write the run's figure to ``path`` (PNG)."""
    make_figure(trace, summary).savefig(path, dpi=110)
