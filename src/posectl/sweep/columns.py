"""A sweep's per-run metric columns, and one run put into them the way ``posectl run``
does it (the path every engine falls back to for a run it cannot take)."""

from __future__ import annotations

from dataclasses import fields

import numpy as np
from numpy.typing import NDArray

from ..bench.execute import CaseTask, case_config, run_case
from ..bench.metrics import CaseMetrics
from ..cases import Case
from ..config import Config

__all__ = ["METRIC_COLUMNS", "empty_columns", "run_single"]

_SKIPPED = ("detail",)
METRIC_COLUMNS: tuple[tuple[str, type], ...] = tuple(
    (f.name, {"bool": bool, "int": np.int64, "str": str}.get(str(f.type), np.float64))
    for f in fields(CaseMetrics)
    if f.name not in _SKIPPED
)
"""(name, dtype) of the per-run metric columns, in :class:`CaseMetrics` order."""


def empty_columns(runs: int) -> dict[str, NDArray[np.generic]]:
    """Metric columns for ``runs`` runs, to be filled."""
    out: dict[str, NDArray[np.generic]] = {}
    for name, kind in METRIC_COLUMNS:
        out[name] = np.empty(runs, dtype=object) if kind is str else np.zeros(runs, dtype=kind)
    return out


def run_single(
    columns: dict[str, NDArray[np.generic]], offset: int, case: Case, config: Config
) -> None:
    """Run ``case`` under ``config`` (its point's) as ``posectl run`` does and put its
    metrics in row ``offset`` of ``columns``."""
    metrics = run_case(CaseTask(offset, "sweep", case, case_config(config, case))).metrics
    for name, _ in METRIC_COLUMNS:
        columns[name][offset] = getattr(metrics, name)
