"""The trace: one row per control step, kept in columns of numpy arrays and written as CSV.

Columns are preallocated and grown by doubling, so recording a step costs no Python
object per value. A run interrupted at any moment leaves a consistent trace behind:
a row becomes visible only once it is complete.

Every trace has the :data:`CORE_COLUMNS`; the controller's own columns
(``Controller.columns``) and the backend's (``Backend.extras``) follow. ``mode`` is
kept as a small int and named by the controller's ``modes``.

The CSV file's columns are the trace's, unless a layout says otherwise: the
controller gives its layout (``Controller.csv_layout``); the lecture controller's
``trace.csv`` keeps the layout it always had, :data:`CLASSIC_CSV`, which reading a file
recognizes and maps back (every ``trace.csv`` posectl has written is in it or in a
trace's own columns).
"""

from __future__ import annotations

import csv
import itertools
from collections.abc import Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from ..geometry import wrap_angles
from ..robot import DiffDriveRobot
from .metric_row import largest_wheel_speed_rad_s, path_length_m
from .spool import CHUNK as SPOOL_CHUNK
from .spool import TraceSpool

__all__ = [
    "CLASSIC_CSV",
    "CLASSIC_MODES",
    "CORE_COLUMNS",
    "BatchTrace",
    "Trace",
    "path_deviation",
    "polyline_distances",
]

Array = NDArray[np.float64]

CORE_COLUMNS = (
    "t",  # simulated time, s
    "x", "y", "yaw",  # localized pose the controller saw: m, m, rad
    "e_x", "e_y", "e_yaw",  # goal minus pose: m, m, rad (wrapped)
    "v", "omega",  # body velocity of the wheel speeds sent: m/s, rad/s
    "phi_r_n", "phi_l_n",  # wheel speeds sent to the motors, rad/s
    "mode",  # the controller's regime (an index into its modes)
)  # fmt: skip
"""The columns every trace has, in order."""

CLASSIC_MODES = ("translate", "rotate", "reached", "stop")
"""The mode names of a :data:`CLASSIC_CSV` file (the lecture controller's regimes,
``posectl.control.lecture.LECTURE_MODES``)."""

CLASSIC_CSV: tuple[tuple[str, str], ...] = (
    ("t", "t"), ("x", "x"), ("y", "y"), ("yaw", "yaw"),
    ("e_x", "e_x"), ("e_y", "e_y"), ("e_yaw", "e_yaw"), ("theta", "theta"),
    ("xc_dot", "xc_dot"), ("yc_dot", "yc_dot"), ("yawc_dot", "yawc_dot"),
    ("v", "v_gen"), ("omega", "omega_gen"),  # the generator's v, omega (before normalization)
    ("phi_r", "phi_r"), ("phi_l", "phi_l"), ("phi_r_n", "phi_r_n"), ("phi_l_n", "phi_l_n"),
    ("mode", "mode"),
)  # fmt: skip
"""The classic ``trace.csv`` layout, (CSV header, trace column) in order, as posectl has
always written it for the lecture controller (``LectureController.csv_layout``); the
backend's columns follow. Its ``v``/``omega`` are the velocity generator's (the
trace's ``v_gen``/``omega_gen``), not the sent ones: those are the forward kinematics
of ``phi_r_n``/``phi_l_n`` (:meth:`Trace.sent_velocity`)."""


class Trace:
    """Per-step records of one robot's run, in columns.

    Parameters
    ----------
    extra_columns : sequence of str
        Names of the columns after the core ones (controller's, then backend's).
    modes : tuple of str
        Names of the ``mode`` values.
    csv_layout : tuple of (str, str) or None
        How :meth:`write_csv` lays the file out: (header, column) pairs, then every
        column not named in them; None for the columns as they are.
    """

    def __init__(
        self,
        extra_columns: Sequence[str] = (),
        *,
        modes: Sequence[str] = CLASSIC_MODES,
        csv_layout: Sequence[tuple[str, str]] | None = None,
    ) -> None:
        self.columns: tuple[str, ...] = CORE_COLUMNS + tuple(
            name for name in extra_columns if name not in CORE_COLUMNS
        )
        self.mode_names = tuple(modes)
        self.csv_layout = tuple(csv_layout) if csv_layout is not None else None
        self._data: dict[str, NDArray[np.float64 | np.int8]] = {
            name: np.zeros(16, dtype=np.int8 if name == "mode" else float) for name in self.columns
        }
        self._length = 0
        self.streamed: tuple[Path, str] | None = None
        """(file, error) when the rows went to ``file`` while the run went (a streamed
        trace, :mod:`posectl.record.spool`): this trace then holds a thinned copy, and
        ``error`` says why the file could not be written ("" when it was)."""
        self._totals: tuple[float, float] | None = None

    def written_to(self, path: Path) -> bool:
        """True when every row is already in the file ``path`` (a streamed trace)."""
        return self.streamed is not None and self.streamed == (path, "")

    @classmethod
    def from_columns(
        cls,
        data: Mapping[str, NDArray[np.float64] | NDArray[np.int8]],
        *,
        modes: Sequence[str] = CLASSIC_MODES,
        csv_layout: Sequence[tuple[str, str]] | None = None,
    ) -> Trace:
        """A trace holding the given columns (1-D arrays of one length; the core ones
        among them)."""
        trace = cls(tuple(data), modes=modes, csv_layout=csv_layout)
        lengths = {len(values) for values in data.values()}
        if len(lengths) > 1:
            raise ValueError(f"columns of different lengths {sorted(lengths)}")
        trace._data = {
            name: np.ascontiguousarray(data[name], dtype=np.int8 if name == "mode" else float)
            for name in trace.columns
        }
        trace._length = lengths.pop() if lengths else 0
        return trace

    def append(self, values: Mapping[str, float | int]) -> None:
        """Append one row (every column by name; ``mode`` an index into the modes)."""
        if self._length == len(self._data["t"]):
            for name, column in self._data.items():
                # full: the column, then as many zeros again (its dtype kept)
                self._data[name] = np.concatenate((column, np.zeros_like(column)))
        for name in self.columns:
            self._data[name][self._length] = values[name]
        self._length += 1

    def __len__(self) -> int:
        return self._length

    def __getitem__(self, name: str) -> NDArray[np.float64]:
        """One column as an array of floats (``mode`` as its index into the modes)."""
        if name not in self._data:
            raise KeyError(f"no trace column {name!r}")
        return np.asarray(self._data[name][: self._length], dtype=float)

    def modes(self) -> list[str]:
        """The ``mode`` column by name."""
        names = self.mode_names
        return [names[index] for index in self._data["mode"][: self._length].tolist()]

    def has(self, name: str) -> bool:
        """True when the trace has column ``name``."""
        return name in self._data

    def _layout(self) -> list[tuple[str, str]]:
        if self.csv_layout is None:
            return [(name, name) for name in self.columns]
        named = {column for _, column in self.csv_layout}
        layout = [(header, column) for header, column in self.csv_layout if column in self._data]
        return layout + [
            (name, name) for name in self.columns if name not in named and name not in CORE_COLUMNS
        ]

    def header(self) -> list[str]:
        """The CSV header :meth:`write_csv` writes."""
        return [header for header, _ in self._layout()]

    def _rows(self, names: Sequence[str]) -> Iterable[tuple[float | str, ...]]:
        columns: list[list[float] | list[str]] = []
        for name in names:
            columns.append(self.modes() if name == "mode" else self[name].tolist())
        return zip(*columns, strict=True)

    def rows(self) -> Iterable[tuple[float | str, ...]]:
        """The rows, in the order of :attr:`columns` (``mode`` by name)."""
        return self._rows(self.columns)

    def write_csv(self, path: Path) -> None:
        """Write the trace as CSV with a header (floats written exactly, repr), laid out
        as :attr:`csv_layout` says."""
        layout = self._layout()
        with path.open("w", newline="") as stream:
            writer = csv.writer(stream)
            writer.writerow([header for header, _ in layout])
            for row in self._rows([name for _, name in layout]):
                writer.writerow([repr(v) if isinstance(v, float) else v for v in row])

    @classmethod
    def read_csv(cls, path: Path, *, modes: Sequence[str] = CLASSIC_MODES) -> Trace:
        """Read a trace written by :meth:`write_csv`: the classic layout (every lecture
        ``trace.csv`` posectl has written) or a trace's own columns. A classic file
        holds no sent ``v``/``omega``: those columns read as NaN (use
        :meth:`sent_velocity`)."""
        with path.open(newline="") as stream:
            reader = csv.reader(stream)
            header = next(reader)
            return _CsvColumns(header, modes).trace(list(reader))

    @classmethod
    def read_csv_chunks(
        cls, path: Path, *, rows: int = SPOOL_CHUNK, modes: Sequence[str] = CLASSIC_MODES
    ) -> Iterator[Trace]:
        """The trace in ``path`` (as :meth:`read_csv` reads it) as consecutive traces of
        at most ``rows`` rows each, read while they are used: a long trace costs the
        memory of one chunk."""
        with path.open(newline="") as stream:
            reader = csv.reader(stream)
            columns = _CsvColumns(next(reader), modes)
            while chunk := list(itertools.islice(reader, rows)):
                yield columns.trace(chunk)

    def true_pose(self) -> tuple[Array, Array, Array]:
        """Ground-truth x (m), y (m) and yaw (rad) columns: ``x_true``/``y_true``/
        ``yaw_true`` where the backend records them (localization differs from the truth),
        else the localized ``x``/``y``/``yaw``. What the robot really did."""
        if self.has("x_true"):
            return self["x_true"], self["y_true"], self["yaw_true"]
        return self["x"], self["y"], self["yaw"]

    def path_length(self) -> float:
        """Length of the travelled (ground-truth) path, metres: the sum of the segments
        between rows (of every row, for a streamed trace)."""
        if self._totals is not None:
            return self._totals[0]
        x, y, _ = self.true_pose()
        return path_length_m(x, y)

    def sent_velocity(self, robot: DiffDriveRobot) -> tuple[Array, Array]:
        """Forward speed v (m/s) and yaw rate omega (rad/s) as sent to the motors: the
        forward kinematics of the normalized wheel speeds ``phi_r_n``/``phi_l_n``."""
        v, omega = robot.forward(self["phi_r_n"], self["phi_l_n"])
        return v, omega

    def max_wheel_speed(self) -> float:
        """Largest wheel speed sent to the motors, rad/s."""
        if self._totals is not None:
            return self._totals[1]
        if not len(self):
            return 0.0
        return largest_wheel_speed_rad_s(self["phi_r_n"], self["phi_l_n"])


class _CsvColumns:
    """How a ``trace.csv`` header maps to trace columns; builds traces from its rows
    (the mode names seen so far kept, so that chunks of one file agree)."""

    def __init__(self, header: list[str], modes: Sequence[str]) -> None:
        classic = [h for h, _ in CLASSIC_CSV]
        self.layout: Sequence[tuple[str, str]] | None
        if header[: len(classic)] == classic:
            self.layout = CLASSIC_CSV
            self.names = [column for _, column in CLASSIC_CSV] + header[len(classic) :]
        elif all(name in header for name in CORE_COLUMNS):
            self.layout, self.names = None, header
        else:
            # The caller names the file: this says only what is wrong in it.
            raise ValueError(f"unexpected header; expected {', '.join(CORE_COLUMNS[:4])}, …")
        self.mode_index = header.index("mode")
        self.mode_names = list(modes)

    def trace(self, rows: list[list[str]]) -> Trace:
        """The trace of ``rows`` (lists of the file's texts)."""
        data: dict[str, NDArray[np.float64] | NDArray[np.int8]] = {}
        mode_names = self.mode_names
        for index, name in enumerate(self.names):
            if index == self.mode_index:
                for row in rows:
                    if row[index] not in mode_names:
                        mode_names.append(row[index])
                data[name] = np.array([mode_names.index(row[index]) for row in rows], np.int8)
            else:
                data[name] = np.array([float(row[index]) for row in rows], dtype=float)
        for name in CORE_COLUMNS:
            data.setdefault(name, np.full(len(rows), np.nan))
        return Trace.from_columns(data, modes=list(mode_names), csv_layout=self.layout)


class StepCommand(Protocol):
    """What :class:`BatchTrace` reads from a controller's command (``Command``)."""

    @property
    def wheels(self) -> Array: ...
    @property
    def v(self) -> Array: ...
    @property
    def omega(self) -> Array: ...
    @property
    def mode(self) -> NDArray[np.int8]: ...
    @property
    def columns(self) -> Mapping[str, Array]: ...


class BatchTrace:
    """The traces of N robots recorded together: one row of N values per step.

    A step is kept as it came (references to the loop's arrays, which nobody changes
    afterwards) and moved into the columns every :attr:`CHUNK` steps, a whole block of
    rows at once: recording costs next to nothing per step, whatever N. Robot ``i``'s
    trace is the first ``lengths[i]`` rows of its column (every robot starts at step 0;
    a robot's rows stop counting once it has ended).

    Parameters
    ----------
    goals : ndarray (N, 3)
        The robots' goals (m, m, rad): the error columns are computed against them.
    extra_columns, modes, csv_layout
        As for :class:`Trace`.
    stream_to : Path or None
        With one robot: stream the rows to this CSV file in chunks while the run goes
        (:class:`~posectl.record.spool.TraceSpool`), so that memory stays flat; the
        trace then holds a thinned copy (:attr:`Trace.streamed`).
    """

    CHUNK = 256

    def __init__(
        self,
        goals: Array,
        extra_columns: Sequence[str] = (),
        *,
        modes: Sequence[str] = CLASSIC_MODES,
        csv_layout: Sequence[tuple[str, str]] | None = None,
        stream_to: Path | None = None,
    ) -> None:
        self.n = len(goals)
        self.goals = goals
        self.columns: tuple[str, ...] = CORE_COLUMNS + tuple(
            name for name in extra_columns if name not in CORE_COLUMNS
        )
        self.mode_names = tuple(modes)
        self.csv_layout = tuple(csv_layout) if csv_layout is not None else None
        self._data = {
            name: np.zeros((self.CHUNK, self.n), dtype=np.int8 if name == "mode" else float)
            for name in self.columns
        }
        self._rows = 0  # rows moved into the columns
        self._pending: list[
            tuple[float, Array, StepCommand, Mapping[str, Array], NDArray[np.bool_]]
        ] = []
        self._lengths = np.zeros(self.n, dtype=np.int64)
        self._offset = 0  # rows already streamed
        self._spool: TraceSpool | None = None
        self._streamed: Trace | None = None
        if stream_to is not None:
            if self.n != 1:
                raise ValueError("only the trace of one robot can be streamed")
            layout = Trace(self.columns, modes=modes, csv_layout=csv_layout)._layout()
            truth = ("x_true", "y_true") if "x_true" in self.columns else ("x", "y")
            self._spool = TraceSpool(stream_to, layout, self.mode_names, truth=truth)

    def record(
        self,
        t: float,
        poses: Array,
        command: StepCommand,
        extras: Mapping[str, Array],
        live: NDArray[np.bool_],
    ) -> None:
        """Append one step at time ``t`` (s): the localized ``poses`` (N, 3), what was
        commanded, the backend's ``extras``; the row counts for the robots in ``live``."""
        self._pending.append((t, poses, command, extras, live))
        if len(self._pending) >= self.CHUNK:
            self._flush()

    def _flush(self) -> None:
        pending, self._pending = self._pending, []
        if not pending:
            return
        first, count = self._rows, len(pending)
        if first + count > len(self._data["t"]):
            for name, column in self._data.items():
                grown = np.zeros((2 * (first + count), self.n), dtype=column.dtype)
                grown[:first] = column
                self._data[name] = grown
        rows = slice(first, first + count)
        data = self._data
        n = self.n

        def block(values: list[NDArray[Any]], *shape: int) -> NDArray[Any]:
            """K arrays of shape (N, ...) as one (K, N, ...) array (concatenate is the
            cheapest way to join many small arrays)."""
            return np.concatenate(values).reshape(count, n, *shape)

        poses = block([step[1] for step in pending], 3)
        commands = [step[2] for step in pending]
        x, y, yaw = poses[..., 0], poses[..., 1], poses[..., 2]
        data["t"][rows] = np.array([step[0] for step in pending])[:, None]
        data["x"][rows], data["y"][rows], data["yaw"][rows] = x, y, yaw
        data["e_x"][rows] = self.goals[:, 0] - x
        data["e_y"][rows] = self.goals[:, 1] - y
        data["e_yaw"][rows] = wrap_angles(self.goals[:, 2] - yaw)
        wheels = block([command.wheels for command in commands], 2)
        data["phi_r_n"][rows], data["phi_l_n"][rows] = wheels[..., 0], wheels[..., 1]
        data["v"][rows] = block([command.v for command in commands])
        data["omega"][rows] = block([command.omega for command in commands])
        data["mode"][rows] = block([command.mode for command in commands])
        for name in self.columns[len(CORE_COLUMNS) :]:
            data[name][rows] = block(
                [
                    step[2].columns[name] if name in step[2].columns else step[3][name]
                    for step in pending
                ]
            )
        lives = block([step[4] for step in pending])
        seen = lives.any(axis=0)
        last = count - 1 - np.argmax(lives[::-1], axis=0)
        self._lengths[seen] = self._offset + first + last[seen] + 1
        self._rows += count
        if self._spool is not None and self._rows >= SPOOL_CHUNK:
            self._spill()

    def _spill(self) -> None:
        """Stream the rows in the columns to the file and start the columns afresh."""
        assert self._spool is not None
        self._spool.take({name: column[: self._rows, 0] for name, column in self._data.items()})
        self._offset += self._rows
        self._rows = 0

    @property
    def lengths(self) -> NDArray[np.int64]:
        """Rows per robot."""
        self._flush()
        return self._lengths

    def trace(self, index: int) -> Trace:
        """Robot ``index``'s trace."""
        self._flush()
        if self._spool is not None:
            return self._streamed_trace()
        length = int(self._lengths[index])
        return Trace.from_columns(
            {name: column[:length, index] for name, column in self._data.items()},
            modes=self.mode_names,
            csv_layout=self.csv_layout,
        )

    def _streamed_trace(self) -> Trace:
        """The streamed robot's trace: the file completed, a thinned copy in memory."""
        spool = self._spool
        assert spool is not None
        if self._streamed is None:
            self._rows = max(0, int(self._lengths[0]) - self._offset)  # the robot's rows
            if self._rows > 0:
                self._spill()
            written = spool.finish()
            kept = spool.kept() or {
                name: np.zeros(0, dtype=column.dtype) for name, column in self._data.items()
            }
            trace = Trace.from_columns(kept, modes=self.mode_names, csv_layout=self.csv_layout)
            trace.streamed = (spool.path, "" if written else spool.error or "not written")
            trace._totals = (spool.path_length_m, spool.max_wheel_speed_rad_s)
            self._streamed = trace
        return self._streamed

    def discard(self) -> None:
        """Remove a streamed file not completed yet (the run is given up)."""
        if self._spool is not None and self._streamed is None:
            self._spool.discard()


def polyline_distances(points: Array, line: Array) -> Array:
    """Distance (m) from each of ``points`` (n x 2, m) to the polyline ``line`` (m x 2, m)."""
    if len(line) == 1:
        return np.asarray(np.linalg.norm(points - line[0], axis=1))
    start, end = line[:-1], line[1:]
    along = end - start
    length2 = np.maximum(np.einsum("ij,ij->i", along, along), 1e-18)
    rel = points[:, None, :] - start[None, :, :]
    t = np.clip(np.einsum("nmj,mj->nm", rel, along) / length2, 0.0, 1.0)
    nearest = start[None, :, :] + t[..., None] * along[None, :, :]
    return np.asarray(np.min(np.linalg.norm(points[:, None, :] - nearest, axis=2), axis=1))


def path_deviation(a: Trace, b: Trace) -> float:
    """Hausdorff distance between the ground-truth paths of two traces, metres: the
    farthest any point of either path lies from the other path (as polylines)."""
    xa, ya, _ = a.true_pose()
    xb, yb, _ = b.true_pose()
    pa, pb = np.column_stack([xa, ya]), np.column_stack([xb, yb])
    return float(max(polyline_distances(pa, pb).max(), polyline_distances(pb, pa).max()))
