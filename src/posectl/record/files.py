"""A run folder: ``summary.json``, ``trace.csv`` and ``plot.png``.

The trace and the summary are written first, the figure (by the views, above the
record) last, so that a run whose plotting fails still leaves its numbers behind. Each
file is written whole or not at all (:mod:`posectl.record.outdir`); ``summary.json``
lists in ``missing_files`` what could not be written, and why.
"""

from __future__ import annotations

import json
from pathlib import Path

from ..errors import ConfigError
from .outdir import ResultFiles, default_run_dir, result_files
from .readback import check_trace_csv, read_summary
from .summary import RunSummary
from .trace import Trace

__all__ = [
    "PLOT",
    "SUMMARY",
    "TRACE",
    "RunFiles",
    "default_run_dir",
    "load_run",
    "note_missing",
    "prepare_out_dir",
    "write_run",
    "write_summary",
]

SUMMARY, TRACE, PLOT = "summary.json", "trace.csv", "plot.png"


def prepare_out_dir(path: Path) -> Path:
    """Create the results folder ``path``; a clear error if it cannot be one."""
    if path.exists() and not path.is_dir():
        raise ConfigError(f"--out {str(path)!r}: exists and is not a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(
            f"--out {str(path)!r}: cannot create the folder ({exc.strerror})"
        ) from None
    return path


def write_summary(out: ResultFiles | Path, summary: RunSummary) -> Path:
    """Write ``summary.json`` into ``out`` (atomically); returns its path."""
    files = result_files(out)
    files.text(SUMMARY, summary.to_json())
    return files.folder / SUMMARY


def write_run(out: ResultFiles | Path, summary: RunSummary, trace: Trace) -> list[Path]:
    """Write the run folder's numbers (``trace.csv``, ``summary.json``); returns the
    files written. A file that cannot be written (a full disk) is recorded in
    ``out.missing`` and in the summary's ``missing_files`` instead of losing the rest
    (``out.check()`` raises it). The figure is drawn by the caller above the record
    (:func:`posectl.jobs.run_to_folder`)."""
    files = out if isinstance(out, ResultFiles) else ResultFiles(prepare_out_dir(out))
    path = files.folder / TRACE
    if trace.written_to(path):  # streamed while the run went
        files.record([path])
    elif trace.streamed is not None and trace.streamed[0] == path:
        files.fail(path, trace.streamed[1])  # the stream failed: no half file is left
    else:
        files.attempt(TRACE, trace.write_csv)
    summary.missing_files = files.missing_names()
    files.text(SUMMARY, summary.to_json())
    return list(files.written)


def note_missing(files: ResultFiles, summary: RunSummary) -> None:
    """Rewrite ``summary.json`` with the files that are missing now."""
    summary.missing_files = files.missing_names()
    files.text(SUMMARY, summary.to_json())


class RunFiles:
    """A saved run read back: its summary and trace."""

    def __init__(self, summary: RunSummary, trace: Trace, folder: Path) -> None:
        self.summary = summary
        self.trace = trace
        self.folder = folder


def load_run(folder: Path) -> RunFiles:
    """Read a run folder written by :func:`write_run`; one-line errors for bad folders."""
    if not folder.is_dir():
        raise ConfigError(f"run folder {str(folder)!r}: no such folder")
    for name in (SUMMARY, TRACE):
        if not (folder / name).is_file():
            raise ConfigError(f"run folder {str(folder)!r}: no {name} (not a posectl run folder?)")
    steps = read_summary(folder / SUMMARY).get("steps")  # checked first: one line naming
    rows = check_trace_csv(folder / TRACE)  # the file, the line and the problem
    if isinstance(steps, int) and rows != steps + 1:  # a row per step, and the last pose
        raise ConfigError(
            f"{str(folder / TRACE)!r}: {rows} rows, but {SUMMARY} says {steps} steps "
            f"({steps + 1} rows); the trace is cut or is another run's"
        )
    try:
        trace = Trace.read_csv(folder / TRACE)
    except (ValueError, StopIteration, IndexError) as exc:
        raise ConfigError(f"{str(folder / TRACE)!r}: not a posectl trace ({exc})") from None
    try:
        summary = RunSummary.from_json((folder / SUMMARY).read_text(), trace)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{str(folder / SUMMARY)!r}: not valid JSON ({exc})") from None
    except (AttributeError, TypeError, ValueError) as exc:
        raise ConfigError(f"{str(folder / SUMMARY)!r}: not a posectl summary ({exc})") from None
    return RunFiles(summary, trace, folder)
