"""A run folder: ``summary.json``, ``trace.csv`` and ``plot.png``.

The trace and the summary are written first, the figure last, so that a run whose
plotting fails still leaves its numbers behind; each file is written atomically
(:mod:`posectl.record.outdir`) and ``summary.json`` lists in ``missing_files`` what
could not be written, and why.
"""

from __future__ import annotations

import json
import math
from datetime import datetime
from pathlib import Path
from typing import Any

from ..errors import ConfigError
from .outdir import ResultFiles
from .readback import check_trace_csv, read_summary
from .trace import Trace

__all__ = ["RunFiles", "default_run_dir", "load_run", "prepare_out_dir", "write_run"]

SUMMARY, TRACE, PLOT = "summary.json", "trace.csv", "plot.png"


def default_run_dir(root: Path = Path("runs")) -> Path:
    """A new timestamped folder name under ``root`` (not created)."""
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    candidate = root / stamp
    index = 1
    while candidate.exists():
        index += 1
        candidate = root / f"{stamp}-{index}"
    return candidate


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


def _json_safe(value: Any) -> Any:
    """JSON has no NaN or infinity: write null for them."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_safe(v) for v in value]
    return value


def summary_text(summary: dict[str, Any]) -> str:
    """``summary.json``'s text (JSON has no NaN or infinity: null for them)."""
    return json.dumps(_json_safe(summary), indent=2) + "\n"


def write_run(
    out: ResultFiles | Path, summary: dict[str, Any], trace: Trace, *, plot: bool = True
) -> list[Path]:
    """Write the run folder; returns the files written. A file that cannot be written
    (a full disk, a failing plot) is recorded in ``out.missing`` and in the summary's
    ``missing_files`` instead of losing the rest; call ``out.check()`` to raise it."""
    files = out if isinstance(out, ResultFiles) else ResultFiles(prepare_out_dir(out))
    files.attempt(TRACE, trace.write_csv)
    summary["missing_files"] = files.missing_names()
    files.text(SUMMARY, summary_text(summary))
    if plot:
        from ..views.plot import plot_run

        if not files.attempt(PLOT, lambda temp: plot_run(trace, summary, temp)):
            note_missing(files, summary)
    return list(files.written)


def note_missing(files: ResultFiles, summary: dict[str, Any]) -> None:
    """Rewrite ``summary.json`` with the files that are missing now."""
    summary["missing_files"] = files.missing_names()
    files.text(SUMMARY, summary_text(summary))


class RunFiles:
    """A saved run read back: its summary and trace."""

    def __init__(self, summary: dict[str, Any], trace: Trace, folder: Path) -> None:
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
    summary = read_summary(folder / SUMMARY)
    check_trace_csv(folder / TRACE)
    return RunFiles(summary, Trace.read_csv(folder / TRACE), folder)
