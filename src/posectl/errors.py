"""The errors posectl reports to its users.

Every error a user can cause or meet is one of these: its message is one line that
names the value and what is allowed, and the command line prints it without a
traceback and exits with ``exit_code``.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType

__all__ = [
    "EXIT_INTERNAL",
    "EXIT_INTERRUPTED",
    "EXIT_NOT_REACHED",
    "EXIT_OK",
    "EXIT_USAGE",
    "BackendError",
    "ConfigError",
    "PosectlError",
    "Terminated",
    "sigterm_as_interrupt",
]

EXIT_OK, EXIT_NOT_REACHED, EXIT_USAGE, EXIT_INTERNAL, EXIT_INTERRUPTED = 0, 1, 2, 3, 130
"""Exit status of ``posectl run``: reached; not reached (timeout, diverged, the
simulator stopped); bad input or a simulator that failed; an internal error (a bug
in posectl: one line, and a report file with the traceback, :mod:`posectl.crash`);
interrupted (Ctrl-C, SIGTERM)."""


class PosectlError(Exception):
    """Base of posectl's user-facing errors (one-line message, exit status)."""

    exit_code = 2


class ConfigError(PosectlError):
    """A setting, a command-line value or a config file is not acceptable."""


class BackendError(PosectlError):
    """A simulator failed or could not be reached.

    Attributes
    ----------
    reason : str
        The run's end reason recorded in ``summary.json`` when this ends a run
        (for example ``connection-lost``).
    """

    def __init__(self, message: str, reason: str = "backend-error") -> None:
        super().__init__(message)
        self.reason = reason


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where Ctrl-C would be: the run ends the same way (wheels
    stopped, results kept), and its detail says ``terminated (SIGTERM)``."""

    def __init__(self, message: str = "terminated (SIGTERM)") -> None:
        super().__init__(message)


def _terminate(signum: int, frame: FrameType | None) -> None:
    raise Terminated()


@contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """While inside, SIGTERM raises :class:`Terminated` where Ctrl-C would raise
    ``KeyboardInterrupt`` (a job then ends as it does on Ctrl-C: robots stopped, what
    finished written). In the main thread only; elsewhere nothing changes."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
