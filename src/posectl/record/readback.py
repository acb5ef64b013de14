"""Checking a run folder before it is read back: a damaged ``summary.json`` or ``trace.csv`` gives
one line naming the file, the line and the problem (:class:`~posectl.errors.ConfigError`,
exit status 2), never a traceback from deep inside a figure.

What is checked is what the views read: the summary is a JSON object whose poses,
robot, numbers and configuration have the right types (and are finite); the trace
has posectl's header, every row has one value per column, every number is finite
and every regime is one of the known ones, and there is at least one row.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ..errors import ConfigError
from .trace import CLASSIC_CSV, CLASSIC_MODES, CORE_COLUMNS

__all__ = ["check_trace_csv", "read_summary"]

_POSES = ("start", "goal", "final")
_NUMBERS = ("time_s", "position_error_m", "heading_error_deg", "path_length_m", "wall_time_s")
_STRINGS = ("reason", "detail", "backend", "formulation")
_ROBOT = ("wheel_radius_m", "half_track_m", "max_wheel_speed_rad_s")


def _where(path: Path, line: int | None = None) -> str:
    return repr(str(path)) + (f" line {line}" if line is not None else "")


def _finite(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _check_summary(summary: Any, path: Path) -> dict[str, Any]:
    where = _where(path)
    if not isinstance(summary, dict):
        raise ConfigError(
            f"{where}: expected a JSON object of run results, found {type(summary).__name__}"
        )
    for key in _POSES:
        pose = summary.get(key)
        if pose is None:
            continue
        if not isinstance(pose, Mapping) or not all(
            _finite(pose.get(k)) for k in ("x", "y", "yaw_deg")
        ):
            raise ConfigError(f"{where}: {key!r} must be {{x, y, yaw_deg}} with finite numbers")
    for key in _NUMBERS:
        if summary.get(key) is not None and not _finite(summary[key]):
            raise ConfigError(f"{where}: {key!r} = {summary[key]!r} is not a finite number")
    for key in _STRINGS:
        if summary.get(key) is not None and not isinstance(summary[key], str):
            raise ConfigError(f"{where}: {key!r} = {summary[key]!r} is not text")
    if "reached" in summary and not isinstance(summary["reached"], bool):
        raise ConfigError(f"{where}: 'reached' = {summary['reached']!r} is not true or false")
    robot = summary.get("robot")
    if robot is not None:
        if not isinstance(robot, Mapping):
            raise ConfigError(f"{where}: 'robot' must be an object")
        for key in _ROBOT:
            value = robot.get(key)
            if value is not None and not (_finite(value) and value > 0):
                raise ConfigError(f"{where}: robot {key!r} = {value!r} is not a positive number")
    config = summary.get("config")
    if config is not None:
        control = config.get("control") if isinstance(config, Mapping) else None
        if not isinstance(control, Mapping):
            raise ConfigError(f"{where}: 'config' must be an object with a 'control' object")
        for key, value in control.items():
            if isinstance(value, float) and not math.isfinite(value):
                raise ConfigError(f"{where}: config control {key!r} is not finite")
    return summary


def read_summary(path: Path) -> dict[str, Any]:
    """``summary.json`` read and checked."""
    try:
        text = path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError:
        raise ConfigError(f"{_where(path)}: not UTF-8 text") from None
    except OSError as exc:
        raise ConfigError(f"{_where(path)}: cannot be read ({exc.strerror})") from None
    try:
        content = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ConfigError(
            f"{_where(path, exc.lineno)}: not valid JSON ({exc.msg}, column {exc.colno})"
        ) from None
    return _check_summary(content, path)


def check_trace_csv(path: Path, modes: Sequence[str] = CLASSIC_MODES) -> int:
    """Check ``trace.csv`` row by row (nothing is kept: a long trace costs no memory
    here), before the trace is read; ``modes`` are the names the ``mode`` column of the
    classic layout may hold (another controller's trace names its own). Returns the
    number of rows."""
    try:
        with path.open(newline="", encoding="utf-8-sig") as stream:
            rows = _check_rows(csv.reader(stream), path, tuple(modes))
        cut = _ends_cleanly(path)
    except UnicodeDecodeError:
        raise ConfigError(f"{_where(path)}: not UTF-8 text") from None
    except csv.Error as exc:
        raise ConfigError(f"{_where(path)}: not CSV ({exc})") from None
    except OSError as exc:
        raise ConfigError(f"{_where(path)}: cannot be read ({exc.strerror})") from None
    if cut is not None:
        raise ConfigError(f"{_where(path, cut)}: cut mid-row (no line end at the end of the file)")
    return rows


def _check_rows(reader: Any, path: Path, modes: tuple[str, ...]) -> int:
    header = next(reader, None)
    if header is None:
        raise ConfigError(f"{_where(path)}: empty; expected a header and one row per step")
    classic = [name for name, _ in CLASSIC_CSV]
    if header[: len(classic)] != classic:
        if not all(name in header for name in CORE_COLUMNS):
            raise ConfigError(
                f"{_where(path, 1)}: not a posectl trace (unexpected header; expected "
                + ", ".join(classic[:4])
                + ", …)"
            )
        modes = ()  # another controller's trace: its own mode names
    columns = tuple(header)
    mode_index = columns.index("mode")
    rows = 0
    for row in reader:
        line = reader.line_num
        if not row:
            continue
        if len(row) != len(columns):
            raise ConfigError(
                f"{_where(path, line)}: {len(row)} values, expected {len(columns)} "
                "(the file is cut or damaged)"
            )
        for index, text in enumerate(row):
            if index == mode_index:
                if (text not in modes) if modes else not text.strip():
                    raise ConfigError(
                        f"{_where(path, line)}: mode {text!r} is not one of {', '.join(modes)}"
                    )
                continue
            try:
                number = float(text)
            except ValueError:
                number = math.nan
                shown = "not a number"
            else:
                shown = "not finite"
            if not math.isfinite(number):
                raise ConfigError(f"{_where(path, line)}: {columns[index]} = {text!r} is {shown}")
        rows += 1
    if not rows:
        raise ConfigError(f"{_where(path)}: no rows (the run recorded no step)")
    return rows


def _ends_cleanly(path: Path) -> int | None:
    """None when the file ends with a line end, else the number of its last line (a file
    cut mid-row may still parse)."""
    with path.open("rb") as stream:
        stream.seek(0, 2)
        if stream.tell() == 0:
            return None
        stream.seek(-1, 2)
        if stream.read(1) == b"\n":
            return None
        stream.seek(0)
        return sum(1 for _ in stream)
