"""The runs files written a column at a time: ``runs.csv`` and ``runs.parquet``.

A batch of runs arrives as columns (one NumPy array each); :class:`RunsWriter` hands
them whole to pyarrow's CSV and Parquet writers (``pyarrow.csv.CSVWriter``,
``pyarrow.parquet.ParquetWriter``), or, where pyarrow is not installed (it is the
``parquet`` extra), formats each column with NumPy and writes the CSV alone. Either
way the cells are the same values: floats to the shortest text that reads back
exactly (pyarrow writes ``1`` where NumPy writes ``1.0``), an empty cell where a float
is not finite, ``true`` / ``false``, strings in double quotes; the header is the
csv module's. In ``runs.parquet`` a float that is not finite stays NaN.

:func:`signals_held` keeps Ctrl-C and SIGTERM off while a batch goes into the files,
so that an interrupt lands between batches and both files hold the same runs.
"""

from __future__ import annotations

import csv
import importlib.util
import io
import signal
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

import numpy as np
from numpy.typing import NDArray

from ..record.outdir import os_cause

__all__ = ["RunsWriter", "csv_header", "signals_held"]

Columns = dict[str, NDArray[np.generic]]

_STOPS = {signal.SIGINT, signal.SIGTERM}


@contextmanager
def signals_held(*, drop: bool = False) -> Iterator[None]:
    """Hold SIGINT and SIGTERM back while inside (in the main thread; elsewhere nothing
    changes): one that comes meanwhile acts when the block ends, or is dropped with
    ``drop`` (the results are being written: a second Ctrl-C must not cut them).

    The handlers are swapped, not the signal mask: pyarrow writes from threads of its
    own, which a mask on this thread does not cover, while Python runs every handler
    here."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    came: list[int] = []
    before = {stop: signal.signal(stop, lambda number, _: came.append(number)) for stop in _STOPS}
    try:
        yield
    finally:
        for stop, handler in before.items():  # None: set outside Python, the default
            signal.signal(stop, signal.SIG_DFL if handler is None else handler)
        if came and not drop:
            signal.raise_signal(came[0])  # acts now, by the handler it would have met


def csv_header(names: list[str]) -> str:
    """The header line of a CSV file of these columns (the csv module's quoting)."""
    text = io.StringIO()
    csv.writer(text, lineterminator="\n").writerow(names)
    return text.getvalue()


def _arrow_available() -> bool:
    return importlib.util.find_spec("pyarrow") is not None


class RunsWriter:
    """``runs.csv`` (and ``runs.parquet``) streamed a batch of columns at a time.

    Parameters
    ----------
    csv_path : Path
        Where the CSV goes (a temporary name: the caller renames it).
    parquet_path : Path or None
        Where the Parquet file goes (needs pyarrow), or None for none.
    header : list of str
        The columns, in order; every batch has them all.
    broken : dict of str to str
        Filled with ``file name: cause`` for a file whose writing failed (a full
        disk); that file is written no further, the other goes on.
    arrow : bool or None
        Write with pyarrow (None: where it is installed); False: NumPy, CSV alone.
    """

    def __init__(
        self,
        csv_path: Path,
        parquet_path: Path | None,
        header: list[str],
        broken: dict[str, str],
        *,
        arrow: bool | None = None,
    ) -> None:
        self.header = header
        self.broken = broken
        self.arrow = _arrow_available() if arrow is None else arrow
        self._parquet_path = parquet_path if self.arrow else None
        self._parquet: Any = None
        self._csv: Any = None
        self._file: IO[bytes] | None = None
        self._guard("runs.csv", self._open, csv_path)

    @property
    def parquet(self) -> bool:
        """``runs.parquet`` is written too."""
        return self._parquet_path is not None

    @property
    def parquet_began(self) -> bool:
        """A Parquet file was begun (or failed): there is one to keep, or to count missing."""
        return self._parquet is not None or "runs.parquet" in self.broken

    def write(self, table: Columns) -> None:
        """Append one batch: ``{column: array}``, the columns of :attr:`header`."""
        if not len(next(iter(table.values()), ())):
            return  # no rows (and no types to give the columns)
        if self.arrow:
            self._guard("runs.csv", self._arrow_csv, table)
            if self._parquet_path is not None:
                self._guard("runs.parquet", self._arrow_parquet, table)
        else:
            self._guard("runs.csv", self._numpy_csv, table)

    def flush(self) -> None:
        """What was written is on disk (the CSV; the Parquet file is whole at close)."""
        if self._file is not None:
            self._guard("runs.csv", self._file.flush)

    def close(self) -> None:
        """Finish both files."""
        if self._csv is not None:
            self._guard("runs.csv", self._csv.close)
        if self._file is not None:
            self._guard("runs.csv", self._file.close)
        if self._parquet is not None:
            self._guard("runs.parquet", self._parquet.close)

    def _guard(self, name: str, write: Callable[..., object], *args: Any) -> None:
        if name in self.broken:
            return
        try:
            write(*args)
        except Exception as exc:
            self.broken[name] = os_cause(exc)

    def _open(self, path: Path) -> None:
        self._file = path.open("wb")
        self._file.write(csv_header(self.header).encode())

    def _arrow_csv(self, table: Columns) -> None:
        import pyarrow as pa
        import pyarrow.csv as pa_csv

        def column(values: NDArray[np.generic]) -> Any:
            if values.dtype.kind == "f":
                return pa.array(values, mask=~np.isfinite(values))  # an empty cell
            return pa.array(values.tolist() if values.dtype == object else values)

        batch = pa.table({name: column(values) for name, values in table.items()})
        if self._csv is None:
            options = pa_csv.WriteOptions(include_header=False)
            self._csv = pa_csv.CSVWriter(self._file, batch.schema, write_options=options)
        self._csv.write_table(batch)

    def _arrow_parquet(self, table: Columns) -> None:
        import pyarrow as pa
        import pyarrow.parquet as pq

        batch = pa.table(
            {
                name: pa.array(values.tolist() if values.dtype == object else values)
                for name, values in table.items()
            }
        )
        if self._parquet is None:
            self._parquet = pq.ParquetWriter(self._parquet_path, batch.schema)
        self._parquet.write_table(batch)

    def _numpy_csv(self, table: Columns) -> None:
        cells = [_numpy_cells(values) for values in table.values()]
        if not cells or not len(cells[0]):
            return
        assert self._file is not None
        lines = "\n".join(map(",".join, zip(*cells, strict=True)))
        self._file.write((lines + "\n").encode())


def _numpy_cells(values: NDArray[np.generic]) -> list[str]:
    """One column as CSV cells, the whole column at once (as pyarrow writes it)."""
    if values.dtype == np.bool_:
        return np.where(values, "true", "false").tolist()  # type: ignore[no-any-return]
    if values.dtype.kind == "f":
        text = values.astype(str)  # the shortest text that reads back exactly
        text[~np.isfinite(values)] = ""
        return text.tolist()  # type: ignore[no-any-return]
    if values.dtype == object or values.dtype.kind == "U":
        names, at = np.unique(values.astype(str), return_inverse=True)
        quoted = np.array(['"' + name.replace('"', '""') + '"' for name in names.tolist()])
        return quoted[at].tolist()  # type: ignore[no-any-return]
    return values.astype(str).tolist()  # type: ignore[no-any-return]
