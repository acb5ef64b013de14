"""The metric row (posectl.record.metric_row), folded over a trace in Python and
compiled by numba, equals the metrics' definitions (docs/bench.md) written on the
whole trace with NumPy."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from posectl import load_config, run
from posectl.bench import resolve_suite
from posectl.evaluate.runs import case_config
from posectl.record.metric_row import (
    MODE_OTHER,
    MODE_ROTATE,
    MODE_TRANSLATE,
    REVERSAL_SPEED_M_S,
    metrics_result,
    metrics_row,
    metrics_start,
)
from posectl.record.trace import Trace
from posectl.robot import DiffDriveRobot

MODES = {"translate": MODE_TRANSLATE, "rotate": MODE_ROTATE}


def _rms_jerk(t: np.ndarray, values: np.ndarray) -> float:  # type: ignore[type-arg]
    if len(t) < 2:
        return 0.0
    times = np.concatenate([[t[0] - (t[1] - t[0])], t])
    x = np.concatenate([[0.0], values])
    h = np.diff(times)
    second = 2.0 * (np.diff(x[1:]) / h[1:] - np.diff(x[:-1]) / h[:-1]) / (h[1:] + h[:-1])
    return float(np.sqrt(np.mean(second**2)))


def _expected(trace: Trace, robot: DiffDriveRobot) -> list[float]:
    """Each metric as docs/bench.md defines it, on the whole trace."""
    v, omega = trace.sent_velocity(robot)
    x, y, yaw = trace.true_pose()
    turns = np.mod(np.diff(yaw) + np.pi, 2.0 * np.pi) - np.pi
    signs = np.sign(v[np.abs(v) > REVERSAL_SPEED_M_S])
    regimes = [m for m in trace.modes() if m in ("translate", "rotate")]
    squares = trace["phi_r_n"] ** 2 + trace["phi_l_n"] ** 2
    return [
        float(np.sum(np.hypot(np.diff(x), np.diff(y)))), float(np.sum(np.abs(turns))),
        trace.max_wheel_speed(), int(np.count_nonzero(np.diff(signs))),
        sum(a != b for a, b in itertools.pairwise(regimes)),
        float(np.sum(squares[:-1] * np.diff(trace["t"]))),
        _rms_jerk(trace["t"], v), _rms_jerk(trace["t"], omega),
    ]  # fmt: skip


def _streamed(trace: Trace, robot: DiffDriveRobot, step: object) -> list[float]:
    x, y, yaw = trace.true_pose()
    modes = [MODES.get(m, MODE_OTHER) for m in trace.modes()]
    state = metrics_start(0.0)
    for k in range(len(trace)):
        state = step(state, float(trace["t"][k]), float(x[k]), float(y[k]), float(yaw[k]),  # type: ignore[operator]
                     float(trace["phi_r_n"][k]), float(trace["phi_l_n"][k]), modes[k],
                     robot.wheel_radius, robot.half_track)  # fmt: skip
    return [float(value) for value in metrics_result(state)]


@pytest.fixture(scope="module")
def traces() -> list[tuple[Trace, DiffDriveRobot]]:
    base = load_config(overrides={"run": {"backend": "kinematic"}})
    cases = resolve_suite("reference").cases[:8] + resolve_suite("random:4:5").cases
    out = []
    for case in cases:
        result = run(case_config(base, case))
        out.append((result.trace, result.robot))
    return out


def test_streamed_metrics_equal_the_trace_metrics(
    traces: list[tuple[Trace, DiffDriveRobot]],
) -> None:
    for trace, robot in traces:
        assert np.allclose(_streamed(trace, robot, metrics_row), _expected(trace, robot),
                           rtol=1e-12, atol=1e-12)  # fmt: skip


def test_compiled_streamed_metrics_equal_the_trace_metrics(
    traces: list[tuple[Trace, DiffDriveRobot]],
) -> None:
    import numba

    from posectl.kernels import register_with_numba

    register_with_numba()
    step = numba.njit(
        lambda s, t, x, y, yaw, right, left, m, wr, ht: metrics_row(
            s, t, x, y, yaw, right, left, m, wr, ht
        )
    )
    for trace, robot in traces:
        assert np.allclose(_streamed(trace, robot, step), _expected(trace, robot),
                           rtol=1e-12, atol=1e-12)  # fmt: skip
