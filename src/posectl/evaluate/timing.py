"""Compute time per control step, measured around any backend.

The loop reads the simulator (localize, time, ground truth, extras), runs the
controller and its end checks, then commands the wheels. :class:`TimedBackend`
wraps a backend and clocks, at each ``command``, the time since the last call into
the backend returned: that interval is the control step's own computation, with
the simulator's time left out, whatever the simulator is.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from typing import Any, TypeVar

from ..backends.base import Backend, FloatArray

__all__ = ["TimedBackend"]

_T = TypeVar("_T")


class TimedBackend(Backend):
    """A backend that forwards every call to ``inner`` and clocks the control steps.

    Parameters
    ----------
    inner : Backend
        The simulator; closing this closes it.
    """

    def __init__(self, inner: Backend) -> None:
        self.inner = inner
        self.name = inner.name
        self.robot = inner.robot
        self.dt = inner.dt
        self.in_process = inner.in_process
        self.max_robots = inner.max_robots
        self.wheel_accel_limit_rad_s2 = inner.wheel_accel_limit_rad_s2
        self.response_lag_s = inner.response_lag_s
        self._mark = time.perf_counter()
        self._total = 0.0
        self._count = 0

    def _marked(self, value: _T) -> _T:
        """Note that the backend answered just now; pass its answer on."""
        self._mark = time.perf_counter()
        return value

    @property
    def compute_time_us(self) -> float:
        """Mean time per commanded step spent outside the backend, microseconds (NaN
        before the first step)."""
        return 1e6 * self._total / self._count if self._count else math.nan

    @property
    def n(self) -> int:
        return self.inner.n

    def reset(self, starts: FloatArray | None) -> FloatArray:
        self._total, self._count = 0.0, 0
        pose = self.inner.reset(starts)
        # A backend may measure its robot from the scene when it resets.
        self.robot = self.inner.robot
        return self._marked(pose)

    def localize(self) -> FloatArray:
        return self._marked(self.inner.localize())

    def ground_truth(self) -> FloatArray:
        return self._marked(self.inner.ground_truth())

    def command(self, wheels: FloatArray) -> None:
        self._total += time.perf_counter() - self._mark
        self._count += 1
        self.inner.command(wheels)
        self._mark = time.perf_counter()

    def step(self) -> None:
        self.inner.step()
        self._mark = time.perf_counter()

    @property
    def time(self) -> float:
        return self._marked(self.inner.time)

    def scene_goal(self) -> FloatArray | None:
        return self._marked(self.inner.scene_goal())

    def extras(self) -> Mapping[str, FloatArray]:
        return self._marked(self.inner.extras())

    def info(self) -> dict[str, Any]:
        return self.inner.info()

    def pace(self, wall_start: float) -> None:
        self.inner.pace(wall_start)

    def stop(self) -> None:
        self.inner.stop()

    def close(self) -> None:
        self.inner.close()
