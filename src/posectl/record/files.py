"""A run folder: ``summary.json``, ``trace.csv`` and ``plot.png``.

The summary and the trace are written first, the figure last, so that a run whose
plotting fails still leaves its numbers behind.
"""

from __future__ import annotations

import json
import math
from datetime import datetime
from pathlib import Path
from typing import Any

from ..errors import ConfigError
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


def write_run(
    out_dir: Path, summary: dict[str, Any], trace: Trace, *, plot: bool = True
) -> list[Path]:
    """Write the run folder; returns the files written. A failing plot is reported in
    ``summary.json`` (``plot_error``) instead of losing the rest."""
    out_dir = prepare_out_dir(out_dir)
    trace.write_csv(out_dir / TRACE)
    written = [out_dir / TRACE]
    summary_path = out_dir / SUMMARY
    summary_path.write_text(json.dumps(_json_safe(summary), indent=2) + "\n")
    written.append(summary_path)
    if plot:
        from ..views.plot import plot_run

        try:
            plot_run(trace, summary, out_dir / PLOT)
            written.append(out_dir / PLOT)
        except Exception as exc:
            summary["plot_error"] = f"{type(exc).__name__}: {exc}"
            summary_path.write_text(json.dumps(_json_safe(summary), indent=2) + "\n")
    return written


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
    try:
        summary = json.loads((folder / SUMMARY).read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{str(folder / SUMMARY)!r}: not valid JSON ({exc})") from None
    try:
        trace = Trace.read_csv(folder / TRACE)
    except (ValueError, StopIteration, IndexError) as exc:
        raise ConfigError(f"{str(folder / TRACE)!r}: not a posectl trace ({exc})") from None
    return RunFiles(summary, trace, folder)
