"""A controller contract checker, as :func:`posectl.backends.check.check_backend` is for
backends: :func:`check_controller` builds a controller (a built-in law or one's own, by
its spec) and reports, one :class:`~posectl.checklist.Check` per line, whether it keeps
the contract of :mod:`posectl.control.contract`::

    from posectl.control.check import check_controller
    for check in check_controller("mine.py:Mine"):
        print(check.line())

The robots are moved by the exact kinematics of their wheels
(:func:`posectl.robot.arc_step`), so no simulator is needed.
"""

from __future__ import annotations

import functools
import inspect
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from ..checklist import FAIL, PASS, SKIP, Check
from ..robot import P3DX, arc_step, wheels_to_twist
from .common import ControlSetup
from .contract import COMMAND_ARRAYS, Command, Controller, FloatArray
from .guard import command_problem
from .laws import Law
from .plugins import failure_line, resolve_law

__all__ = ["REQUIRED_MODES", "check_controller"]

REQUIRED_MODES = ("reached", "stop")
"""The modes every controller has: the loop records them in a run's last row."""

CHECK_STEPS = 300
"""Control steps of the drive checked for finite outputs, the wheel limit and ``done``."""

_N = 7


def _cases(n: int) -> tuple[FloatArray, FloatArray]:
    """``n`` starts and goals (m, m, rad), seeded: goals 0.5 to 2 m away, any heading."""
    rng = np.random.default_rng(23)
    starts = np.column_stack([rng.uniform(-1, 1, n), rng.uniform(-1, 1, n),
                              rng.uniform(-np.pi, np.pi, n)])  # fmt: skip
    angle, far = rng.uniform(-np.pi, np.pi, n), rng.uniform(0.5, 2.0, n)
    goals = np.column_stack([starts[:, 0] + far * np.cos(angle), starts[:, 1] + far * np.sin(angle),
                             rng.uniform(-np.pi, np.pi, n)])  # fmt: skip
    return starts, goals


class _Broken(Exception):
    """A call into the controller raised, or its answer is unusable; the message says
    which and what to change."""


def check_controller(
    law: Law | str, setup: ControlSetup | None = None, gains: Any = None
) -> Iterator[Check]:
    """Check that the controller of ``law`` keeps the controller contract; one
    :class:`~posectl.checklist.Check` at a time, each failure saying what to change.

    Parameters
    ----------
    law : Law or str
        The law, or its spec (:func:`posectl.control.plugins.resolve_law`; a bad spec
        raises its one-line ConfigError).
    setup : ControlSetup or None
        What the controller is built on (default: the P3DX, dt 0.05 s, the default
        tolerances and wheel limit).
    gains : dataclass or None
        Its gains (default: its ``Gains`` defaults).

    The checks: it is built; its attributes; the modes ``reached`` and ``stop``; the
    shapes and dtypes of a :class:`~posectl.control.contract.Command` at N = 1 and N = 7
    (v and omega those of the wheels); finite outputs within the wheel limit over a
    drive; ``done`` (robots on their goals done, with zero wheels and the mode
    ``reached``; robots away from them not; zero wheels wherever done); the same
    results twice and after ``reset``; inputs left unchanged; the time per step (at
    most one control period).
    """
    chosen = resolve_law(law, "check-controller") if isinstance(law, str) else law
    setup = setup or ControlSetup(P3DX)
    gains = chosen.gains() if gains is None else gains
    where = _source_of(chosen)

    def build() -> Controller:
        try:
            return chosen.build(setup, gains)
        except Exception as exc:
            raise _Broken(f"building it raised {failure_line(exc, where)}") from None

    try:
        controller = build()
    except _Broken as exc:
        yield Check(FAIL, "builds", f"{exc}; it is built as Class(setup) or Class(setup, gains)")
        for name in _LATER:
            yield Check(SKIP, name, "not run: it could not be built")
        return
    yield Check(
        PASS, "builds", f"{type(controller).__name__} (law {chosen.name}, [{chosen.section}])"
    )
    attributes = _attributes(controller)
    yield attributes
    modes = tuple(getattr(controller, "modes", ()) or ())
    missing = [m for m in REQUIRED_MODES if m not in modes]
    if missing:
        yield Check(FAIL, "modes", f"{', '.join(missing)} missing from modes {modes}; add them "
                    "(the loop records them in a run's last row)")  # fmt: skip
    else:
        yield Check(PASS, "modes", ", ".join(modes))
    usable = not attributes.failed and not missing
    for n in (1, _N):
        yield _guarded(
            f"shapes at N = {n}", functools.partial(_shapes, controller, setup, n), usable
        )
    yield _guarded("finite outputs", lambda: _drive(build(), setup, where)[0], usable)
    yield _guarded("done", lambda: _done(build(), setup), usable)
    yield _guarded("deterministic", lambda: _deterministic(build, setup), usable)
    yield _guarded("inputs unchanged", lambda: _inputs(build(), setup), usable)
    yield _guarded("time per step", lambda: _timing(build(), setup), usable)


_LATER = ("attributes", "modes", "shapes at N = 1", f"shapes at N = {_N}", "finite outputs",
          "done", "deterministic", "inputs unchanged", "time per step")  # fmt: skip


def _source_of(law: Law) -> Path | None:
    """The file of the law's class (for the line of a failure), when it is known."""
    cls = getattr(law.build, "cls", law.build)
    try:
        return Path(inspect.getfile(cls))
    except TypeError:
        return None


def _guarded(name: str, check: Callable[[], str], usable: bool) -> Check:
    """The check ``name``: ✓ with what ``check`` returns, ✗ with why it failed."""
    if not usable:
        return Check(SKIP, name, "not run: fix the attributes and modes first")
    try:
        return Check(PASS, name, check())
    except _Broken as exc:
        return Check(FAIL, name, str(exc))


def _attributes(controller: Controller) -> Check:
    problems = []
    if not (isinstance(getattr(controller, "name", None), str) and controller.name):
        problems.append("name: set a non-empty str (the law's name)")
    for attribute in ("modes", "columns", "paused_modes", "kept_when_stopped"):
        value = getattr(controller, attribute, None)
        if not (isinstance(value, tuple) and all(isinstance(v, str) for v in value)):
            inherit = (
                " (ControllerBase gives a default)" if attribute not in ("modes", "columns") else ""
            )
            problems.append(f"{attribute}: {value!r} is not a tuple of str{inherit}")
    if not problems:
        if len(set(controller.modes)) != len(controller.modes):
            problems.append(f"modes: {controller.modes} repeats a name")
        stray = [c for c in controller.kept_when_stopped if c not in controller.columns]
        if stray:
            problems.append(f"kept_when_stopped: {stray} not among columns {controller.columns}")
    if not hasattr(controller, "csv_layout"):
        problems.append("csv_layout: missing; inherit ControllerBase (None: the trace's columns)")
    if problems:
        return Check(FAIL, "attributes", "; ".join(problems))
    return Check(PASS, "attributes", f"name {controller.name!r}, columns {controller.columns}")


def _call_step(
    controller: Controller, poses: FloatArray, goals: FloatArray, where: Path | None = None
) -> Command:
    try:
        command = controller.step(poses, goals)
    except Exception as exc:
        raise _Broken(f"step() raised {failure_line(exc, where)}") from None
    if not isinstance(command, Command):
        raise _Broken(
            f"step() returned a {type(command).__name__}, not a Command; build it with "
            "posectl.control.common.command(phi_r, phi_l, robot, mode, done, scale, columns)"
        )
    return command


def _call_reset(controller: Controller, goals: FloatArray, where: Path | None = None) -> None:
    try:
        controller.reset(goals)
    except Exception as exc:
        raise _Broken(f"reset() raised {failure_line(exc, where)}") from None


def _shapes(controller: Controller, setup: ControlSetup, n: int) -> str:
    starts, goals = _cases(n)
    _call_reset(controller, goals)
    command = _call_step(controller, starts, goals)
    found = command_problem(command, n, controller)  # what the loop's guard refuses
    part = found[0] if found else ""
    for field, (tail, dtype) in COMMAND_ARRAYS.items():  # and, stricter, each dtype exactly
        value, shape = getattr(command, field), (n, *tail)
        if field == part or (isinstance(value, np.ndarray) and value.dtype != dtype):
            got = (
                f"{value.dtype} {value.shape}"
                if isinstance(value, np.ndarray)
                else type(value).__name__
            )
            raise _Broken(f"Command.{field}: {got}; expected {np.dtype(dtype)} of shape {shape}")
    if set(command.columns) != set(controller.columns):  # stricter: no column more
        raise _Broken(
            f"Command.columns has {sorted(command.columns)}, the controller's columns are "
            f"{list(controller.columns)}; give one (N,) array for each name in columns"
        )
    for name, column in command.columns.items():  # stricter: float64
        shaped = isinstance(column, np.ndarray) and column.shape == (n,)  # else part "columns"
        if (part == "columns" and not shaped) or column.dtype != np.float64:
            raise _Broken(f"Command.columns[{name!r}]: expected float64 of shape ({n},)")
    if part == "modes":
        raise _Broken(
            f"Command.mode {command.mode.tolist()}: not an index into modes {controller.modes}"
        )
    v, omega = wheels_to_twist(command.wheels[:, 0], command.wheels[:, 1],
                               setup.robot.wheel_radius, setup.robot.half_track)  # fmt: skip
    with np.errstate(invalid="ignore"):
        off = max(
            float(np.max(np.abs(v - command.v))), float(np.max(np.abs(omega - command.omega)))
        )
    if not off <= 1e-9:
        raise _Broken(
            f"Command.v and omega are {off:g} from the twist of the wheels sent; compute them from "
            "the wheels (posectl.control.common.command does)"
        )
    return "wheels (N, 2), v, omega, time_scale float64; mode int8; done bool; columns (N,)"


def _drive(
    controller: Controller, setup: ControlSetup, where: Path | None
) -> tuple[str, list[Command]]:
    """Drive N robots for up to :data:`CHECK_STEPS` steps; every command finite, within
    the wheel limit, zero where done."""
    starts, goals = _cases(_N)
    _call_reset(controller, goals, where)
    poses, running = starts.copy(), np.ones(_N, dtype=bool)
    limit = float(np.max(setup.wheel_speed_max_rad_s)) * (1 + 1e-9) + 1e-12
    commands = []
    for step in range(CHECK_STEPS):
        command = _call_step(controller, poses, goals, where)
        commands.append(command)
        values = {"wheels": command.wheels, "v": command.v, "omega": command.omega,
                  "time_scale": command.time_scale, **command.columns}  # fmt: skip
        for name, value in values.items():
            if not np.all(np.isfinite(np.asarray(value)[running])):
                raise _Broken(f"{name} is not finite at step {step}; guard divisions and angles "
                              "(np.hypot, wrap, a small floor under a divisor)")  # fmt: skip
        fastest = float(np.max(np.abs(command.wheels[running]), initial=0.0))
        if fastest > limit:
            raise _Broken(
                f"a wheel speed {fastest:.3g} rad/s at step {step} is over the limit "
                f"setup.wheel_speed_max_rad_s = {limit:.3g}; scale both wheels by "
                "common_scale(phi_r, phi_l, limit)"
            )
        if np.any(command.wheels[command.done] != 0.0):
            raise _Broken(f"wheels not zero where done at step {step}; command zero there")
        running &= ~command.done
        if not running.any():
            break
        v, omega = np.where(running, command.v, 0.0), np.where(running, command.omega, 0.0)
        x, y, yaw = arc_step(poses[:, 0], poses[:, 1], poses[:, 2], v, omega, setup.dt_s)
        poses = np.column_stack([x, y, yaw])
    reached = int((~running).sum())
    return (
        f"{len(commands)} steps of {_N} robots, within the wheel limit; {reached} of {_N} done",
        commands,
    )


def _done(controller: Controller, setup: ControlSetup) -> str:
    starts, goals = _cases(_N)
    _call_reset(controller, goals)
    command = _call_step(controller, goals.copy(), goals)
    if not command.done.all():
        raise _Broken(
            f"robots standing on their goals are not done ({int((~command.done).sum())} of {_N}); "
            "return done = True within e_tol and yaw_tol of the goal"
        )
    reached = controller.modes.index("reached")
    if np.any(command.wheels != 0.0) or np.any(command.mode != reached):
        raise _Broken("where done the wheels must be zero and the mode 'reached'")
    _call_reset(controller, goals)
    away = _call_step(controller, starts, goals)
    if away.done.any():
        raise _Broken(
            f"robots 0.5 to 2 m from their goals are done ({int(away.done.sum())} of {_N}); "
            "done means the goal is reached"
        )
    return "on the goal: done, zero wheels, mode 'reached'; away from it: not done"


def _same(first: list[Command], second: list[Command]) -> bool:
    if len(first) != len(second):
        return False
    for a, b in zip(first, second, strict=True):
        for field in ("wheels", "v", "omega", "mode", "done", "time_scale"):
            if not np.array_equal(
                getattr(a, field), getattr(b, field), equal_nan=field != "done" and field != "mode"
            ):
                return False
        if set(a.columns) != set(b.columns) or not all(
            np.array_equal(a.columns[k], b.columns[k], equal_nan=True) for k in a.columns
        ):
            return False
    return True


def _deterministic(build: Callable[[], Controller], setup: ControlSetup) -> str:
    controller = build()
    _, first = _drive(controller, setup, None)
    _, again = _drive(controller, setup, None)  # the same controller after reset()
    _, fresh = _drive(build(), setup, None)
    if not _same(first, fresh):
        raise _Broken("two controllers built alike gave different commands; seed any random "
                      "draw and keep no state between instances")  # fmt: skip
    if not _same(first, again):
        raise _Broken("a second run after reset() differs from the first; reset() must forget "
                      "all state (phases, latches, previous commands)")  # fmt: skip
    return f"{len(first)} steps the same twice, and after reset()"


def _inputs(controller: Controller, setup: ControlSetup) -> str:
    starts, goals = _cases(_N)
    poses, targets = starts.copy(), goals.copy()
    _call_reset(controller, targets)
    if not np.array_equal(targets, goals):
        raise _Broken("reset() changed the goals array it was given; copy it before changing it")
    _call_step(controller, poses, targets)
    if not np.array_equal(poses, starts) or not np.array_equal(targets, goals):
        raise _Broken("step() changed the poses or goals arrays it was given; work on copies")
    return "reset() and step() leave poses and goals as given"


def _timing(controller: Controller, setup: ControlSetup) -> str:
    figures = []
    for n in (1, _N):
        starts, goals = _cases(n)
        _call_reset(controller, goals)
        _call_step(controller, starts, goals)  # a first call may compile or cache
        count, began = 0, time.perf_counter()
        while count < 200 and (count < 5 or time.perf_counter() - began < 0.5):
            _call_step(controller, starts, goals)
            count += 1
        figures.append((n, (time.perf_counter() - began) / count))
    per_step = figures[0][1]
    shown = ", ".join(f"{t * 1e6:.0f} µs at N = {n}" for n, t in figures)
    if per_step > setup.dt_s:
        raise _Broken(
            f"{shown}: a step takes longer than the control period {setup.dt_s:g} s; "
            "vectorize it over the robots (no Python loop per robot)"
        )
    return shown
