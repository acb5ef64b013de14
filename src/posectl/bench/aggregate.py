"""Aggregates per setting: success rate, and the median and 90th percentile of each
metric over the runs where it is defined.

Time to goal and the two time ratios are defined for reached runs only (NaN
otherwise); every other metric for every run. Percentiles interpolate linearly
between the sorted values (NumPy's default), so they are deterministic.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from ..evaluate.metrics import METRICS, CaseResult
from ..evaluate.stats import finite_median, finite_percentiles, success_rate
from ..evaluate.suites import Suite
from .settings import BenchSetting

__all__ = ["BenchRecord", "SettingAggregate", "Stat", "aggregate", "aggregate_bench"]


class BenchRecord(Protocol):
    """What the bench's readers (aggregates, report, figures) take from a bench: a
    :class:`~posectl.bench.job.BenchResult`. A protocol, so that the result can
    hand itself to them (its notebook display) without their importing it."""

    @property
    def suite(self) -> Suite: ...
    @property
    def settings(self) -> tuple[BenchSetting, ...]: ...
    @property
    def results(self) -> tuple[CaseResult, ...]: ...
    @property
    def jobs(self) -> int: ...
    @property
    def wall_time_s(self) -> float: ...
    @property
    def external(self) -> tuple[str, ...]: ...

    def of(self, label: str) -> list[CaseResult]:
        """The results of the setting labelled ``label``, in case order."""
        ...


@dataclass(frozen=True, slots=True)
class Stat:
    """Median and 90th percentile of one metric.

    Attributes
    ----------
    median, p90 : float
        In the metric's stored unit; NaN when no run defines it.
    count : int
        Runs that define it.
    """

    median: float
    p90: float
    count: int


@dataclass(frozen=True)
class SettingAggregate:
    """The aggregates of one setting.

    Attributes
    ----------
    label : str
        The setting's label.
    cases : int
        Cases run.
    reached : int
        Cases whose run reached the goal.
    reasons : dict of str to int
        End reasons and how often each occurred.
    stats : dict of str to Stat
        Per metric of :data:`posectl.evaluate.metrics.METRICS`.
    not_reached : tuple of (str, str)
        (case name, reason) of every run that did not reach its goal.
    """

    label: str
    cases: int
    reached: int
    reasons: dict[str, int]
    stats: dict[str, Stat]
    not_reached: tuple[tuple[str, str], ...]

    @property
    def success_rate(self) -> float:
        """Share of the cases reached, 0 to 1 (NaN for no cases)."""
        return success_rate(self.reached, self.cases)


def _stat(values: Sequence[float]) -> Stat:
    row = np.array([values], dtype=float)
    count = int(np.count_nonzero(np.isfinite(row)))
    if not count:
        return Stat(math.nan, math.nan, 0)
    return Stat(finite_median(values), float(finite_percentiles(row, (90.0,))[0, 0]), count)


def aggregate(label: str, results: Sequence[CaseResult]) -> SettingAggregate:
    """The aggregates of the results of one setting."""
    stats = {
        metric.name: _stat([float(getattr(r.metrics, metric.name)) for r in results])
        for metric in METRICS
    }
    return SettingAggregate(
        label=label,
        cases=len(results),
        reached=sum(1 for r in results if r.metrics.reached),
        reasons=dict(Counter(r.metrics.reason for r in results)),
        stats=stats,
        not_reached=tuple(
            (r.case.name, r.metrics.reason) for r in results if not r.metrics.reached
        ),
    )


def aggregate_bench(bench: BenchRecord) -> list[SettingAggregate]:
    """The aggregates of every setting of ``bench``, in the settings' order."""
    return [aggregate(setting.label, bench.of(setting.label)) for setting in bench.settings]
