"""Shared runs and pixel helpers for the tests of the animation, live view and plots.

The runs are kinematic (milliseconds each) and written to disk the way
``posectl run`` writes them, so that the tests read them back like a user would.
"""

from __future__ import annotations

import os

os.environ.setdefault("MPLBACKEND", "Agg")  # headless, before anything imports pyplot

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axis import Axis
from matplotlib.colors import to_rgb
from matplotlib.figure import Figure
from matplotlib.text import Text
from numpy.typing import NDArray

from posectl.config import load_config
from posectl.jobs import run_to_folder
from posectl.record.files import load_run
from posectl.record.summary import RunSummary
from posectl.record.trace import Trace


@dataclass
class SavedRun:
    folder: Path
    trace: Trace
    summary: RunSummary


def saved_run(folder: Path, goal: tuple[float, float, float], **settings: Any) -> SavedRun:
    """Drive the kinematic robot from (0, 0, 0) to ``goal`` (m, m, deg), save, read back.

    ``settings`` are more ``[run]`` settings (``time_limit``...)."""
    overrides = {"run": {"backend": "kinematic", "goal": list(goal), **settings}}
    config = load_config(overrides=overrides)
    run_to_folder(config, folder)
    files = load_run(folder)
    return SavedRun(folder, files.trace, files.summary)


def colour_distance(pixel: NDArray[np.uint8], colour: str) -> float:
    """Euclidean RGB distance (0..441) between an image pixel and a matplotlib colour."""
    target = np.array(to_rgb(colour)) * 255.0
    return float(np.linalg.norm(pixel[:3].astype(float) - target))


def nearest_in_patch(
    image: NDArray[np.uint8], column: int, row: int, colour: str, radius: int = 1
) -> float:
    """Smallest colour distance to ``colour`` in the (2 radius + 1)^2 pixels around a point."""
    patch = image[row - radius : row + radius + 1, column - radius : column + radius + 1, :3]
    target = np.array(to_rgb(colour)) * 255.0
    return float(np.min(np.linalg.norm(patch.astype(float) - target, axis=-1)))


def drawn_texts(figure: Figure) -> list[Text]:
    """The visible, non-empty texts of a figure as the last draw placed them, tick
    labels only for the ticks the axis draws."""
    renderer = figure.canvas.get_renderer()  # type: ignore[attr-defined]
    tick_labels: set[int] = set()
    drawn_ticks: set[int] = set()
    for axis in figure.findobj(Axis):
        for tick in axis.get_major_ticks() + axis.get_minor_ticks():
            tick_labels.update({id(tick.label1), id(tick.label2)})
        if not (axis.get_visible() and axis.axes.axison and axis.axes.get_visible()):
            continue  # a twin's shared axis, an axes turned off: no tick is drawn
        # The ticks inside the view, the ones Axis.draw draws (private, but the only
        # way to tell them apart from the spare ticks an axis keeps).
        for tick in axis._update_ticks():
            drawn_ticks.update({id(tick.label1), id(tick.label2)})
    texts = []
    for text in figure.findobj(Text):
        if id(text) in tick_labels and id(text) not in drawn_ticks:
            continue
        if not text.get_text().strip() or not _shown(text):
            continue
        box = Text.get_window_extent(text, renderer)
        if box.width > 0 and box.height > 0:
            texts.append(text)
    return texts


def _shown(text: Text) -> bool:
    """True when ``text`` and the axes holding it are visible."""
    return bool(text.get_visible() and (text.axes is None or text.axes.get_visible()))


def overlapping_texts(figure: Figure, *, margin_px: float = 0.0) -> list[tuple[str, str]]:
    """Pairs of drawn texts whose boxes intersect (by more than ``margin_px`` pixels
    both ways); the figure must have been drawn."""
    renderer = figure.canvas.get_renderer()  # type: ignore[attr-defined]
    texts = drawn_texts(figure)
    boxes = [Text.get_window_extent(text, renderer) for text in texts]
    pairs = []
    for i in range(len(texts)):
        for j in range(i + 1, len(texts)):
            a, b = boxes[i], boxes[j]
            width = min(a.x1, b.x1) - max(a.x0, b.x0)
            height = min(a.y1, b.y1) - max(a.y0, b.y0)
            if width > margin_px and height > margin_px:
                pairs.append((texts[i].get_text(), texts[j].get_text()))
    return pairs


def texts_outside(figure: Figure) -> list[str]:
    """Drawn texts that do not fit inside the figure (cut at its edge)."""
    renderer = figure.canvas.get_renderer()  # type: ignore[attr-defined]
    frame = figure.bbox
    outside = []
    for text in drawn_texts(figure):
        box = Text.get_window_extent(text, renderer)
        inside = frame.x0 - 0.5 <= box.x0 and box.x1 <= frame.x1 + 0.5
        if not (inside and frame.y0 - 0.5 <= box.y0 and box.y1 <= frame.y1 + 0.5):
            outside.append(text.get_text())
    return outside
