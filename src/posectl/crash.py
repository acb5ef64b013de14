"""Internal errors: a bug in posectl ends a command with one line and a report file.

An unexpected exception (anything but a :class:`~posectl.errors.PosectlError`,
Ctrl-C or SIGTERM), wherever it is raised (the command's own process, a worker
process of the bench or the sweep, a Dask task), ends the command as Ctrl-C does
(wheels stopped, what finished written), then with one line on stderr::

    posectl: internal error in WHERE: TYPE: MESSAGE; report in FILE

and exit status 3 (:data:`~posectl.errors.EXIT_INTERNAL`). The report holds the
traceback (a worker's own, as it ran there) and the versions
(:func:`posectl.version.versions`). It goes into the command's results folder
(``internal-error-TIME-PID.txt``, written whole and listed like every result file)
when the command has written something there, else into the cache folder
(:func:`~posectl.record.outdir.cache_folder`), so that a command that fails before
its first file leaves no folder behind and an earlier result that ``--overwrite``
would replace stays whole.

A controller of one's own that breaks is not a bug in posectl: its runs end with
``controller-error`` (:mod:`posectl.control.guard`) and its tracebacks go to a report of
their own (:func:`write_controller_report`, ``controller-error-TIME-PID.txt``, written
where an internal error's report would be).

It sits above the record (it writes through its atomic helpers) and below the jobs,
the bench, the sweep and their workers, which all import it.
"""

from __future__ import annotations

import contextlib
import os
import shlex
import socket
import sys
import tempfile
import traceback
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Generic, TypeVar

from .control.guard import ControllerError
from .errors import PosectlError
from .record.outdir import ResultFiles, cache_folder, write_text
from .version import versions

__all__ = [
    "CONTROLLER_REPORT_PREFIX",
    "REPORT_PREFIX",
    "InWorker",
    "InternalError",
    "broken_runs",
    "describe",
    "internal_error",
    "is_internal",
    "raise_internal",
    "report_of",
    "reported_in",
    "write_controller_report",
    "write_report",
]

CONTROLLER_REPORT_PREFIX = "controller-error-"
"""The start of a controller error report's name (:func:`write_controller_report`)."""

REPORT_PREFIX = "internal-error-"
"""The start of a report's file name: ``internal-error-20261219T201318Z-PID.txt``."""

_REPORT = "_posectl_report"
"""The attribute of an exception that holds the path of its report, once written."""

_MESSAGE_CHARS = 300
"""The longest message the one line shows (the report has it whole)."""

T = TypeVar("T")
R = TypeVar("R")


class InternalError(Exception):
    """An unexpected exception raised in a worker process or a Dask task, brought back
    as text, so that it survives pickling whatever it held.

    Parameters
    ----------
    where : str
        Where it was raised (``sweep worker process (pid 123 on host)``).
    kind : str
        The exception's type name.
    message : str
        Its message.
    details : str
        Its traceback there, as Python prints it.
    versions : dict of str to str
        The versions there (:func:`posectl.version.versions`).
    """

    def __init__(
        self, where: str, kind: str, message: str, details: str, versions: dict[str, str]
    ) -> None:
        super().__init__(where, kind, message, details, versions)  # pickled as given
        self.where, self.kind, self.message = where, kind, message
        self.details, self.versions = details, versions

    def __str__(self) -> str:
        return f"{self.kind}: {self.message}" if self.message else self.kind

    @classmethod
    def of(cls, exc: BaseException, where: str) -> InternalError:
        """``exc``, just caught where it was raised, as text."""
        details = "".join(traceback.format_exception(exc))
        return cls(where, type(exc).__qualname__, str(exc), details, versions())


def is_internal(exc: BaseException | None) -> bool:
    """True when ``exc`` is a bug in posectl: an exception that is neither one of its
    user-facing errors (:class:`~posectl.errors.PosectlError`) nor Ctrl-C or SIGTERM."""
    return isinstance(exc, Exception) and not isinstance(exc, PosectlError)


def raise_internal(exc: BaseException | None) -> None:
    """Raise ``exc`` when it is an internal error: a run's ``exception``, which the loop
    keeps after stopping the wheels (:class:`~posectl.loop.RunResult`), ends a job of
    many runs as Ctrl-C does."""
    if exc is not None and is_internal(exc):
        raise exc


@dataclass(frozen=True)
class InWorker(Generic[T, R]):
    """``function`` as a worker process or a Dask task runs it: an internal error there
    comes back as an :class:`InternalError` naming the process, with its own traceback.

    Parameters
    ----------
    function : callable
        A module-level function (it is pickled by name).
    where : str
        What the process is (``sweep worker process``); its pid and host are added.
    """

    function: Callable[[T], R]
    where: str

    def __call__(self, item: T) -> R:
        try:
            return self.function(item)
        except Exception as exc:
            if not is_internal(exc) or isinstance(exc, InternalError):
                raise
            where = f"{self.where} (pid {os.getpid()} on {socket.gethostname()})"
            raise InternalError.of(exc, where) from None


def describe(exc: BaseException) -> str:
    """``TYPE: MESSAGE`` of ``exc`` on one line (a long message cut)."""
    if isinstance(exc, InternalError):
        kind, message = exc.kind, exc.message
    else:
        kind, message = type(exc).__qualname__, str(exc)
    message = " ".join(message.split())
    if len(message) > _MESSAGE_CHARS:
        message = message[: _MESSAGE_CHARS - 1] + "…"
    return f"{kind}: {message}" if message else kind


def report_of(exc: BaseException) -> Path | None:
    """The report written for ``exc``, or None."""
    path = getattr(exc, _REPORT, None)
    return path if isinstance(path, Path) else None


def _report_text(exc: BaseException) -> str:
    here = versions()
    lines = [
        "posectl internal error report: a bug in posectl; please report it with this file",
        "",
        f"time: {datetime.now(UTC).isoformat(timespec='seconds')}",
        f"command line: {shlex.join(['posectl', *sys.argv[1:]])}",
    ]
    if isinstance(exc, InternalError):
        lines += [f"raised in: {exc.where}", f"error: {describe(exc)}", ""]
        lines += [f"traceback in {exc.where}:", exc.details.rstrip(), ""]
        lines += [f"traceback in the command's process (pid {os.getpid()}):"]
        lines.append("".join(traceback.format_exception(exc, chain=False)).rstrip())
    else:
        lines += [f"raised in: the command's process (pid {os.getpid()})"]
        lines += [f"error: {describe(exc)}", "", "traceback:"]
        lines.append("".join(traceback.format_exception(exc)).rstrip())
    lines += ["", "versions:", *(f"  {name} {version}" for name, version in here.items())]
    if isinstance(exc, InternalError) and exc.versions != here:
        lines += [f"versions in {exc.where}:"]
        lines += [f"  {name} {version}" for name, version in exc.versions.items()]
    return "\n".join(lines) + "\n"


def write_report(exc: BaseException, files: ResultFiles | None = None) -> Path | None:
    """Write the report of ``exc`` (once: a report already written is returned).

    Into the folder of ``files`` (atomically, listed there) when the command has
    written something into it; else, or when that fails, into the cache folder
    (:func:`~posectl.record.outdir.cache_folder`; the temporary folder when it cannot
    be made). Returns its path, or
    None when no folder would take it. The path is kept with the exception
    (:func:`report_of`) and added to its notes, so that a traceback names it too.
    """
    written = report_of(exc)
    if written is not None:
        return written
    try:
        text = _report_text(exc)
    except Exception as failure:  # the report must not raise in its turn
        text = f"error: {describe(exc)}\nthe report could not be made: {describe(failure)}\n"
    path = _place(REPORT_PREFIX, text, files)
    if path is not None:
        setattr(exc, _REPORT, path)
        exc.add_note(f"posectl: report in {path}")
    return path


def _place(prefix: str, text: str, files: ResultFiles | None) -> Path | None:
    """Write a report ``PREFIXTIME-PID.txt`` whole: into the folder of ``files`` when
    the command has written something there, else into the cache folder (the
    temporary folder when it cannot be made); its path, or None."""
    name = f"{prefix}{datetime.now(UTC):%Y%m%dT%H%M%SZ}-{os.getpid()}.txt"
    if files is not None and files.written and files.text(name, text):
        return files.folder / name
    for folder in (cache_folder, lambda: Path(tempfile.gettempdir())):
        try:
            target = folder() / name
            target.parent.mkdir(parents=True, exist_ok=True)
            write_text(target, text)
        except (OSError, RuntimeError):  # RuntimeError: no home folder to be found
            continue
        return target
    return None


def write_controller_report(
    errors: Sequence[tuple[str, ControllerError]], files: ResultFiles | None = None
) -> Path | None:
    """Write the report of controllers that broke during runs (``controller-error-``;
    where :func:`write_report` writes): for each (run, error) of ``errors`` its one
    line, then each distinct traceback once (a suite whose every case broke at the
    same line holds that traceback once), the command line and the versions. Its
    path, or None when no folder would take it (or there were no errors)."""
    if not errors:
        return None
    lines = [
        "posectl controller error report: a controller broke during its runs (its own code,",
        "not posectl); the runs ended with the reason controller-error, wheels stopped",
        "",
        f"time: {datetime.now(UTC).isoformat(timespec='seconds')}",
        f"command line: {shlex.join(['posectl', *sys.argv[1:]])}",
        "",
        f"runs ({len(errors)}):",
        *(f"  {run}: {error}" if run else f"  {error}" for run, error in errors),
    ]
    seen: dict[str, list[str]] = {}
    for run, error in errors:
        key = error.details or f"{error.location}: {error.problem}"
        seen.setdefault(key, []).append(run)
    for text, runs in seen.items():
        named = ", ".join(r for r in runs[:5] if r) + (", …" if len(runs) > 5 else "")
        lines += ["", f"traceback ({len(runs)} run{'s' if len(runs) > 1 else ''}"
                  f"{': ' + named if named else ''}):", text.rstrip()]  # fmt: skip
    lines += ["", "versions:", *(f"  {name} {version}" for name, version in versions().items())]
    return _place(CONTROLLER_REPORT_PREFIX, "\n".join(lines) + "\n", files)


def broken_runs(
    errors: Sequence[tuple[str, ControllerError]], count: int, files: ResultFiles | None
) -> str:
    """The line that ends a job of many runs of which ``count`` ended with
    ``controller-error`` (``errors``: (run, error) of some or all of them); their report
    is written first (:func:`write_controller_report`)."""
    report = write_controller_report(errors, files)
    said = f"tracebacks in {report}" if report is not None else "no report: no folder took it"
    runs = "run" if count == 1 else "runs"
    first = f" (first: {errors[0][1]})" if errors else ""
    return f"posectl: {count} {runs} ended with controller-error{first}; {said}"


@contextlib.contextmanager
def reported_in(files: ResultFiles) -> Iterator[None]:
    """An internal error that leaves the block leaves its report in ``files``'s folder
    first (:func:`write_report`), while the command still holds it."""
    try:
        yield
    except Exception as exc:
        if is_internal(exc):
            write_report(exc, files)
        raise


def internal_error(exc: BaseException, where: str) -> str:
    """The one line that ends a command on the internal error ``exc``, raised in
    ``where`` (``posectl sweep``) unless it was raised in a worker (which it names);
    its report is written first, unless it was written already."""
    report = write_report(exc)
    place = exc.where if isinstance(exc, InternalError) else where
    said = f"report in {report}" if report is not None else "no report: no folder would take it"
    return f"posectl: internal error in {place}: {describe(exc)}; {said}"
