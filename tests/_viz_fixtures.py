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
from matplotlib.colors import to_rgb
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
