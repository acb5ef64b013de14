"""The vectorized kinematic engine: every run of a chunk in one compiled loop.

A controller offers its step as an elementwise kernel (:mod:`posectl.kernels`) through
a :class:`KernelForm`; the engine compiles, with numba, one loop over robots in which
each robot runs from its start to its end (goal, diverged, time limit) with its own
gains: the controller's kernel, the kinematic plant's exact arc, the run's progress
check and the streamed bench metrics (:mod:`posectl.sweep.streaming`), all from their
one source, fused so that a robot's state stays in registers. Per-robot values
(gains, tolerances, limits) are arrays of shape (N,); nothing per step is stored, so
memory is a few hundred bytes per run.

The loop's source is generated for the kernel's arity and written, named by a hash of
every kernel's source, under the cache folder (``$POSECTL_CACHE``, else
``~/.cache/posectl``); numba's cache keeps the compiled code beside it, so a process
compiles it once (about 5-10 s) and later processes load it in well under a second. A
changed kernel gets a new file, never stale code.
"""

from __future__ import annotations

import hashlib
import importlib.util
import inspect
import os
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..kernels import KERNELS, jitable, register_with_numba, select

__all__ = ["OUTPUTS", "KernelForm", "compiled_loop", "run_robots"]

OUTPUTS = (
    "steps", "reason", "end_time_s", "x", "y", "yaw",
    "path_length_m", "total_rotation_rad", "max_wheel_speed_rad_s", "direction_reversals",
    "regime_switches", "control_effort_rad2_s", "rms_jerk_v_m_s3", "rms_jerk_omega_rad_s3",
)  # fmt: skip
"""The columns of the loop's output, per robot."""

REASONS = ("", "reached", "timeout", "diverged")
"""End reasons by the loop's code (0: still running, never returned)."""

SETTINGS = ("dt_s", "time_limit_s", "diverge_factor", "stall_time_s", "diverge_margin_m",
            "wheel_radius_m", "half_track_m")  # fmt: skip
"""The per-robot settings of the loop itself, in order."""


@dataclass(frozen=True)
class KernelForm:
    """How the engine calls a controller's step kernel.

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
        regime-switch metric, the ones in ``resting`` pause the stall clock.
    resting : tuple of str
        Regimes in which the progress check does not time a stall (turning on the spot).
    stopped : str
        The regime recorded in the last row of a run that did not reach its goal.
    """

    kernel: Callable[..., tuple[Any, ...]]
    state: tuple[float, ...]
    params: tuple[str, ...]
    extra: int
    modes: tuple[str, ...]
    resting: tuple[str, ...] = ("rotate",)
    stopped: str = "stop"


@jitable
def wrap_kernel(angle: Any) -> Any:
    """:func:`posectl.geometry.wrap_angle` as a kernel: to (-pi, pi], -pi to +pi."""
    wrapped = np.fmod(angle + np.pi, 2.0 * np.pi)
    wrapped = select(wrapped <= 0.0, wrapped + 2.0 * np.pi, wrapped)
    return wrapped - np.pi


@jitable
def arc_step(
    x: Any, y: Any, yaw: Any, phi_r: Any, phi_l: Any, wheel_radius: Any, half_track: Any,
    dt: Any,
) -> tuple[Any, Any, Any]:  # fmt: skip
    """The kinematic backend's step as a kernel: wheel speeds (rad/s) held for ``dt``
    seconds, the exact arc (:func:`posectl.backends.kinematic.integrate_arc`)."""
    v = wheel_radius * (phi_r + phi_l) / 2.0
    omega = wheel_radius * (phi_r - phi_l) / (2.0 * half_track)
    half_turn = 0.5 * omega * dt
    turning = half_turn != 0.0
    sinc = select(turning, np.sin(half_turn) / select(turning, half_turn, 1.0), 1.0)
    chord = v * dt * sinc
    mid_yaw = yaw + half_turn
    return (
        x + chord * np.cos(mid_yaw),
        y + chord * np.sin(mid_yaw),
        wrap_kernel(yaw + 2.0 * half_turn),
    )


@jitable
def progress_step(
    best: Any, since: Any, law_dt: Any, distance: Any, resting: Any, limit: Any,
    factor: Any, stall: Any,
) -> tuple[Any, Any, Any]:  # fmt: skip
    """:class:`posectl.control.checks.ProgressChecker.update` as a kernel: the new best
    distance (m), the stall clock (s) and whether the run diverged."""
    enabled = factor > 0.0
    over = enabled & (distance > limit)
    counting = enabled & np.logical_not(over) & np.logical_not(resting)
    improved = counting & (distance < best - np.maximum(1e-4, 1e-3 * best))
    best = select(improved, distance, best)
    since = select(improved, 0.0, select(counting, since + law_dt, since))
    stalled = counting & np.logical_not(improved) & (stall > 0.0) & (stall <= since + 1e-9)
    return best, since, over | stalled


_TEMPLATE = '''"""Generated by posectl.sweep.vector: do not edit (a new file is written when a
kernel's source changes)."""
import numpy as np
from numba import njit

from posectl.kernels import register_with_numba
from posectl.sweep.streaming import metrics_result, metrics_row, metrics_start
from posectl.sweep.vector import arc_step, progress_step
from {module} import {name} as KERNEL

register_with_numba()

MODE_CODES = np.array({mode_codes})  # per regime index: 1 translate, 2 rotate, 0 other
RESTING = np.array({resting})
REACHED_MODE = {reached_mode}
STOPPED_MODE = {stopped_mode}


@njit(cache=True, nogil=True)
def run(starts, goals, params, settings, out):
    for i in range(starts.shape[0]):
        x, y, yaw = starts[i, 0], starts[i, 1], starts[i, 2]
        gx, gy, gyaw = goals[i, 0], goals[i, 1], goals[i, 2]
        dt, time_limit, factor, stall, margin, radius, half = (
            settings[i, 0], settings[i, 1], settings[i, 2], settings[i, 3], settings[i, 4],
            settings[i, 5], settings[i, 6])
{unpack_params}
{init_state}
        metrics = metrics_start(0.0)
        start_distance = np.hypot(gx - x, gy - y)
        limit = factor * start_distance + margin
        best = start_distance
        since = 0.0
        steps = 0
        reason = 0
        t = 0.0
        while True:
            t = steps * dt
            phi_r, phi_l, mode, done, scale, {state_out}{extra_out} = KERNEL(
                x, y, yaw, gx, gy, gyaw, {state_in}{params_in})
            if done:
                reason = 1
            else:
                best, since, diverged = progress_step(
                    best, since, dt * scale, np.hypot(gx - x, gy - y), RESTING[mode], limit,
                    factor, stall)
                if diverged:
                    reason = 3
                elif t >= time_limit - 1e-9:
                    reason = 2
            if reason != 0:
                last = REACHED_MODE if reason == 1 else STOPPED_MODE
                metrics = metrics_row(metrics, t, x, y, yaw, 0.0, 0.0, MODE_CODES[last],
                                      radius, half)
                break
            metrics = metrics_row(metrics, t, x, y, yaw, phi_r, phi_l, MODE_CODES[mode],
                                  radius, half)
            x, y, yaw = arc_step(x, y, yaw, phi_r, phi_l, radius, half, dt)
            steps += 1
        result = metrics_result(metrics)
        out[i, 0] = steps
        out[i, 1] = reason
        out[i, 2] = steps * dt
        out[i, 3] = x
        out[i, 4] = y
        out[i, 5] = yaw
        for k in range(8):
            out[i, 6 + k] = result[k]
'''


def _cache_dir() -> Path:
    root = os.environ.get("POSECTL_CACHE") or str(Path.home() / ".cache" / "posectl")
    return Path(root) / "engine"


def _fingerprint(form: KernelForm) -> str:
    """A hash of every kernel's source and the form: the generated file's name."""
    digest = hashlib.sha256()
    for function in KERNELS:
        try:
            digest.update(inspect.getsource(function).encode())
        except (OSError, TypeError):
            digest.update(function.__qualname__.encode())
    digest.update(repr((form.kernel.__module__, form.kernel.__qualname__, form.state,
                        form.params, form.extra, form.modes, form.resting, form.stopped,
                        sys.version_info[:2])).encode())  # fmt: skip
    return digest.hexdigest()[:16]


def _source(form: KernelForm) -> str:
    codes = [{"translate": 1.0, "rotate": 2.0}.get(mode, 0.0) for mode in form.modes]
    resting = [mode in form.resting for mode in form.modes]
    states = [f"s{k}" for k in range(len(form.state))]
    params = [f"p{k}" for k in range(len(form.params))]
    extras = [f"e{k}" for k in range(form.extra)]
    indent = " " * 8
    unpack = "\n".join(f"{indent}p{k} = params[i, {k}]" for k in range(len(params))) or ""
    init = "\n".join(f"{indent}s{k} = {value!r}" for k, value in enumerate(form.state)) or ""
    return _TEMPLATE.format(
        module=form.kernel.__module__,
        name=form.kernel.__name__,
        mode_codes=repr(codes),
        resting=repr(resting),
        reached_mode=form.modes.index("reached"),
        stopped_mode=form.modes.index(form.stopped),
        unpack_params=unpack,
        init_state=init,
        state_out="".join(f"{s}, " for s in states),
        extra_out=", ".join(extras) if extras else "_unused",
        state_in="".join(f"{s}, " for s in states),
        params_in=", ".join(params),
    )


_LOADED: dict[str, ModuleType] = {}


def compiled_loop(form: KernelForm) -> Callable[..., None]:
    """The compiled loop for ``form`` (generated, cached on disk and in this process)."""
    key = _fingerprint(form)
    if key not in _LOADED:
        register_with_numba()
        folder = _cache_dir()
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / f"engine_{key}.py"
        if not path.exists():
            partial = path.with_suffix(f".{os.getpid()}.tmp")
            partial.write_text(_source(form), encoding="utf-8")
            partial.replace(path)  # atomic: workers compiling at once see a whole file
        spec = importlib.util.spec_from_file_location(f"posectl_engine_{key}", path)
        assert spec is not None and spec.loader is not None
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        _LOADED[key] = module
    run: Callable[..., None] = _LOADED[key].run
    return run


def run_robots(
    form: KernelForm,
    starts: NDArray[np.float64],
    goals: NDArray[np.float64],
    params: NDArray[np.float64],
    settings: NDArray[np.float64],
) -> NDArray[np.float64]:
    """Run N robots to their ends; (N, len(OUTPUTS)) results.

    Parameters
    ----------
    form : KernelForm
        The controller.
    starts, goals : ndarray, shape (N, 3)
        Poses, m, m, rad.
    params : ndarray, shape (N, len(form.params))
        Each robot's parameters, in ``form.params`` order.
    settings : ndarray, shape (N, len(SETTINGS))
        Each robot's loop settings, in :data:`SETTINGS` order.
    """
    out = np.zeros((len(starts), len(OUTPUTS)))
    compiled_loop(form)(
        np.ascontiguousarray(starts, dtype=float),
        np.ascontiguousarray(goals, dtype=float),
        np.ascontiguousarray(params, dtype=float).reshape(len(starts), len(form.params)),
        np.ascontiguousarray(settings, dtype=float),
        out,
    )
    return out


def columns_of(names: Sequence[str], table: NDArray[np.float64]) -> dict[str, NDArray[np.float64]]:
    """``{name: column}`` of a ``run_robots`` result."""
    return {name: table[:, k] for k, name in enumerate(names)}
