"""The streamed metrics (posectl.sweep.streaming) equal the bench's trace metrics, on
arrays and compiled by numba."""

from __future__ import annotations

import numpy as np
import pytest

from posectl import load_config, run
from posectl.bench import resolve_suite
from posectl.bench.execute import case_config
from posectl.bench.metrics import (
    control_effort,
    direction_reversals,
    regime_switches,
    rms_jerk,
    total_rotation,
)
from posectl.record.trace import Trace
from posectl.robot import DiffDriveRobot
from posectl.sweep.streaming import (
    MODE_OTHER,
    MODE_ROTATE,
    MODE_TRANSLATE,
    metrics_result,
    metrics_row,
    metrics_start,
)

MODES = {"translate": MODE_TRANSLATE, "rotate": MODE_ROTATE}


def _expected(trace: Trace, robot: DiffDriveRobot) -> list[float]:
    v, omega = trace.sent_velocity(robot)
    return [
        trace.path_length(), total_rotation(trace), trace.max_wheel_speed(),
        direction_reversals(trace, robot), regime_switches(trace), control_effort(trace),
        rms_jerk(trace["t"], v), rms_jerk(trace["t"], omega),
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
