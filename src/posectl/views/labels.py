"""Labels placed apart: point labels that do not cover each other, the legend or the
marks they sit among.

Each label tries positions around its point, nearest first (eight directions on
growing rings), and takes the first whose box is inside the axes and clear of every
box already taken; a label pushed away from its point gets a thin leader line. The
boxes are measured on the drawn figure, so the figure's layout must be final first:
:func:`freeze_layout`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Literal

from matplotlib.axes import Axes
from matplotlib.backend_bases import RendererBase
from matplotlib.figure import Figure
from matplotlib.legend import Legend
from matplotlib.text import Annotation, Text
from matplotlib.transforms import Bbox

__all__ = ["freeze_layout", "place_labels"]

_RINGS_PT = (4.0, 9.0, 16.0, 25.0, 36.0, 50.0, 66.0, 85.0)
"""Offsets of the candidate positions from the point, points."""

_DIRECTIONS = (45, 135, -45, -135, 0, 180, 90, -90)
"""Candidate directions, degrees: the corners first (a label beside its point)."""

_GAP_PX = 6.0
"""Least gap between two labels, pixels: apart enough not to read as one."""

HA = Literal["left", "center", "right"]
VA = Literal["bottom", "center", "top"]


def freeze_layout(figure: Figure) -> None:
    """Draw ``figure`` once and keep its layout (a layout engine would move the axes
    again when saving) and its legends where they are (``loc="best"`` would move them
    onto the labels placed next)."""
    figure.canvas.draw()
    figure.set_layout_engine("none")
    for legend in figure.findobj(Legend):
        box = legend.get_window_extent().transformed(legend.axes.transAxes.inverted())
        legend.set_loc((box.x0, box.y0))


def _taken(figure: Figure) -> list[Bbox]:
    """Boxes of the texts and legends already drawn."""
    renderer = figure.canvas.get_renderer()  # type: ignore[attr-defined]
    boxes = [legend.get_window_extent(renderer) for legend in figure.findobj(Legend)]
    for text in figure.findobj(Text):
        if text.get_visible() and text.get_text().strip() and text.axes is not None:
            boxes.append(Text.get_window_extent(text, renderer))
    return boxes


def place_labels(
    ax: Axes,
    points: Sequence[tuple[float, float]],
    labels: Sequence[str],
    *,
    colors: Sequence[object] | None = None,
    fontsize: float = 7.0,
    marks: Sequence[tuple[float, float, float, float]] | None = None,
    marks_px: float = 4.0,
) -> list[Annotation]:
    """Write ``labels[i]`` next to the data point ``points[i]`` of ``ax``, apart.

    Parameters
    ----------
    ax : Axes
        Axes of a figure whose layout is final (see :func:`freeze_layout`).
    points : sequence of (x, y)
        The labelled points, data coordinates.
    labels : sequence of str
        One label per point.
    colors : sequence or None
        Text (and leader line) colour per label; black when None.
    fontsize : float
        Points.
    marks : sequence of (x, y, dx, dy) or None
        Marks on the axes that no label may cover: a dot at the data point (x, y)
        and an arrow (dx, dy) inches long from it (0, 0 for none). None: a dot at
        each labelled point.
    marks_px : float
        Half-size of a dot, and half-width of an arrow, pixels.

    Returns
    -------
    list of Annotation
        The labels, in order. A label with no free position takes the nearest one.
    """
    figure = ax.get_figure()
    assert isinstance(figure, Figure)
    renderer = figure.canvas.get_renderer()  # type: ignore[attr-defined]
    frame = ax.get_window_extent(renderer)
    taken = _taken(figure)  # texts: kept _GAP_PX apart
    covered: list[Bbox] = []  # marks: not covered
    dpi = figure.dpi
    drawn = marks if marks is not None else [(x, y, 0.0, 0.0) for x, y in points]
    for mx, my, dx, dy in drawn:
        x, y = ax.transData.transform((mx, my))
        for step in (0.0, 0.25, 0.5, 0.75, 1.0):  # boxes along the arrow
            cx, cy = x + step * dx * dpi, y + step * dy * dpi
            covered.append(Bbox.from_extents(cx - marks_px, cy - marks_px, cx + marks_px,
                                             cy + marks_px))  # fmt: skip
    placed = []
    for index, (point, label) in enumerate(zip(points, labels, strict=True)):
        color = colors[index] if colors is not None else "black"
        probe = ax.annotate(label, point, xytext=(0, 0), textcoords="offset points",
                            fontsize=fontsize)  # fmt: skip
        candidates = [(radius, angle) for radius in _RINGS_PT for angle in _DIRECTIONS]
        # The first free position; the nearest one when none is free.
        radius, angle = next(
            (c for c in candidates if _free(_box(probe, *c, renderer), frame, taken, covered)),
            candidates[0],
        )
        probe.remove()
        dx, dy, ha, va = _offset(radius, angle)
        # A label pushed away from its point gets a leader line back to it.
        arrow = {"arrowstyle": "-", "color": color, "linewidth": 0.6, "alpha": 0.7,
                 "shrinkA": 1, "shrinkB": 2} if radius > _RINGS_PT[1] else None  # fmt: skip
        note = ax.annotate(label, point, xytext=(dx, dy), textcoords="offset points", ha=ha,
                           va=va, fontsize=fontsize, color=color, zorder=6,
                           arrowprops=arrow)  # fmt: skip
        taken.append(_box(note, radius, angle, renderer))
        placed.append(note)
    return placed


def _offset(radius: float, angle: float) -> tuple[float, float, HA, VA]:
    """Offset (points) and alignment of a label at ``radius`` points, ``angle`` degrees
    from its point: the label's near corner or edge towards the point."""
    dx, dy = radius * math.cos(math.radians(angle)), radius * math.sin(math.radians(angle))
    ha: HA = "left" if dx > 0.5 else "right" if dx < -0.5 else "center"
    va: VA = "bottom" if dy > 0.5 else "top" if dy < -0.5 else "center"
    return dx, dy, ha, va


def _box(note: Annotation, radius: float, angle: float, renderer: RendererBase) -> Bbox:
    """The text box of ``note`` moved to that position, pixels."""
    dx, dy, ha, va = _offset(radius, angle)
    note.xyann = (dx, dy)
    note.set_horizontalalignment(ha)
    note.set_verticalalignment(va)
    note.update_positions(renderer)  # Text.get_window_extent: the text box, not the arrow
    return Text.get_window_extent(note, renderer)


def _free(box: Bbox, frame: Bbox, taken: list[Bbox], covered: list[Bbox]) -> bool:
    inside = frame.x0 <= box.x0 and box.x1 <= frame.x1 and frame.y0 <= box.y0 <= box.y1 <= frame.y1
    clear = box.padded(_GAP_PX)  # apart, not touching
    if not inside or any(box.overlaps(mark) for mark in covered):
        return False
    return not any(clear.overlaps(other) for other in taken)
