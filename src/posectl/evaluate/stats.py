"""The statistics of a group of runs, for the bench's settings and the sweep's points.

A metric's statistics are taken over the runs that define it: its finite values (NaN
and infinities are left out; a group with none gives NaN). Percentiles are NumPy's
linear method, step by step on every row at once (:func:`finite_percentiles`: the same
numbers as ``np.percentile`` row by row). The median is NumPy's (:func:`finite_median`:
the mean of the two middle values of an even count), which the bench reports; the
sweep's middle statistic is the 50th percentile, which can differ from it in the last
bit.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import numpy as np
from numpy.typing import NDArray

__all__ = ["finite_median", "finite_percentiles", "success_rate"]


def success_rate(reached: int, runs: int) -> float:
    """Share of ``runs`` that reached, 0 to 1 (NaN without runs)."""
    return reached / runs if runs else math.nan


def finite_median(values: Iterable[float]) -> float:
    """NumPy's median of the finite ``values`` (NaN when none is)."""
    finite = [v for v in values if math.isfinite(v)]
    return float(np.median(finite)) if finite else math.nan


def finite_percentiles(
    values: NDArray[np.float64], percentiles: Sequence[float]
) -> NDArray[np.float64]:
    """The ``percentiles`` (0 to 100) of each row of ``values`` over its finite entries,
    shape ``(rows, len(percentiles))`` (NaN for a row with none): NumPy's ``percentile``
    (its linear method, step by step, so the numbers are the same) on every row at once."""
    if not values.shape[1]:
        return np.full((len(values), len(percentiles)), np.nan)
    ordered = np.sort(np.where(np.isfinite(values), values, np.nan), axis=1)  # NaN last
    count = np.count_nonzero(np.isfinite(ordered), axis=1)[:, None]
    quantiles = np.true_divide(np.asarray(percentiles, dtype=float), 100)[None, :]
    virtual = (count - 1) * quantiles
    below = np.floor(virtual)
    gamma = virtual - below
    low = np.clip(below, 0, None).astype(np.int64)
    high = np.clip(below + 1, 0, np.maximum(count - 1, 0)).astype(np.int64)
    a = np.take_along_axis(ordered, low, axis=1)
    b = np.take_along_axis(ordered, high, axis=1)
    diff = b - a  # numpy's _lerp: from the nearer end
    out = np.where(gamma >= 0.5, b - diff * (1 - gamma), a + diff * gamma)
    out[count[:, 0] == 0] = np.nan
    return out  # type: ignore[no-any-return]
