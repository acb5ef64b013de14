"""A controller of one's own, watched while it runs: what it breaks ends its runs with
the reason ``controller-error``.

A plug-in controller (any class outside posectl) may raise, or answer with NaN or
infinity, or with arrays of the wrong shape or dtype. :class:`StepGuard` sits between
the loop (:func:`posectl.loop.drive_batch`) and such a controller: it calls
``reset`` and ``step``, checks each :class:`~posectl.control.contract.Command` against
the contract, and turns what breaks into a :class:`ControllerError`, one line naming
the controller, its file and line, and the control step, with the traceback kept as
text for the report file (:func:`posectl.crash.write_controller_report`), never for
the terminal.

For N robots in one call the guard cannot tell which robot made ``step`` raise or
answer with the wrong shape: all robots of that call end. Non-finite rows end only
their robots; the others go on. posectl's own controllers are not watched (their
errors are posectl's bugs, :mod:`posectl.crash`), and their hot path stays as it was.
"""

from __future__ import annotations

import inspect
import math
import os
import socket
import sysconfig
import traceback
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import PosectlError
from .checks import CONTROLLER_ERROR
from .contract import COMMAND_ARRAYS, Command, Controller, end_rows

__all__ = [
    "CONTROLLER_ERROR",
    "ControllerError",
    "StepGuard",
    "command_problem",
    "construction_error",
    "contract_problem",
    "is_builtin",
]

_POSECTL = Path(__file__).resolve().parents[1]
"""posectl's package folder: frames in it are posectl's, not the controller's."""

_LIBRARIES = tuple(
    Path(path).resolve()
    for key in ("stdlib", "platstdlib", "purelib", "platlib")
    if (path := sysconfig.get_paths().get(key))
)
"""Python's own library folders and site-packages: frames there are libraries'."""


class ControllerError(PosectlError):
    """A controller broke during a run (it raised, or answered outside its contract).

    Parameters
    ----------
    controller : str
        Its name (``Controller.name``, else its class's).
    file : str
        The file of the innermost frame of its own code in the traceback (else the
        file that defines its ``step``).
    line : int
        That frame's line (0 when not known).
    step : int
        The control step at which it broke (0: the first, or ``reset``; -1: when it
        was built).
    problem : str
        What it did (``raised ZeroDivisionError: division by zero``).
    details : str
        The traceback as Python prints it ("" when it did not raise).
    where : str
        The process it ran in (``pid 123 on host``).
    """

    exit_code = 2

    def __init__(
        self, controller: str, file: str, line: int, step: int, problem: str,
        details: str = "", where: str = "",
    ) -> None:  # fmt: skip
        where = where or f"pid {os.getpid()} on {socket.gethostname()}"
        super().__init__(controller, file, line, step, problem, details, where)  # pickled
        self.controller, self.file, self.line, self.step = controller, file, line, step
        self.problem, self.details, self.where = problem, details, where

    @property
    def location(self) -> str:
        """``FILE:LINE`` of the controller's code that broke."""
        return f"{self.file}:{self.line}" if self.line else self.file

    def __str__(self) -> str:
        when = f" at control step {self.step}" if self.step >= 0 else ""
        return f"controller {self.controller} ({self.location}) {self.problem}{when}"


def is_builtin(controller: Controller) -> bool:
    """True for posectl's own controllers (their class is defined in posectl)."""
    return type(controller).__module__.partition(".")[0] == "posectl"


def _name(controller: Controller) -> str:
    name = getattr(controller, "name", "")
    return name if isinstance(name, str) and name else type(controller).__qualname__


def _definition(controller: Controller) -> tuple[str, int]:
    """The file and first line of the controller's ``step`` (("?", 0) if not known)."""
    try:
        step = type(controller).step
        return str(inspect.getsourcefile(step) or "?"), inspect.getsourcelines(step)[1]
    except (AttributeError, OSError, TypeError):
        return "?", 0


def _theirs(filename: str) -> bool:
    """True for a frame of the controller's code: neither posectl's nor a library's."""
    if filename.startswith("<"):  # <string>, <frozen ...>: not a file of theirs
        return False
    path = Path(filename).resolve()
    return not any(path.is_relative_to(root) for root in (_POSECTL, *_LIBRARIES))


def _raised_at(exc: BaseException) -> tuple[str, int] | None:
    """The innermost frame of the controller's own code in ``exc``'s traceback."""
    for frame in reversed(traceback.extract_tb(exc.__traceback__)):
        if _theirs(frame.filename):
            return frame.filename, frame.lineno or 0
    return None


def construction_error(exc: BaseException, spec: str) -> ControllerError:
    """The error of the controller of one's own ``spec`` (``--law``) whose construction
    raised ``exc``."""
    file, line = _raised_at(exc) or (spec, 0)
    said = " ".join(str(exc).split())
    problem = f"raised {type(exc).__qualname__}: {said} when built (Class(setup))"
    return ControllerError(spec, file, line, -1, problem, "".join(traceback.format_exception(exc)))


@dataclass
class StepGuard:
    """``controller`` called as the contract says, what breaks a :class:`ControllerError`.

    Attributes
    ----------
    controller : Controller
        A controller of one's own.
    """

    controller: Controller

    def failed(self, step: int, problem: str, exc: BaseException | None = None) -> ControllerError:
        """The error of the controller that ``problem`` at ``step`` (raising ``exc``)."""
        if exc is None:
            file, line = _definition(self.controller)
            return ControllerError(_name(self.controller), file, line, step, problem)
        file, line = _raised_at(exc) or _definition(self.controller)
        details = "".join(traceback.format_exception(exc))
        return ControllerError(_name(self.controller), file, line, step, problem, details)

    def _call(self, step: int, method: str, *args: Any) -> Any:
        try:
            return getattr(self.controller, method)(*args)
        except Exception as exc:
            problem = f"raised {type(exc).__qualname__}: {' '.join(str(exc).split())}"
            where = "" if method == "step" else f" in {method}()"
            raise self.failed(step, f"{problem}{where}", exc) from None

    def reset(self, goals: NDArray[np.float64]) -> int:
        """``controller.reset(goals)``; the index of its ``stop`` mode."""
        modes = getattr(self.controller, "modes", None)
        if not isinstance(modes, tuple) or "stop" not in modes or "reached" not in modes:
            raise self.failed(0, f"has modes {modes!r}: a tuple naming 'reached' and 'stop'")
        self._call(0, "reset", goals)
        return modes.index("stop")

    def step(
        self, poses: NDArray[np.float64], goals: NDArray[np.float64], step: int
    ) -> tuple[Command, NDArray[np.bool_] | None, ControllerError | None]:
        """``controller.step(poses, goals)`` at control step ``step``, checked.

        Returns the command (its non-finite rows replaced by a stop), the robots whose
        rows were not finite and the error that names them (None and None when all were).

        Raises
        ------
        ControllerError
            It raised, or its command does not keep the contract (its type, shapes,
            dtypes, modes): no robot of the call can be trusted.
        """
        command = self._call(step, "step", poses, goals)
        n = len(poses)
        problem = contract_problem(command, n, self.controller)
        if problem:
            raise self.failed(step, f"returned {problem}")
        total = (command.wheels.sum() + command.v.sum() + command.omega.sum()
                 + command.time_scale.sum())  # fmt: skip
        if math.isfinite(total):  # the usual step: a NaN or infinity anywhere makes it so
            return command, None, None
        bad = ~(
            np.isfinite(command.wheels).all(axis=1) & np.isfinite(command.v)
            & np.isfinite(command.omega) & np.isfinite(command.time_scale)
        )  # fmt: skip
        if not np.count_nonzero(bad):  # finite values whose sum overflowed
            return command, None, None
        rows = np.flatnonzero(bad)
        which = "robot" if len(rows) == 1 else "robots"
        shown = ", ".join(map(str, rows[:5])) + (", …" if len(rows) > 5 else "")
        error = self.failed(step, f"returned NaN or infinity for {which} {shown} of {n}")
        stop = self.controller.modes.index("stop")
        # their rows a stop: nothing undefined reaches the simulator or the record
        command = replace(command, done=command.done & ~bad,
                          time_scale=np.where(bad, 1.0, command.time_scale))  # fmt: skip
        return end_rows(command, bad, bad, self.controller.columns, stop), bad, error


_ACCEPTED = {
    np.float64: (np.floating, "float64"),
    np.int8: (np.integer, "an integer (int8)"),
    np.bool_: (np.bool_, "bool"),
}
"""What the guard accepts for each dtype of :data:`COMMAND_ARRAYS` (any float, any
integer, bool), and its words for the dtype it expects."""


def contract_problem(command: Any, n: int, controller: Controller) -> str:
    """What in ``command`` breaks the contract for ``n`` robots of ``controller``, or ""."""
    found = command_problem(command, n, controller)
    return found[1] if found else ""


def command_problem(command: Any, n: int, controller: Controller) -> tuple[str, str] | None:
    """The first part of ``command`` that breaks the contract for ``n`` robots of
    ``controller`` and what is wrong, in words; None when it keeps it.

    The part is ``Command`` (not one), an array's name (:data:`COMMAND_ARRAYS`: not an
    ndarray, its shape, its dtype's kind), ``modes`` (a mode outside them) or
    ``columns`` (a column missing or of the wrong shape). The loop's guard ends a
    plug-in's runs on it; check-controller demands, beyond it, each dtype exactly.
    """
    if not isinstance(command, Command):
        return "Command", f"a {type(command).__qualname__}, not a posectl Command"
    for name, (tail, _) in COMMAND_ARRAYS.items():
        value, shape = getattr(command, name), (n, *tail)
        if not isinstance(value, np.ndarray):
            return name, f"{name} as a {type(value).__qualname__}, not an ndarray of shape {shape}"
        if value.shape != shape:
            return name, f"{name} of shape {value.shape}, expected {shape}"
    for name, (_, dtype) in COMMAND_ARRAYS.items():
        kind = getattr(command, name).dtype
        accepted, said = _ACCEPTED[dtype]
        if not np.issubdtype(kind, accepted):
            return name, f"{name} of dtype {kind}, expected {said}"
    modes = len(controller.modes)
    if len(command.mode) and (command.mode.min() < 0 or command.mode.max() >= modes):
        return "modes", f"mode {int(command.mode.max())}: outside its {modes} modes"
    for name in controller.columns:
        value = command.columns.get(name)
        if not isinstance(value, np.ndarray) or value.shape != (n,):
            got: Any = getattr(value, "shape", type(value).__qualname__)
            return "columns", f"column {name!r} of shape {got}, expected ({n},)"
    return None
