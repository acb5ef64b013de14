"""A sweep's per-run metric columns, and one run put into them the way ``posectl run``
does it (the path every engine falls back to for a run it cannot take).

Every engine computes :data:`METRIC_COLUMNS`; the :data:`DERIVED_COLUMNS` follow from
them and the cases (:func:`add_derived`, called once per chunk whatever the engine), so
an engine need not know them: ``path_ratio`` is ``path_length_m`` over the case's
straight line (:func:`posectl.evaluate.metrics.path_ratio`, the bench's definition)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import fields

import numpy as np
from numpy.typing import NDArray

from ..cases import Case, case_poses
from ..config import Config
from ..evaluate.batch import distinct
from ..evaluate.metrics import CaseMetrics, path_ratio
from ..evaluate.runs import CaseTask, case_config, run_case

__all__ = [
    "CONTROLLER_ERRORS",
    "DERIVED_COLUMNS",
    "METRIC_COLUMNS",
    "ONE_BY_ONE",
    "RUN_COLUMNS",
    "add_derived",
    "empty_columns",
    "run_single",
]

_SKIPPED = ("detail",)
DERIVED_COLUMNS = ("path_ratio",)
"""The columns :func:`add_derived` computes from the others and the cases."""

RUN_COLUMNS: tuple[tuple[str, type], ...] = tuple(
    (f.name, {"bool": bool, "int": np.int64, "str": str}.get(str(f.type), np.float64))
    for f in fields(CaseMetrics)
    if f.name not in _SKIPPED
)
"""(name, dtype) of every per-run metric column, in :class:`CaseMetrics` order."""

METRIC_COLUMNS: tuple[tuple[str, type], ...] = tuple(
    (name, kind) for name, kind in RUN_COLUMNS if name not in DERIVED_COLUMNS
)
"""(name, dtype) of the columns an engine computes: :data:`RUN_COLUMNS` but the derived."""


ONE_BY_ONE = "_one_by_one"
"""A column beside :data:`RUN_COLUMNS`: True for the runs that went through
:func:`run_single` (counted per chunk, then dropped: it is not written)."""


CONTROLLER_ERRORS = "_controller_errors"
"""A column beside :data:`RUN_COLUMNS`: the :class:`~posectl.control.guard.ControllerError`
of each run whose controller broke, else None (collected per chunk for the report,
then dropped)."""


def empty_columns(runs: int) -> dict[str, NDArray[np.generic]]:
    """Every column of :data:`RUN_COLUMNS` for ``runs`` runs, to be filled (and
    :data:`ONE_BY_ONE`, all False; :data:`CONTROLLER_ERRORS`, all None)."""
    out: dict[str, NDArray[np.generic]] = {
        ONE_BY_ONE: np.zeros(runs, dtype=bool),
        CONTROLLER_ERRORS: np.full(runs, None, dtype=object),
    }
    for name, kind in RUN_COLUMNS:
        out[name] = np.empty(runs, dtype=object) if kind is str else np.zeros(runs, dtype=kind)
    return out


def add_derived(columns: dict[str, NDArray[np.generic]], cases: Sequence[Case]) -> None:
    """Fill the :data:`DERIVED_COLUMNS` of ``columns`` (one row per run, run ``i`` of
    case ``cases[i]``) from its other columns."""
    kinds, which = distinct(cases)  # a chunk's runs repeat the suite's cases
    starts, goals = (poses[which, :2] for poses in case_poses(kinds))
    length = np.asarray(columns["path_length_m"], dtype=float)
    columns["path_ratio"] = path_ratio(length, starts, goals)


def run_single(
    columns: dict[str, NDArray[np.generic]], offset: int, case: Case, config: Config
) -> None:
    """Run ``case`` under ``config`` (its point's) as ``posectl run`` does and put its
    metrics in row ``offset`` of ``columns``."""
    result = run_case(CaseTask(offset, "sweep", case, case_config(config, case)))
    for name, _ in METRIC_COLUMNS:
        columns[name][offset] = getattr(result.metrics, name)
    columns[ONE_BY_ONE][offset] = True
    columns[CONTROLLER_ERRORS][offset] = result.error  # type: ignore[assignment]
