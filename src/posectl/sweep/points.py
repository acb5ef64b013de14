"""A sweep's points made on demand: any range of them from its indices alone.

Point ``p`` is grid point ``p // S`` crossed with random sample ``p % S`` (S samples,
1 without random axes); the grid point's index unravels into one index per grid axis
(the first varies slowest, as :func:`itertools.product`), and sample ``s`` is row
``s`` of ``default_rng(seed).random((S, R))`` (R random axes), reached without
drawing the rows before it (PCG64 advanced by ``s * R`` draws: one 64-bit draw per
double). So a plan of 10⁷ points holds none of them; a chunk makes the rows it
touches, and :func:`axis_points` is this made whole.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .axes import Axis, point_count

__all__ = ["POINT_BLOCK", "Points", "axis_points"]

POINT_BLOCK = 65_536
"""Points made at a time when all of them are walked (:meth:`Points.blocks`): 512 kB
an axis."""


class Points:
    """The points of a sweep, made on demand, shape ``(len(self), len(axes))``.

    Indexing is NumPy's for an integer (one row), a slice of step 1 and an integer
    array (rows); :meth:`rows` and :meth:`blocks` walk a range without holding more.

    Parameters
    ----------
    axes : sequence of Axis
        The axes, one column each, in order.
    samples : int
        Draws of the random axes (0 without them).
    seed : int
        Seed of the draws.
    """

    def __init__(self, axes: Sequence[Axis], samples: int = 0, seed: int = 0) -> None:
        self.axes = tuple(axes)
        self.seed = seed
        self._grid = [axis for axis in self.axes if not axis.random]
        self._random = [axis for axis in self.axes if axis.random]
        self.samples = samples if self._random else 1
        self._count = point_count(self.axes, samples)
        self._grid_columns = [i for i, axis in enumerate(self.axes) if not axis.random]
        self._random_columns = [i for i, axis in enumerate(self.axes) if axis.random]

    def __len__(self) -> int:
        return self._count

    @property
    def shape(self) -> tuple[int, int]:
        """``(points, axes)``."""
        return (self._count, len(self.axes))

    def __array__(self, dtype: Any = None, copy: Any = None) -> NDArray[Any]:
        whole: NDArray[Any] = self.rows(0, self._count)
        return whole if dtype is None else whole.astype(dtype)

    def __iter__(self) -> Iterator[Any]:
        for block in self.blocks():
            yield from iter(block)

    def __getitem__(self, index: Any) -> Any:
        if isinstance(index, int | np.integer):
            point = int(index) + (self._count if index < 0 else 0)
            if not 0 <= point < self._count:
                raise IndexError(f"point {index} of {self._count}")
            return self.rows(point, point + 1)[0]
        if isinstance(index, slice):
            start, stop, step = index.indices(self._count)
            if step != 1:
                raise IndexError("points are sliced with step 1")
            return self.rows(start, max(start, stop))
        wanted = np.asarray(index, dtype=np.int64)
        if not wanted.size:
            return np.empty((0, len(self.axes)))
        low, high = int(wanted.min()), int(wanted.max()) + 1
        return self.rows(low, high)[wanted - low]

    def blocks(self, size: int = POINT_BLOCK) -> Iterator[NDArray[np.float64]]:
        """Every point, ``size`` rows at a time."""
        for start in range(0, self._count, size):
            yield self.rows(start, min(start + size, self._count))

    def rows(self, start: int, stop: int) -> NDArray[np.float64]:
        """Points ``start`` to ``stop - 1``, shape ``(stop - start, len(axes))``."""
        index = np.arange(start, stop, dtype=np.int64)
        out = np.empty((len(index), len(self.axes)))
        if self._grid:  # each value worked out from its index: no axis is made whole
            shape = tuple(axis.count for axis in self._grid)
            crossed = np.unravel_index(index // self.samples, shape)
            for column, axis, at in zip(self._grid_columns, self._grid, crossed, strict=True):
                out[:, column] = axis.grid_at(at)
        if self._random:
            uniform = self._uniform(index % self.samples)
            for k, (column, axis) in enumerate(
                zip(self._random_columns, self._random, strict=True)
            ):
                out[:, column] = axis.draw(uniform[:, k])
        return out

    def _uniform(self, samples: NDArray[np.int64]) -> NDArray[np.float64]:
        """Rows ``samples`` (consecutive modulo S) of ``default_rng(seed).random((S, R))``."""
        if len(samples) >= self.samples:  # every sample: draw them all (no more than asked)
            return self._draws(0, self.samples)[samples]
        first = int(samples[0]) if len(samples) else 0
        head = min(self.samples, first + len(samples))
        parts = [self._draws(first, head), self._draws(0, len(samples) - (head - first))]
        return np.concatenate(parts)

    def _draws(self, first: int, stop: int) -> NDArray[np.float64]:
        bits = np.random.PCG64(self.seed)  # default_rng(seed)'s, advanced to row `first`
        bits.advance(first * len(self._random))
        return np.random.Generator(bits).random((max(0, stop - first), len(self._random)))


def axis_points(axes: Sequence[Axis], samples: int = 0, seed: int = 0) -> NDArray[np.float64]:
    """The points of a sweep, shape (P, len(axes)), one column per axis in order.

    Grid axes are crossed (the first varies slowest); each grid point is crossed with
    ``samples`` draws of the random axes (seeded by ``seed``, the same draws for
    every grid point). All of them at once: :class:`Points` makes any range of them on
    demand.
    """
    return np.asarray(Points(axes, samples, seed))
