"""What the gain check predicts at each point of a sweep, and what the runs measured there.

The gain check is ``posectl run``'s (:func:`posectl.jobs.config_warnings`). For the
literal law (``--law lecture`` with the bearing projection) it names two regimes of
K = max(K1, K2), the K :func:`posectl.control.lecture.stability_warnings` takes
(docs/stability.md): from K = 1 the straight approach is unstable and the robot spirals
in (it still reaches, on a longer, curling path); from K = pi/2 it orbits or runs away.
The maps draw the two apart; any other warning (K3 dt >= 1, phi_norm above the wheels'
limit, another law's own check) is a third kind. The heading projection has no K band
(it converges at any gain).

:func:`measured_against_predicted` puts the runs' numbers next to the prediction: the
success rate and the p90 of path over straight line and of total rotation at the
points of each regime against the points without a warning.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping, Sequence
from typing import overload

from ..config import Config
from ..control.lecture import ORBIT_K, SPIRAL_K, LectureGains
from ..evaluate.stats import success_rate
from .sink import PointAggregate

__all__ = [
    "NO_WARNING",
    "ORBIT",
    "OTHER",
    "REGIMES",
    "SPIRAL",
    "Regimes",
    "lecture_k",
    "measured_against_predicted",
    "predicted_regime",
]

NO_WARNING, SPIRAL, ORBIT, OTHER = "", "spiral", "orbit", "other"


class Regimes(Sequence[str]):
    """The regime of every point of a plan, held only where known (the points measured):
    :data:`NO_WARNING` elsewhere, so that a plan of 10⁷ points holds the few thousand it
    measured, not a list of 10⁷.

    Parameters
    ----------
    points : int
        The plan's points.
    known : mapping of int to str
        ``{point: regime}`` where the gain check ran.
    """

    def __init__(self, points: int, known: Mapping[int, str] | None = None) -> None:
        self.points = points
        self.known = dict(known or {})

    def __len__(self) -> int:
        return self.points

    @overload
    def __getitem__(self, index: int) -> str: ...
    @overload
    def __getitem__(self, index: slice) -> Sequence[str]: ...
    def __getitem__(self, index: int | slice) -> str | Sequence[str]:
        if isinstance(index, slice):
            return [self[i] for i in range(*index.indices(self.points))]
        point = index + self.points if index < 0 else index
        if not 0 <= point < self.points:
            raise IndexError(f"point {index} of {self.points}")
        return self.known.get(point, NO_WARNING)

    def __iter__(self) -> Iterator[str]:
        return (self.known.get(point, NO_WARNING) for point in range(self.points))

    def __contains__(self, regime: object) -> bool:
        return regime in self.known.values() or (
            regime == NO_WARNING and len(self.known) < self.points
        )

    def flagged(self) -> int:
        """Points where the gain check warns."""
        return sum(regime != NO_WARNING for regime in self.known.values())


REGIMES: dict[str, str] = {
    SPIRAL: "K ≥ 1: straight approach unstable: spirals in",
    ORBIT: "K ≥ π/2: orbits or runs away",
    OTHER: "another gain check warning",
}
"""The predicted regimes as the maps label them (K = max(k1, k2))."""


def lecture_k(config: Config) -> float | None:
    """K = max(K1, K2) where the literal law's stability analysis applies (the lecture
    law with the bearing projection), else None."""
    gains = config.gains()
    return gains.bearing_k if isinstance(gains, LectureGains) else None


def predicted_regime(config: Config, warnings: Sequence[str]) -> str:
    """The regime the gain check predicts for ``config``, given its ``warnings``
    (:func:`posectl.jobs.config_warnings`): :data:`ORBIT` for K >= pi/2, :data:`SPIRAL`
    for K >= 1 (the gain check's thresholds, :data:`~posectl.control.lecture.ORBIT_K`
    and :data:`~posectl.control.lecture.SPIRAL_K`), :data:`OTHER` for any other
    warning, else :data:`NO_WARNING`."""
    k = lecture_k(config)
    if k is not None and k >= ORBIT_K:
        return ORBIT
    if k is not None and k >= SPIRAL_K:
        return SPIRAL
    return OTHER if warnings else NO_WARNING


_PREDICTS = {
    SPIRAL: "a spiral approach (K = max(k1, k2) ≥ 1)",
    ORBIT: "an orbit or runaway (K ≥ π/2)",
    OTHER: "trouble of another kind",
}


def _span(values: Sequence[float], digits: int, unit: str = "") -> str:
    finite = [v for v in values if math.isfinite(v)]
    if not finite:
        return "not defined"
    low, high = min(finite), max(finite)
    if round(low, digits) == round(high, digits):
        return f"{low:.{digits}f}{unit}"
    return f"{low:.{digits}f}–{high:.{digits}f}{unit}"


def _group(aggregates: Sequence[PointAggregate]) -> tuple[float, str, str]:
    runs = sum(a.runs for a in aggregates)
    rate = success_rate(sum(a.reached for a in aggregates), runs)
    ratio = _span([a.stats["path_ratio"][2] for a in aggregates], 2)
    rotation = _span([a.stats["total_rotation_deg"][2] for a in aggregates], 0, "°")
    return rate, ratio, rotation


def measured_against_predicted(
    aggregates: Sequence[PointAggregate], regimes: Sequence[str]
) -> list[str]:
    """Two sentences: where the gain check predicts which regime, and what the runs
    measured there (success rate; the per-point p90 of path over straight line and of
    total rotation, lowest to highest) against the points without a warning. Empty when
    no point has a finished run."""
    if not aggregates:
        return []
    groups: dict[str, list[PointAggregate]] = {}
    for a in aggregates:
        groups.setdefault(regimes[a.point], []).append(a)
    flagged = [r for r in (SPIRAL, ORBIT, OTHER) if r in groups]
    safe = groups.get(NO_WARNING, [])
    total = len(aggregates)
    if not flagged:
        rate, ratio, rotation = _group(safe)
        return [
            f"The gain check flags none of the {total} points; {100 * rate:.1f} % of the runs "
            f"reach, the p90 path over the straight line is {ratio} and the p90 total "
            f"rotation {rotation} (per point, lowest to highest)."
        ]
    measured = {r: _group(groups[r]) for r in flagged}
    shown = {
        r: (f"{100 * rate:.1f} %", ratio, rotation)
        for r, (rate, ratio, rotation) in measured.items()
    }
    several = len(flagged) > 1
    where = " and ".join(f"{_PREDICTS[r]} at {len(groups[r])}" for r in flagged)

    def each(index: int) -> str:
        """The regimes' figure ``index`` (rate, ratio, rotation), named when several."""
        return " and ".join(shown[r][index] + (f" ({r})" if several else "") for r in flagged)

    first = f"The gain check predicts {where} of {total} points; there {each(0)} of the runs reach"
    second = f"The p90 path over the straight line is {each(1)}, the p90 total rotation {each(2)}"
    if safe:
        rate, ratio, rotation = _group(safe)
        first += f", against {100 * rate:.1f} % at the {len(safe)} points without a warning"
        second = (
            f"The p90 path over the straight line is {each(1)} there against {ratio}, "
            f"the p90 total rotation {each(2)} against {rotation}"
        )
    return [first + ".", second + " (per point, lowest to highest)."]
