"""Start/goal cases: the reference page's list and seeded random ones.

Poses are written as the user writes them: metres and degrees.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .geometry import Pose, wrap_angles

__all__ = ["REFERENCE_CASES", "Case", "case_poses", "random_cases"]


@dataclass(frozen=True, slots=True)
class Case:
    """One start/goal pair.

    Attributes
    ----------
    name : str
        Unique name of the case.
    start, goal : tuple of float
        (x m, y m, yaw degrees).
    """

    name: str
    start: tuple[float, float, float]
    goal: tuple[float, float, float]

    @property
    def start_pose(self) -> Pose:
        """The start as a Pose (radians)."""
        return Pose.from_deg(*self.start)

    @property
    def goal_pose(self) -> Pose:
        """The goal as a Pose (radians)."""
        return Pose.from_deg(*self.goal)


def case_poses(cases: Sequence[Case]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Starts and goals of ``cases`` as (N, 3) arrays (m, m, rad): the poses of
    :attr:`Case.start_pose` and :attr:`Case.goal_pose` (headings wrapped to (-pi, pi]),
    for many cases at once."""

    def poses(rows: list[tuple[float, float, float]]) -> NDArray[np.float64]:
        table = np.array(rows, dtype=float).reshape(-1, 3)
        table[:, 2] = wrap_angles(np.radians(table[:, 2]))
        return table

    return poses([c.start for c in cases]), poses([c.goal for c in cases])


_O = (0.0, 0.0, 0.0)

REFERENCE_CASES: tuple[Case, ...] = (
    Case("forward", _O, (2.0, 0.0, 0.0)),
    Case("lateral", _O, (2.0, 1.0, 0.0)),
    Case("diagonal-turn", _O, (2.0, 2.0, 90.0)),
    Case("goal-behind", _O, (-2.0, 0.0, 0.0)),
    Case("behind-facing-back", _O, (-2.0, 0.0, 180.0)),
    Case("u-turn", _O, (2.0, 0.0, 180.0)),
    Case("parallel-park", _O, (0.0, 1.0, 0.0)),
    Case("rotate-90", _O, (0.0, 0.0, 90.0)),
    Case("rotate-180", _O, (0.0, 0.0, 180.0)),
    Case("across-seam", (0.0, 0.0, 170.0), (0.0, 0.0, -170.0)),
    Case("tiny-move", _O, (0.05, 0.02, 0.0)),
    Case("long", _O, (8.0, 4.0, -90.0)),
    Case("far-from-origin", (100.0, -50.0, 30.0), (102.0, -48.5, -60.0)),
    Case("far-behind", (-250.0, 400.0, 0.0), (-253.0, 399.0, 135.0)),
)
"""The cases of ``shared/reference/pose-control.md`` (start (0, 0, 0) unless said),
with two goals far from the origin, where floating-point effects show."""


def random_cases(count: int, seed: int, *, span: float = 4.0, far: float = 1000.0) -> list[Case]:
    """``count`` seeded random start/goal pairs.

    Each pair is placed around a random centre up to ``far`` metres from the origin
    (so that goals away from the origin are covered), with start and goal drawn
    uniformly within ``span`` metres of that centre in x and y, and headings
    uniform in [-180, 180) degrees. The same seed gives the same cases.
    """
    rng = np.random.default_rng(seed)
    cases = []
    for index in range(count):
        centre = rng.uniform(-far, far, size=2) if index % 2 else np.zeros(2)
        start_xy = centre + rng.uniform(-span, span, size=2)
        goal_xy = centre + rng.uniform(-span, span, size=2)
        start_yaw, goal_yaw = rng.uniform(-180.0, 180.0, size=2)
        cases.append(
            Case(
                f"random-{seed}-{index}",
                (float(start_xy[0]), float(start_xy[1]), float(start_yaw)),
                (float(goal_xy[0]), float(goal_xy[1]), float(goal_yaw)),
            )
        )
    return cases
