"""A long run's trace streamed to disk in chunks, so that its memory stays flat.

While the run goes, every :data:`CHUNK` rows of the trace are appended to
``trace.csv``'s temporary name in the results folder (:mod:`posectl.record.outdir`)
and dropped from memory; the file is renamed to ``trace.csv`` when the run ends, so a
run stopped at any moment (SIGTERM, Ctrl-C) has only its last chunk left to write.

What stays in memory is bounded: a thinned copy of the rows for the views (every
``stride``-th row, the stride doubling whenever :data:`KEEP` rows are kept; the last
chunk in full, where the approach to the goal is) and the exact totals the summary
needs (path length, largest wheel speed sent), summed over every row.

A chunk that cannot be written (a full disk) ends the spooling, not the run: the
temporary file is removed, the cause kept (:attr:`TraceSpool.error`) and the run's
``trace.csv`` reported missing.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import IO, Any

import numpy as np
from numpy.typing import NDArray

from . import outdir
from .metric_row import largest_wheel_speed_rad_s, path_length_m
from .outdir import os_cause, temp_path

__all__ = ["CHUNK", "KEEP", "TraceSpool"]

CHUNK = 4096
"""Rows per chunk written to disk."""

KEEP = 16384
"""The most thinned rows kept in memory for the views (before the last chunk)."""

Column = NDArray[Any]


class TraceSpool:
    """Rows of one trace streamed to ``path`` (its final name), chunk by chunk.

    Parameters
    ----------
    path : Path
        Where the trace file goes (``RUN/trace.csv``); written to a temporary name
        beside it until :meth:`finish`.
    layout : sequence of (str, str)
        The CSV header and the trace column of each CSV column, in order.
    modes : sequence of str
        The names of the ``mode`` column's values.
    truth : tuple of str
        The columns of the ground-truth x and y (for the path length).
    speeds : tuple of str
        The columns of the wheel speeds sent (for the largest one).
    """

    def __init__(
        self,
        path: Path,
        layout: Sequence[tuple[str, str]],
        modes: Sequence[str],
        *,
        truth: tuple[str, str] = ("x", "y"),
        speeds: tuple[str, str] = ("phi_r_n", "phi_l_n"),
    ) -> None:
        self.path = path
        self.temp = temp_path(path)
        self.layout = tuple(layout)
        self.modes = tuple(modes)
        self.truth, self.speeds = truth, speeds
        self.error = ""
        self.rows = 0
        self.path_length_m = 0.0
        self.max_wheel_speed_rad_s = 0.0
        self.stride = 1
        self._kept: list[dict[str, Column]] = []
        self._kept_rows = 0
        self._last_xy: tuple[float, float] | None = None
        self._last: dict[str, Column] = {}
        self._stream: IO[str] | None = None
        self._writer: Any = None
        try:
            self._stream = self.temp.open("w", newline="")
            self._writer = csv.writer(self._stream)
            self._writer.writerow([header for header, _ in self.layout])
        except OSError as exc:
            self._fail(exc)

    # -- while the run goes ----------------------------------------------------

    def take(self, chunk: Mapping[str, Column]) -> None:
        """Append the rows of ``chunk`` (1-D columns of one length, by trace column;
        ``mode`` as indices into :attr:`modes`)."""
        count = len(next(iter(chunk.values()))) if chunk else 0
        if count == 0:
            return
        self._totals(chunk)
        self._write(chunk, count)
        self._keep(chunk)
        self.rows += count

    def _totals(self, chunk: Mapping[str, Column]) -> None:
        x, y = (np.asarray(chunk[name], dtype=float) for name in self.truth)
        if self._last_xy is not None:
            x, y = np.concatenate([[self._last_xy[0]], x]), np.concatenate([[self._last_xy[1]], y])
        self.path_length_m += path_length_m(x, y)
        self._last_xy = (float(x[-1]), float(y[-1]))
        largest = largest_wheel_speed_rad_s(*(chunk[name] for name in self.speeds))
        self.max_wheel_speed_rad_s = max(self.max_wheel_speed_rad_s, largest)

    def _write(self, chunk: Mapping[str, Column], count: int) -> None:
        if self._writer is None:
            return
        columns: list[list[Any]] = []
        for _, name in self.layout:
            values = chunk.get(name)
            if values is None:
                columns.append([math.nan] * count)
            elif name == "mode":
                columns.append([self.modes[int(i)] for i in values])
            else:
                columns.append(np.asarray(values, dtype=float).tolist())
        try:
            self._writer.writerows(
                [repr(v) if isinstance(v, float) else v for v in row]
                for row in zip(*columns, strict=True)
            )
        except OSError as exc:
            self._fail(exc)

    def _keep(self, chunk: Mapping[str, Column]) -> None:
        """Thin the previous last chunk into the kept rows; keep this one in full."""
        if self._last:
            part = {name: values[:: self.stride].copy() for name, values in self._last.items()}
            self._kept.append(part)
            self._kept_rows += len(next(iter(part.values())))
            while self._kept_rows > KEEP:
                self.stride *= 2
                self._kept = [{k: v[::2] for k, v in kept.items()} for kept in self._kept]
                self._kept_rows = sum(len(next(iter(kept.values()))) for kept in self._kept)
        self._last = {name: np.array(values, copy=True) for name, values in chunk.items()}

    def _fail(self, exc: BaseException) -> None:
        if not self.error:
            self.error = os_cause(exc)
        self._close()
        self.temp.unlink(missing_ok=True)

    def _close(self) -> None:
        stream, self._stream, self._writer = self._stream, None, None
        if stream is not None:
            try:
                stream.close()
            except OSError as exc:
                self.error = self.error or os_cause(exc)

    # -- at the end --------------------------------------------------------------

    def finish(self) -> bool:
        """Put the complete file in place (True), or leave none (False, :attr:`error`
        says why)."""
        if self._writer is None:
            return False
        try:
            assert self._stream is not None
            self._stream.flush()
            self._close()
            if self.error:
                raise OSError(self.error)
            outdir.commit(self.temp, self.path)  # (looked up here: tests replace it)
        except OSError as exc:
            self._fail(exc)
            return False
        return True

    def discard(self) -> None:
        """Remove the temporary file (the run's folder is being given up)."""
        self._close()
        self.temp.unlink(missing_ok=True)

    def kept(self) -> dict[str, Column]:
        """The thinned rows and the last chunk in full, by column (for the views)."""
        parts = [*self._kept, self._last] if self._last else list(self._kept)
        if not parts:
            return {}
        return {name: np.concatenate([part[name] for part in parts]) for name in parts[-1]}
