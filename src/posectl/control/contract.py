"""The one controller contract: any pose controller, any number of robots.

A controller sees the poses of N robots and their goals as arrays of shape (N, 3)
(metres, metres, radians; world frame) and answers with one :class:`Command` for all
of them. A single run is N = 1: the code that drives one robot is the code that drives
a hundred thousand (Gymnasium's ``VectorEnv``, the Robotics Toolbox's ``(n, 3)``
poses). Per-robot parameters (gains) may be arrays of shape (N,) wherever a float is
accepted.

The lecture's pose control system (:mod:`posectl.control.lecture`) is one
implementation; other laws (polar, graceful, rotate-translate-rotate, ...) are others.
The loop (:mod:`posectl.loop`) knows only this contract.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "COMMAND_ARRAYS",
    "PAUSED_MODES",
    "Command",
    "Controller",
    "ControllerBase",
    "CsvLayout",
    "FloatArray",
    "KernelForm",
    "end_rows",
    "floats_of",
    "step_kernel",
]

FloatArray = NDArray[np.float64]

CsvLayout = tuple[tuple[str, str], ...]
"""A trace file's layout: (CSV header, trace column) pairs in order."""


@dataclass(frozen=True, slots=True)
class Command:
    """What a controller commands N robots to do in one control step.

    Attributes
    ----------
    wheels : ndarray, shape (N, 2)
        Wheel speeds sent to the motors, [phi_r, phi_l] per robot, rad/s (after any
        normalization or limiting the controller does).
    v : ndarray, shape (N,)
        Forward speed of the wheels sent, m/s (forward kinematics of ``wheels``).
    omega : ndarray, shape (N,)
        Yaw rate of the wheels sent, rad/s.
    mode : ndarray of int, shape (N,)
        The regime (phase) of each robot, an index into the controller's
        :attr:`Controller.modes`.
    done : ndarray of bool, shape (N,)
        True where the controller judges the goal reached (its goal check); those
        robots are commanded zero wheel speeds. The loop ends their runs and records
        their last row with zero rates (the controller's columns zeroed, but for those
        it names in :attr:`Controller.kept_when_stopped`).
    time_scale : ndarray, shape (N,)
        Factor from simulated time to the law's own clock for the progress check
        (the normalization's common factor, 1 where nothing was scaled; not used
        where ``done``).
    columns : mapping of str to ndarray, shape (N,)
        The controller's own per-step quantities for the trace, named by
        :attr:`Controller.columns` (SI units and radians).

    A command's arrays are not changed after it is returned (the trace keeps them by
    reference for a while).
    """

    wheels: FloatArray
    v: FloatArray
    omega: FloatArray
    mode: NDArray[np.int8]
    done: NDArray[np.bool_]
    time_scale: FloatArray
    columns: Mapping[str, FloatArray] = field(default_factory=dict)

    @property
    def n(self) -> int:
        """Number of robots commanded."""
        return int(self.wheels.shape[0])


COMMAND_ARRAYS: dict[str, tuple[tuple[int, ...], type[np.generic]]] = {
    "wheels": ((2,), np.float64),
    "v": ((), np.float64),
    "omega": ((), np.float64),
    "mode": ((), np.int8),
    "done": ((), np.bool_),
    "time_scale": ((), np.float64),
}
"""The arrays of a :class:`Command` for N robots, in field order: each one's shape after
N and its dtype (the loop's guard of a controller of one's own and check-controller
both read it: :func:`posectl.control.guard.command_problem`)."""


@runtime_checkable
class Controller(Protocol):
    """A pose controller for N robots at once.

    Attributes
    ----------
    name : str
        The controller's name as ``--law`` knows it (``lecture``, ``polar``, ...).
    modes : tuple of str
        The names of its regimes, indexed by :attr:`Command.mode`. Every controller
        has ``"reached"`` (goal reached, wheels zero) and ``"stop"`` (the run ended
        otherwise, wheels zero) among them.
    columns : tuple of str
        The names of its own trace columns, in the order they are written.
    paused_modes : tuple of str
        The modes in which the progress check's stall clock pauses (turning on the
        spot makes no progress in distance).
    kept_when_stopped : tuple of str
        The columns a robot's last row keeps (the loop zeroes the others there).
    csv_layout : tuple of (str, str) or None
        The trace file's layout (:data:`CsvLayout`; the backend's columns follow), or
        None for the trace's own columns.

    :class:`ControllerBase` gives the last three their defaults.
    """

    name: str
    modes: tuple[str, ...]
    columns: tuple[str, ...]
    paused_modes: tuple[str, ...]
    kept_when_stopped: tuple[str, ...]
    csv_layout: CsvLayout | None

    def reset(self, goals: FloatArray) -> None:
        """Start new runs of N robots towards ``goals`` (N, 3): forget all state
        (latched tolerances, a chosen direction of travel, a phase)."""
        ...

    def step(self, poses: FloatArray, goals: FloatArray) -> Command:
        """One control step for robots at ``poses`` (N, 3) driving to ``goals`` (N, 3)."""
        ...


PAUSED_MODES = ("rotate",)
"""The modes in which the stall clock pauses unless a controller names its own (the
default of :attr:`Controller.paused_modes`, of :attr:`KernelForm.paused_modes` and of
the progress check's)."""


class ControllerBase:
    """The defaults of a :class:`Controller`'s attributes, for a controller of one's own
    to inherit: the stall clock pauses in a mode named ``rotate``, a last row keeps
    none of the controller's columns, the trace file holds the trace's columns."""

    paused_modes: tuple[str, ...] = PAUSED_MODES
    kept_when_stopped: tuple[str, ...] = ()
    csv_layout: CsvLayout | None = None


@dataclass(frozen=True)
class KernelForm:
    """How an executor calls a controller's step kernel (a law's own form).

    The kernel is called as ``kernel(x, y, yaw, gx, gy, gyaw, *state, *params)`` and
    returns ``(phi_r, phi_l, mode, done, scale, *state, *extra)``: the wheel speeds
    sent (rad/s), the regime's index, whether the goal is reached, the factor from
    simulated time to the law's clock, the new state.

    Attributes
    ----------
    kernel : callable
        A :func:`~posectl.kernels.jitable` function, importable by its module and name.
    state : tuple of float
        Each state variable's value at the start of a run.
    params : tuple of str
        Names of the per-robot parameters after the state, in call order.
    extra : int
        Outputs after the new state (the controller's trace columns).
    modes : tuple of str
        The regimes' names by index; ``translate`` and ``rotate`` count for the
        regime-switch metric.
    paused_modes : tuple of str
        Regimes in which the progress check does not time a stall (turning on the
        spot): the controller's :attr:`Controller.paused_modes`.
    stopped : str
        The regime recorded in the last row of a run that did not reach its goal.
    compiled : tuple of str
        Parameters the same for every robot of a batch (choices of parts, as flags),
        which an executor may compile in.
    """

    kernel: Callable[..., tuple[Any, ...]]
    state: tuple[float, ...]
    params: tuple[str, ...]
    extra: int
    modes: tuple[str, ...]
    paused_modes: tuple[str, ...] = PAUSED_MODES
    stopped: str = "stop"
    compiled: tuple[str, ...] = ()


def floats_of(params: tuple[Any, ...]) -> tuple[float, ...] | None:
    """``params`` (floats, or arrays of one value or of one per robot) as Python floats,
    for :func:`step_kernel` at N = 1; None where some parameter holds more than one
    value (robots of their own)."""
    values = [np.asarray(value, dtype=float) for value in params]
    if any(value.size != 1 for value in values):
        return None
    return tuple(value.item() for value in values)


def step_kernel(
    kernel: Callable[..., tuple[Any, ...]],
    poses: FloatArray,
    goals: FloatArray,
    state: tuple[Any, ...],
    params: tuple[Any, ...],
    floats: tuple[float, ...] | None,
) -> tuple[Any, ...]:
    """One step of ``kernel`` (the :class:`KernelForm` signature) for N robots at
    ``poses`` (N, 3) to ``goals`` (N, 3), with ``state`` (arrays (N,)) and ``params``;
    each output an array of shape (N,).

    At N = 1 with ``floats`` (``params`` as :func:`floats_of` gives them) the kernel is
    called on Python floats: plain Python and NumPy's scalar arithmetic, the same
    operations with the same results as on arrays of one element (the compiled
    executor calls it on floats too), at half the instructions (most of a single run's
    controller step). Its outputs are then views of one float array: a mode or a flag
    comes as a float, which the caller casts."""
    if floats is not None and len(poses) == 1:
        out = kernel(*poses[0].tolist(), *goals[0].tolist(),
                     *[value.item() for value in state], *floats)  # fmt: skip
        return tuple(np.array(out, dtype=float).reshape(len(out), 1))
    return kernel(
        poses[:, 0], poses[:, 1], poses[:, 2], goals[:, 0], goals[:, 1], goals[:, 2],
        *state, *params,
    )  # fmt: skip


def end_rows(
    command: Command,
    ending: NDArray[np.bool_],
    stopped: NDArray[np.bool_],
    zeroed: tuple[str, ...],
    stop_mode: int,
) -> Command:
    """``command`` as the trace records it where robots end (``ending``): wheels, v,
    omega and the ``zeroed`` columns zero; ``stop_mode`` where they stopped without
    reaching (``stopped``)."""
    keep = ~ending

    def zero(values: FloatArray) -> FloatArray:
        return np.where(keep, values, 0.0)

    return replace(
        command,
        wheels=np.where(keep[:, None], command.wheels, 0.0),
        v=zero(command.v),
        omega=zero(command.omega),
        mode=np.where(stopped, stop_mode, command.mode).astype(np.int8),
        columns={
            name: zero(values) if name in zeroed else values
            for name, values in command.columns.items()
        },
    )
