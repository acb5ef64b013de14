"""A backend contract checker, in the spirit of Gymnasium's ``check_env``.

:func:`check_backend` drives a backend through every part of the contract in
:mod:`posectl.backends.base` (attributes, reset, time, localize, ground truth, extras,
command, step, stop, scene goal, info, the number of robots, close) and raises
:class:`BackendContractError` naming the first part that does not hold. Run it on a
new backend before anything else::

    from posectl.backends.check import check_backend
    check_backend(MyBackend(...))
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping

import numpy as np

from ..errors import ConfigError
from ..robot import DiffDriveRobot
from .base import Backend, FloatArray

__all__ = ["BackendContractError", "check_backend"]


class BackendContractError(AssertionError):
    """A backend does not keep its contract; the message says which part."""


def _require(condition: bool, message: str) -> None:
    if not condition:
        raise BackendContractError(message)


def _check_poses(name: str, poses: object, n: int) -> FloatArray:
    _require(isinstance(poses, np.ndarray), f"{name}: not a numpy array ({type(poses).__name__})")
    assert isinstance(poses, np.ndarray)
    _require(poses.shape == (n, 3), f"{name}: shape {poses.shape}, expected ({n}, 3)")
    _require(poses.dtype == np.float64, f"{name}: dtype {poses.dtype}, expected float64")
    _require(bool(np.all(np.isfinite(poses))), f"{name}: not every value is finite")
    _require(bool(np.all(np.abs(poses[:, 2]) <= math.pi + 1e-12)), f"{name}: yaw outside [-pi, pi]")
    return poses


def _check_extras(extras: object, n: int, keys: tuple[str, ...] | None) -> tuple[str, ...]:
    _require(isinstance(extras, Mapping), "extras(): not a mapping")
    assert isinstance(extras, Mapping)
    for key, values in extras.items():
        _require(isinstance(key, str), f"extras(): key {key!r} is not a str")
        shape = np.shape(values)
        _require(shape == (n,), f"extras()[{key!r}]: shape {shape}, expected ({n},)")
    found = tuple(extras)
    _require(keys is None or found == keys, f"extras(): keys changed from {keys} to {found}")
    return found


def check_backend(
    backend: Backend,
    *,
    starts: FloatArray | None = None,
    places_robots: bool = True,
    steps: int = 10,
    close: bool = True,
) -> None:
    """Check that ``backend`` keeps the backend contract; raise
    :class:`BackendContractError` naming the first part that does not.

    Parameters
    ----------
    backend : Backend
        The backend, connected (not yet reset).
    starts : ndarray (N, 3) or None
        Where to reset it (m, m, rad); default one robot at (0.3, -0.2, 0.5).
    places_robots : bool
        Whether its start policy puts the robots at ``starts`` (CoppeliaSim without
        ``place_robot`` leaves its robot where it stands).
    steps : int
        Control steps to drive forward.
    close : bool
        Close it at the end (and check that closing twice and stopping after closing
        are safe).
    """
    # -- attributes ----------------------------------------------------------------------
    _require(isinstance(backend.name, str) and bool(backend.name), "name: not a non-empty str")
    _require(isinstance(backend.robot, DiffDriveRobot), "robot: not a DiffDriveRobot")
    _require(
        isinstance(backend.dt, float) and math.isfinite(backend.dt) and backend.dt > 0.0,
        f"dt: {backend.dt!r} is not a finite float > 0",
    )
    _require(isinstance(backend.in_process, bool), "in_process: not a bool")
    most = backend.max_robots
    _require(most is None or (isinstance(most, int) and most >= 1), "max_robots: not None or >= 1")
    starts = np.array([[0.3, -0.2, 0.5]]) if starts is None else np.asarray(starts, float)
    n = len(starts)
    # -- reset -----------------------------------------------------------------------------
    seen = _check_poses("reset()", backend.reset(starts), n)
    _require(backend.n == n, f"n: {backend.n} after a reset with {n} starts")
    _require(backend.time == 0.0, f"time: {backend.time} after a reset, expected 0")
    _check_poses("localize()", backend.localize(), n)
    truth = _check_poses("ground_truth()", backend.ground_truth(), n)
    _require(np.array_equal(backend.localize(), seen), "localize() differs from reset()'s answer")
    if places_robots:
        error = float(np.max(np.abs(truth - starts)))
        _require(error < 1e-6, f"ground_truth() after reset(starts) is {error:g} from the starts")
    keys = _check_extras(backend.extras(), n, None)
    goal = backend.scene_goal()
    _require(goal is None or np.shape(goal) == (n, 3), "scene_goal(): not None or (N, 3)")
    try:
        json.dumps(backend.info())
    except (TypeError, ValueError) as exc:
        raise BackendContractError(f"info(): not JSON-serializable ({exc})") from None
    # -- command and step: forward at a moderate wheel speed -------------------------------
    before = truth.copy()
    backend.command(np.full((n, 2), 0.5 * min(backend.robot.max_wheel_speed, 10.0)))
    for index in range(1, steps + 1):
        backend.step()
        _require(
            math.isclose(backend.time, index * backend.dt, rel_tol=1e-6, abs_tol=1e-9),
            f"time: {backend.time} after {index} steps of {backend.dt} s",
        )
        _check_poses("localize()", backend.localize(), n)
        keys = _check_extras(backend.extras(), n, keys)
    moved = _check_poses("ground_truth()", backend.ground_truth(), n) - before
    heading = np.stack([np.cos(before[:, 2]), np.sin(before[:, 2])], axis=1)
    ahead = np.einsum("ij,ij->i", moved[:, :2], heading)
    _require(
        bool(np.all(ahead > 0.0)), f"equal positive wheel speeds did not drive forward {ahead}"
    )
    # -- wrong shapes are refused ------------------------------------------------------------
    try:
        backend.command(np.zeros((n + 1, 2)))
    except (ValueError, ConfigError):
        pass
    else:
        raise BackendContractError(f"command(): wheels of shape ({n + 1}, 2) accepted for {n}")
    # -- stop: zero wheels ---------------------------------------------------------------------
    backend.stop()
    # -- reset(None): where they stand, time 0 --------------------------------------------------
    here = backend.ground_truth().copy()
    again = _check_poses("reset(None)", backend.reset(None), n)
    _require(backend.time == 0.0, "time: not 0 after reset(None)")
    shift = float(np.max(np.abs(backend.ground_truth()[:, :2] - here[:, :2])))
    _require(shift < 0.01, f"reset(None) moved the robots by {shift:g} m")
    del again
    # -- N handling --------------------------------------------------------------------------
    many = np.column_stack([np.linspace(-1.0, 1.0, 3), np.zeros(3), np.zeros(3)])
    if most is not None and most < 3:
        try:
            backend.reset(many)
        except ConfigError as exc:
            _require("\n" not in str(exc), "reset() with too many robots: a multi-line error")
        else:
            raise BackendContractError(f"reset() accepted 3 starts, max_robots is {most}")
    else:
        _check_poses("reset(3 starts)", backend.reset(many), 3)
        _require(backend.n == 3, f"n: {backend.n} after a reset with 3 starts")
        backend.command(np.zeros((3, 2)))
        backend.step()
        _check_extras(backend.extras(), 3, keys)
    # -- close -------------------------------------------------------------------------------------
    if close:
        backend.close()
        backend.close()
        backend.stop()  # must not raise once closed
