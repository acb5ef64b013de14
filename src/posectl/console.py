"""The command line's terminal: one console for stdout, one for stderr, and the progress
display that ``--quiet`` silences. Shared by every command so they print alike."""

from __future__ import annotations

import contextlib
import logging
import os
import time
from collections.abc import Iterator
from typing import TYPE_CHECKING, Any, Self

from rich.console import Console

if TYPE_CHECKING:  # rich.progress is imported when a progress line is made
    from rich.progress import Progress, ProgressColumn

__all__ = ["ProgressLine", "err", "library_warnings", "note", "out", "result", "warn"]

# soft_wrap: a line is never cut or broken by rich (paths, commands to copy); the
# terminal wraps it if it must. Tables still lay out to the width. Text is plain: no
# markup and no emoji codes are interpreted (a folder named runs/:smile: or a case
# named [red] prints as typed); a line that means markup says so (markup=True).
out = Console(highlight=False, soft_wrap=True, markup=False, emoji=False)
"""Results and summaries (stdout)."""

err = Console(stderr=True, highlight=False, soft_wrap=True, markup=False, emoji=False)
"""Errors, warnings, notes and progress (stderr), so stdout stays clean for pipes."""


class _Lines(logging.Handler):
    def emit(self, record: logging.LogRecord) -> None:
        err.print(record.getMessage(), markup=False, highlight=False)


@contextlib.contextmanager
def library_warnings() -> Iterator[None]:
    """While a command runs, the library's warnings (``posectl.*`` loggers, written as
    ``posectl: warning: ...``) are lines on stderr like the command's own."""
    logger = logging.getLogger("posectl")
    handler = _Lines(logging.WARNING)
    propagate = logger.propagate
    logger.addHandler(handler)
    logger.propagate = False
    try:
        yield
    finally:
        logger.removeHandler(handler)
        logger.propagate = propagate


class ProgressLine:
    """A transient rich progress display on stderr, or nothing at all when ``quiet``.

    Where stderr is not a terminal (a log file, a pipe, CI) a live display cannot be
    drawn: one plain line (:meth:`describe`) is printed at the first update and then
    every :attr:`interval_s` seconds, so a long job still shows that it runs.

    Parameters
    ----------
    quiet : bool
        Show nothing (``--quiet``).
    *columns : ProgressColumn or str
        The display's columns.
    total : float
        The task's total (same unit as what :meth:`show` passes as ``completed``).
    **fields : Any
        Initial values of the task fields the columns use.
    """

    def __init__(
        self, quiet: bool, *columns: ProgressColumn | str, total: float, **fields: Any
    ) -> None:
        from rich.progress import Progress

        self.progress: Progress | None = (
            None if quiet else Progress(*columns, console=err, transient=True)
        )
        self._task = self.progress.add_task("", total=total, **fields) if self.progress else None
        self._plain = not quiet and not err.is_terminal
        self._printed_at: float | None = None

    interval_s = 5.0
    """Seconds between two plain progress lines on a non-terminal stderr."""

    def describe(self) -> str:
        """The plain progress line (for a non-terminal stderr); commands override it."""
        if self.progress is None or self._task is None:
            return ""
        task = self.progress.tasks[0]
        return f"posectl: {task.completed:g}/{task.total:g}"

    @property
    def active(self) -> bool:
        """True when something is shown (not quiet)."""
        return self.progress is not None

    def show(self, **changes: Any) -> None:
        """Update the task (``completed=...``, fields); nothing when quiet."""
        if self.progress is not None and self._task is not None:
            self.progress.update(self._task, **changes)
            if self._plain:
                now = time.monotonic()
                if self._printed_at is None or now - self._printed_at >= self.interval_s:
                    self._printed_at = now
                    err.print(self.describe(), markup=False, highlight=False)

    def __enter__(self) -> Self:
        # The live display only on a terminal: elsewhere rich would leave an empty line
        # behind where the transient display was.
        if self.progress is not None and not self._plain:
            self.progress.start()
        return self

    def __exit__(self, *exc: object) -> None:
        if self.progress is not None and not self._plain:
            self.progress.stop()


def warn(message: str) -> None:
    """One ``posectl: warning:`` line on stderr, printed as written."""
    err.print(f"posectl: warning: {message}", markup=False)


def note(message: str) -> None:
    """One ``posectl: note:`` line on stderr, printed as written."""
    err.print(f"posectl: note: {message}", markup=False)


def result(message: str) -> None:
    """A job's closing line on stdout, and on stderr too where stderr is a log (not a
    terminal, nor the file stdout goes to): a log would otherwise end on a stale
    progress line."""
    out.print(message, markup=False)
    if err.is_terminal:
        return
    try:
        same = os.path.samestat(os.fstat(err.file.fileno()), os.fstat(out.file.fileno()))
    except (AttributeError, OSError, ValueError):  # not real files (captured): both differ
        same = False
    if not same:
        err.print(message, markup=False)
