"""The compiled executor's loop (:mod:`posectl.compiled`), imported only where numba is
installed: it imports numba."""

from __future__ import annotations

import functools
import hashlib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from numba import njit
from numba.extending import register_jitable
from numba.np.unsafe.ndarray import to_fixed_tuple as _to_fixed_tuple

from .backends.kinematic import plant_step
from .control.checks import REACHED, RUNNING, progress_start, run_end
from .geometry import distance_m
from .kernels import register_with_numba
from .record.metric_row import metrics_result, metrics_row, metrics_start

__all__ = ["executor", "folded"]

to_fixed_tuple: Any = _to_fixed_tuple  # numba's: (array, compile-time length) -> tuple


def executor(
    kernel: Callable[..., tuple[Any, ...]],
    start_state: tuple[float, ...],
    free: int,
    constants: tuple[float, ...],
    codes: tuple[float, ...],
    resting: tuple[bool, ...],
    stop_mode: int,
) -> Callable[..., None]:
    """The compiled executor of ``kernel``: its state starts at ``start_state``, its
    parameters are ``free`` columns of each robot's row and then ``constants``;
    ``codes``, ``resting`` (per mode: the metric's code, whether the stall clock pauses)
    and ``stop_mode`` (recorded where a run ends unreached) come from its form."""
    register_with_numba()
    kernel = _called(kernel, len(start_state), free + len(constants))
    state_end = 5 + len(start_state)
    sources = _sources()  # a closure value: in numba's cache key, so edits recompile

    @njit(cache=True, nogil=True, error_model="numpy")
    def execute(
        starts: Any, goals: Any, params: Any, settings: Any, out: Any
    ) -> None:  # pragma: no cover - compiled
        if len(sources) == 0:  # never (folded away)
            return
        for i in range(starts.shape[0]):
            x, y, yaw = starts[i, 0], starts[i, 1], starts[i, 2]
            gx, gy, gyaw = goals[i, 0], goals[i, 1], goals[i, 2]
            dt, time_limit = settings[i, 0], settings[i, 1]
            radius, half_track, accel = settings[i, 5], settings[i, 6], settings[i, 7]
            limit, best, since, stall_time = progress_start(
                np.hypot(gx - x, gy - y), settings[i, 2], settings[i, 3], settings[i, 4]
            )
            row: Any = to_fixed_tuple(params[i], free) + constants
            state = start_state
            metrics = metrics_start(0.0)
            wheel_r = wheel_l = 0.0  # the plant's wheels start at rest
            steps = 0
            while True:
                t = steps * dt
                result = kernel(x, y, yaw, gx, gy, gyaw, state, row)
                phi_r, phi_l, mode, done, scale = (
                    result[0],
                    result[1],
                    result[2],
                    result[3],
                    result[4],
                )
                state = result[5:state_end]
                code, best, since, grew = run_end(
                    done, distance_m(gx - x, gy - y), resting[mode], dt * scale, t,
                    time_limit, limit, best, since, stall_time,
                )  # fmt: skip
                if code != RUNNING:  # the end row: nothing commanded
                    last = mode if code == REACHED else stop_mode
                    metrics = metrics_row(metrics, t, x, y, yaw, 0.0, 0.0, codes[last],
                                          radius, half_track)  # fmt: skip
                    break
                metrics = metrics_row(metrics, t, x, y, yaw, phi_r, phi_l, codes[mode],
                                      radius, half_track)  # fmt: skip
                x, y, yaw, wheel_r, wheel_l = plant_step(
                    x, y, yaw, wheel_r, wheel_l, phi_r, phi_l, accel * dt, accel > 0.0,
                    radius, half_track, dt,
                )  # fmt: skip
                steps += 1
            out[i, 0], out[i, 1], out[i, 2] = steps, code, t
            out[i, 3], out[i, 4], out[i, 5] = x, y, yaw
            values = metrics_result(metrics)
            for k in range(len(values)):
                out[i, 6 + k] = values[k]
            out[i, 6 + len(values)] = grew
            out[i, 7 + len(values)], out[i, 8 + len(values)] = best, since

    return _cache_optional(execute)


def _cache_optional(compiled: Callable[..., Any]) -> Callable[..., Any]:
    """``compiled`` (a numba dispatcher with ``cache=True``), called again where writing
    its cache fails (a full disk, a file-size limit): numba adds the compiled code to the
    dispatcher before it saves it to disk (and saves through a temporary file, so no
    half-written cache is left), so the second call runs from memory. Compiled code does
    no I/O: an OSError out of the call is the cache's."""

    @functools.wraps(compiled)
    def call(*args: Any) -> Any:
        try:
            return compiled(*args)
        except OSError:
            return compiled(*args)

    return call


@functools.cache
def _sources() -> str:
    """A hash of posectl's source files: numba's cache checks only the executor's own
    file, and the kernels it compiles in live in others (any edit recompiles)."""
    digest = hashlib.sha256()
    for path in sorted(Path(__file__).parent.rglob("*.py")):
        digest.update(path.read_bytes())
    return digest.hexdigest()


def _called(
    kernel: Callable[..., tuple[Any, ...]], states: int, params: int
) -> Callable[..., tuple[Any, ...]]:
    """``kernel`` as the executor calls it: ``call(x, y, yaw, gx, gy, gyaw, state, row)``
    with ``states`` values in the tuple ``state`` and ``params`` in ``row``.

    The one line of text written here only spells the arguments out
    (``state[0], ..., row[0], ...``): numba inlines no call with unpacked arguments
    (``*state``), and inlined, the constants among them fold into the kernel (the lecture
    law's flags drop the formulation, projection and tolerance not taken; 1.2x the
    robot-steps per second of a call LLVM is left to inline)."""
    spelled = [f"state[{k}]" for k in range(states)] + [f"row[{k}]" for k in range(params)]
    text = (f"def call(x, y, yaw, gx, gy, gyaw, state, row):\n"
            f"    return kernel(x, y, yaw, gx, gy, gyaw, {', '.join(spelled)})\n")  # fmt: skip
    namespace: dict[str, Any] = {"kernel": kernel}
    exec(text, namespace)
    call: Callable[..., tuple[Any, ...]] = namespace["call"]
    register_jitable(inline="always")(call)
    return call


def folded(fold: Callable[..., tuple[Any, ...]]) -> Callable[..., tuple[Any, ...]]:
    """``fold(t, x, y, yaw, phi_r_n, phi_l_n, modes, wheel_radius, half_track)`` (the
    metric row over a trace's rows, :mod:`posectl.record.metric_row`) compiled, cached
    as the executor is."""
    register_with_numba()
    register_jitable(fold)
    sources = _sources()

    @njit(cache=True, nogil=True, error_model="numpy")
    def run(
        t: Any, x: Any, y: Any, yaw: Any, phi_r_n: Any, phi_l_n: Any, modes: Any,
        wheel_radius: float, half_track: float,
    ) -> tuple[Any, ...]:  # fmt: skip
        if len(sources) == 0:  # never (folded away)
            t = t[:0]
        return fold(t, x, y, yaw, phi_r_n, phi_l_n, modes, wheel_radius, half_track)

    return _cache_optional(run)
