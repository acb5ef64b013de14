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
from .contract import Command, Controller

__all__ = ["CONTROLLER_ERROR", "ControllerError", "StepGuard", "is_builtin"]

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
        The control step at which it broke (0: the first, or ``reset``).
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
        return (
            f"controller {self.controller} ({self.location}) {self.problem} "
            f"at control step {self.step}"
        )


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


def _raised_at(exc: BaseException, controller: Controller) -> tuple[str, int]:
    """The innermost frame of the controller's own code in ``exc``'s traceback."""
    for frame in reversed(traceback.extract_tb(exc.__traceback__)):
        if _theirs(frame.filename):
            return frame.filename, frame.lineno or 0
    return _definition(controller)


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
        file, line = _raised_at(exc, self.controller)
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
    ) -> tuple[Command, NDArray[np.bool_], ControllerError | None]:
        """``controller.step(poses, goals)`` at control step ``step``, checked.

        Returns the command (its non-finite rows replaced by a stop), the robots whose
        rows were not finite, and the error that names them (None when all were).

        Raises
        ------
        ControllerError
            It raised, or its command does not keep the contract (its type, shapes,
            dtypes, modes): no robot of the call can be trusted.
        """
        command = self._call(step, "step", poses, goals)
        n = len(poses)
        problem = _contract_problem(command, n, self.controller)
        if problem:
            raise self.failed(step, f"returned {problem}")
        bad = ~(
            np.isfinite(command.wheels).all(axis=1) & np.isfinite(command.v)
            & np.isfinite(command.omega) & np.isfinite(command.time_scale)
        )  # fmt: skip
        if not np.count_nonzero(bad):
            return command, bad, None
        rows = np.flatnonzero(bad)
        which = "robot" if len(rows) == 1 else "robots"
        shown = ", ".join(map(str, rows[:5])) + (", …" if len(rows) > 5 else "")
        error = self.failed(step, f"returned NaN or infinity for {which} {shown} of {n}")
        stop = self.controller.modes.index("stop")
        return _stopped(command, bad, stop), bad, error


def _contract_problem(command: Any, n: int, controller: Controller) -> str:
    """What in ``command`` breaks the contract for ``n`` robots of ``controller``, or ""."""
    if not isinstance(command, Command):
        return f"a {type(command).__qualname__}, not a posectl Command"
    arrays = {"wheels": (n, 2), "v": (n,), "omega": (n,), "mode": (n,), "done": (n,),
              "time_scale": (n,)}  # fmt: skip
    for name, shape in arrays.items():
        value = getattr(command, name)
        if not isinstance(value, np.ndarray):
            return f"{name} as a {type(value).__qualname__}, not an ndarray of shape {shape}"
        if value.shape != shape:
            return f"{name} of shape {value.shape}, expected {shape}"
    for name in ("wheels", "v", "omega", "time_scale"):
        kind = getattr(command, name).dtype
        if not np.issubdtype(kind, np.floating):
            return f"{name} of dtype {kind}, expected float64"
    if not np.issubdtype(command.mode.dtype, np.integer):
        return f"mode of dtype {command.mode.dtype}, expected an integer (int8)"
    if command.done.dtype != np.bool_:
        return f"done of dtype {command.done.dtype}, expected bool"
    modes = len(controller.modes)
    if len(command.mode) and (command.mode.min() < 0 or command.mode.max() >= modes):
        return f"mode {int(command.mode.max())}: outside its {modes} modes"
    for name in controller.columns:
        value = command.columns.get(name)
        if not isinstance(value, np.ndarray) or value.shape != (n,):
            got: Any = getattr(value, "shape", type(value).__qualname__)
            return f"column {name!r} of shape {got}, expected ({n},)"
    return ""


def _stopped(command: Command, bad: NDArray[np.bool_], stop: int) -> Command:
    """``command`` with the ``bad`` robots' rows a stop (zero wheels, rates, columns)."""
    keep = ~bad

    def zero(values: Any) -> Any:
        return np.where(keep, values, 0.0)

    return replace(
        command,
        wheels=np.where(keep[:, None], command.wheels, 0.0),
        v=zero(command.v),
        omega=zero(command.omega),
        mode=np.where(bad, stop, command.mode).astype(np.int8),
        done=command.done & keep,
        time_scale=np.where(keep, command.time_scale, 1.0),
        columns={name: zero(values) for name, values in command.columns.items()},
    )
