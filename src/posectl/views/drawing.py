"""Drawing the robot to scale: body outline, wheels, heading arrow (matplotlib).

One description of the outline (:func:`robot_polygons`) serves the static figure
(:func:`draw_robot`) and the animation (:class:`RobotSprite`, whose artists are made
once and moved each frame, which is what makes blitting cheap).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from matplotlib.axes import Axes
from matplotlib.patches import Polygon
from numpy.typing import NDArray

from ..robot import DiffDriveRobot

__all__ = [
    "REGIME_COLORS",
    "RobotSprite",
    "draw_robot",
    "regime_spans",
    "robot_polygons",
    "tolerance_square",
]

_WHEEL_WIDTH = 0.047  # m, the P3DX's tyre width

REGIME_COLORS = {
    "translate": "tab:blue",
    "rotate": "tab:orange",
    "reached": "tab:green",
    "stop": "tab:gray",
}
"""One colour per controller regime (``mode`` column), shared by the figure and the
animation so that "orange" means "turning in place" everywhere."""


def _rectangle(
    centre_x: float, centre_y: float, length: float, width: float
) -> NDArray[np.float64]:
    hx, hy = length / 2.0, width / 2.0
    return np.array(
        [
            [centre_x - hx, centre_y - hy],
            [centre_x + hx, centre_y - hy],
            [centre_x + hx, centre_y + hy],
            [centre_x - hx, centre_y + hy],
        ]
    )


def _arrow(length: float, shaft: float, head: float) -> NDArray[np.float64]:
    """An arrow from the origin along +x, ``length`` m long including its head."""
    neck = length - head
    return np.array(
        [
            [0.0, -shaft / 2],
            [neck, -shaft / 2],
            [neck, -head / 2],
            [length, 0.0],
            [neck, head / 2],
            [neck, shaft / 2],
            [0.0, shaft / 2],
        ]
    )


def _local_outline(robot: DiffDriveRobot) -> dict[str, NDArray[np.float64]]:
    """Body, wheels and heading arrow in the robot frame (x forward, y left), metres."""
    wheel_length = 2.0 * robot.wheel_radius
    return {
        "body": _rectangle(0.0, 0.0, robot.body_length, robot.body_width - 2 * _WHEEL_WIDTH),
        "wheel_left": _rectangle(0.0, robot.half_track, wheel_length, _WHEEL_WIDTH),
        "wheel_right": _rectangle(0.0, -robot.half_track, wheel_length, _WHEEL_WIDTH),
        # Longer than half the body so that the head shows in front of it.
        "heading": _arrow(0.7 * robot.body_length, 0.025, 0.09),
    }


def _place(corners: NDArray[np.float64], x: float, y: float, yaw: float) -> NDArray[np.float64]:
    c, s = math.cos(yaw), math.sin(yaw)
    placed: NDArray[np.float64] = corners @ np.array([[c, s], [-s, c]]) + np.array([x, y])
    return placed


def robot_polygons(
    x: float, y: float, yaw: float, robot: DiffDriveRobot
) -> dict[str, NDArray[np.float64]]:
    """World-frame corner arrays (N x 2, metres) of the body and both wheels at a pose.

    The body is centred on the wheel axle (the point localization reports); the
    wheels are ``2 R`` long, at ``+-L`` across.
    """
    local = _local_outline(robot)
    return {name: _place(local[name], x, y, yaw) for name in ("body", "wheel_left", "wheel_right")}


class RobotSprite:
    """The robot drawn once on ``ax`` and moved by :meth:`set_pose`.

    Parameters
    ----------
    ax : Axes
        Axes in world coordinates (metres).
    robot : DiffDriveRobot
        Its outline (body length and width, R, L).
    color : str
        Wheels, arrow and body tint.
    alpha : float
        Overall opacity.
    fill : bool
        Filled wheels and tinted body; False draws outlines only.
    linestyle : str
        Outline style.
    zorder : float
        Drawing order; the arrow goes one above.
    animated : bool
        Leave the artists out of normal draws (for blitting).
    """

    def __init__(
        self,
        ax: Axes,
        robot: DiffDriveRobot,
        *,
        color: str = "tab:blue",
        alpha: float = 1.0,
        fill: bool = True,
        linestyle: str = "-",
        zorder: float = 3,
        animated: bool = False,
    ) -> None:
        self._local = _local_outline(robot)
        self._alpha = alpha
        self._fill = fill
        self.parts: dict[str, Polygon] = {}
        for name, corners in self._local.items():
            patch = Polygon(
                corners,
                closed=True,
                linestyle=linestyle,
                linewidth=1.2,
                zorder=zorder + (1 if name == "heading" else 0),
                animated=animated,
            )
            ax.add_patch(patch)
            self.parts[name] = patch
        self.set_color(color)

    @property
    def artists(self) -> list[Polygon]:
        """The patches, in drawing order."""
        return list(self.parts.values())

    def set_color(self, color: str) -> None:
        """Recolour the robot (the regime colour in the animation)."""
        for name, patch in self.parts.items():
            if name == "body":
                patch.set_facecolor(color if self._fill else "none")
                patch.set_edgecolor("black" if self._fill else color)
                # The tint keeps the trail and the goal visible through the body.
                patch.set_alpha(self._alpha * (0.35 if self._fill else 1.0))
            else:
                patch.set_facecolor(color if (self._fill or name == "heading") else "none")
                patch.set_edgecolor(color)
                patch.set_alpha(self._alpha)

    def set_pose(self, x: float, y: float, yaw: float) -> None:
        """Move the robot to (x m, y m, yaw rad)."""
        for name, patch in self.parts.items():
            patch.set_xy(_place(self._local[name], x, y, yaw))


def draw_robot(
    ax: Axes,
    x: float,
    y: float,
    yaw: float,
    robot: DiffDriveRobot,
    *,
    color: str = "tab:blue",
    alpha: float = 1.0,
    fill: bool = True,
    linestyle: str = "-",
    zorder: int = 3,
) -> list[Polygon]:
    """Draw the robot at (x m, y m, yaw rad) on ``ax``; returns the artists made."""
    sprite = RobotSprite(
        ax, robot, color=color, alpha=alpha, fill=fill, linestyle=linestyle, zorder=zorder
    )
    sprite.set_pose(x, y, yaw)
    return sprite.artists


def tolerance_square(goal_x: float, goal_y: float, e_tol: float) -> NDArray[np.float64]:
    """Corners of the handout's tolerance square around the goal (metres)."""
    return _rectangle(goal_x, goal_y, 2.0 * e_tol, 2.0 * e_tol)


def regime_spans(
    t: NDArray[np.float64], modes: Sequence[str], regime: str
) -> list[tuple[float, float]]:
    """Time intervals (s) during which ``modes`` equals ``regime``."""
    spans = []
    begin: float | None = None
    for index, mode in enumerate(modes):
        if mode == regime and begin is None:
            begin = float(t[index])
        elif mode != regime and begin is not None:
            spans.append((begin, float(t[index])))
            begin = None
    if begin is not None:
        spans.append((begin, float(t[-1])))
    return spans
