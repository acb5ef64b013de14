"""The bounds every setting and pose is held to: they keep the arithmetic finite and a run
bounded (docs/results.md). Below the settings (config.py) and the checks (guards.py)."""

from __future__ import annotations

from collections.abc import Sequence

__all__ = ["LIMIT", "MAX_STEPS", "pose_out_of_range"]

LIMIT = 1e6
"""The largest magnitude of a pose coordinate (m, m, degrees) and of every positive
setting: a robot 1000 km from its goal driven with a gain of 10⁶ 1/s still computes
wheel speeds far inside float range (~1e13 rad/s before the normalization)."""

MAX_STEPS = 1_000_000
"""The most control steps a run may take by default (``[run] max_steps``): 14 h of
simulated time at the default 50 ms, or 1 s at ``dt = 1e-6``. A time limit needing more
is refused before the run, with the numbers, instead of running for hours."""


def pose_out_of_range(values: Sequence[float]) -> str:
    """Why a pose ``(x m, y m, yaw deg)`` is out of bounds, or ""."""
    for name, value in zip(("x", "y", "yaw_deg"), values, strict=False):
        if abs(value) > LIMIT:
            return f"{name} = {value:g} is out of range"
    return ""
