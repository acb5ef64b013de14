"""Bench metrics and physical references against hand-worked trajectories."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from posectl.control.lecture import LECTURE_MODES
from posectl.evaluate.bounds import rtr_time, wheel_bound_time
from posectl.evaluate.metrics import (
    control_effort,
    direction_reversals,
    measure_trace,
    regime_switches,
    rms_jerk,
    total_rotation,
)
from posectl.geometry import Pose, wrap_angle
from posectl.record.trace import Trace, path_deviation
from posectl.robot import P3DX, DiffDriveRobot

# Round numbers: v = R (phi_r + phi_l) / 2, omega = R (phi_r - phi_l) / (2 L) = (phi_r - phi_l) / 4.
ROBOT = DiffDriveRobot("test", wheel_radius=0.1, half_track=0.2, max_wheel_speed=20.0)
DT = 0.1


def make_trace(rows: list[tuple[float, float, float, float, float, str]]) -> Trace:
    """A trace from rows (x m, y m, yaw rad, phi_r_n, phi_l_n rad/s, mode), DT apart."""
    trace = Trace()
    for index, (x, y, yaw, phi_r, phi_l, mode) in enumerate(rows):
        trace.append(row(index * DT, Pose(x, y, yaw), phi_r, phi_l, mode))
    return trace


def row(
    t: float, pose: Pose, phi_r: float, phi_l: float, mode: str, **extras: float
) -> dict[str, float]:
    """A trace row at ``pose`` sending (phi_r, phi_l) rad/s in ``mode``."""
    v, omega = ROBOT.forward(phi_r, phi_l)
    return {
        "t": t, "x": pose.x, "y": pose.y, "yaw": pose.yaw, "e_x": 0.0, "e_y": 0.0,
        "e_yaw": 0.0, "v": v, "omega": omega, "phi_r_n": phi_r, "phi_l_n": phi_l,
        "mode": LECTURE_MODES.index(mode), **extras,
    }  # fmt: skip


def straight_line() -> Trace:
    """10 steps at 5 rad/s on both wheels (v = 0.5 m/s) from x = 0, then the stop at x = 0.5."""
    rows = [(0.05 * k, 0.0, 0.0, 5.0, 5.0, "translate") for k in range(10)]
    return make_trace([*rows, (0.5, 0.0, 0.0, 0.0, 0.0, "reached")])


def pure_rotation(start_yaw: float = 3.0) -> Trace:
    """10 steps at +-4 rad/s (omega = 2 rad/s) from ``start_yaw``: 2 rad in all."""
    rows = [(0.0, 0.0, wrap_angle(start_yaw + 0.2 * k), 4.0, -4.0, "rotate") for k in range(10)]
    return make_trace([*rows, (0.0, 0.0, wrap_angle(start_yaw + 2.0), 0.0, 0.0, "reached")])


def test_straight_line_metrics() -> None:
    trace = straight_line()
    assert trace.path_length() == pytest.approx(0.5)
    assert total_rotation(trace) == 0.0
    assert direction_reversals(trace, ROBOT) == 0
    assert regime_switches(trace) == 0
    # 10 held commands of 5^2 + 5^2 rad^2/s^2 for 0.1 s each.
    assert control_effort(trace) == pytest.approx(50.0)
    # v: rest 0, then 0.5 ten times, then 0. Second differences / DT^2: -50 at the
    # first and at the last moving row, 0 between: RMS = sqrt(2 * 50^2 / 10).
    metrics = measure_trace(
        trace, ROBOT, start=Pose(0, 0, 0), goal=Pose(0.5, 0, 0), final=Pose(0.5, 0, 0),
        reason="reached", end_time_s=1.0, steps=10, wheel_speed_rad_s=5.0,
    )  # fmt: skip
    assert metrics.rms_jerk_v_m_s3 == pytest.approx(math.sqrt(500.0))
    assert metrics.rms_jerk_omega_rad_s3 == 0.0
    assert metrics.max_wheel_speed_rad_s == 5.0
    # At full wheel speed along the straight line the run meets both references.
    assert metrics.bound_time_s == pytest.approx(1.0)
    assert metrics.rtr_time_s == pytest.approx(1.0)
    assert metrics.time_over_bound == pytest.approx(1.0)
    assert metrics.position_error_m == 0.0
    assert metrics.reached and metrics.time_to_goal_s == 1.0


def test_pure_rotation_across_the_seam() -> None:
    trace = pure_rotation(start_yaw=3.0)  # passes +-pi on the way
    assert trace.path_length() == 0.0
    assert total_rotation(trace) == pytest.approx(2.0)
    assert direction_reversals(trace, ROBOT) == 0  # v = 0 throughout: no sign at all
    assert regime_switches(trace) == 0
    assert control_effort(trace) == pytest.approx(10 * 32.0 * DT)
    start, goal = Pose(0.0, 0.0, 3.0), Pose(0.0, 0.0, wrap_angle(5.0))
    metrics = measure_trace(
        trace, ROBOT, start=start, goal=goal, final=goal, reason="reached",
        end_time_s=1.0, steps=10, wheel_speed_rad_s=4.0,
    )  # fmt: skip
    # omega: 2 rad/s ten times between rests: -200 rad/s^3 twice over 10 inner samples.
    assert metrics.rms_jerk_omega_rad_s3 == pytest.approx(math.sqrt(8000.0))
    assert metrics.rms_jerk_v_m_s3 == pytest.approx(0.0, abs=1e-9)
    assert metrics.total_rotation_deg == pytest.approx(math.degrees(2.0))
    # Each wheel moves along the chord 2 L sin(1 rad) at most at R * 4 = 0.4 m/s.
    assert metrics.bound_time_s == pytest.approx(2 * 0.2 * math.sin(1.0) / 0.4)
    # Turning in place at full speed: 2 rad at R * 4 / L = 2 rad/s.
    assert metrics.rtr_time_s == pytest.approx(1.0)
    assert metrics.heading_error_deg == pytest.approx(0.0, abs=1e-9)


def test_reversals_and_regime_switches() -> None:
    phi = [3.0, 3.0, 3.0, 0.0, 1e-15, -2.0, -2.0, 2.0, 0.0]
    modes = ["translate", "translate", "rotate", "rotate", "translate", "translate",
             "rotate", "translate", "stop"]  # fmt: skip
    trace = make_trace([(0.0, 0.0, 0.0, p, p, m) for p, m in zip(phi, modes, strict=True)])
    # forward, (stop), backward, forward: two reversals; standing still is not one.
    assert direction_reversals(trace, ROBOT) == 2
    # translate -> rotate -> translate -> rotate -> translate; the final stop is no regime.
    assert regime_switches(trace) == 4


def test_true_pose_columns_win_over_the_localized_ones() -> None:
    trace = Trace(("x_true", "y_true", "yaw_true"))
    # The localization jitters by 1 m; the truth moves 3 m then 4 m.
    trace.append(row(0.0, Pose(1.0, 0.0, 0.0), 0.0, 0.0, "translate",
                     x_true=0.0, y_true=0.0, yaw_true=0.0))  # fmt: skip
    trace.append(row(0.1, Pose(0.0, 0.0, 0.0), 0.0, 0.0, "translate",
                     x_true=3.0, y_true=0.0, yaw_true=0.5))  # fmt: skip
    trace.append(row(0.2, Pose(1.0, 0.0, 0.0), 0.0, 0.0, "translate",
                     x_true=3.0, y_true=4.0, yaw_true=0.0))  # fmt: skip
    assert trace.path_length() == pytest.approx(7.0)
    assert total_rotation(trace) == pytest.approx(1.0)


def test_a_ramp_from_rest_is_jerk_free() -> None:
    # With the rest before it, 0, 0.1, 0.2, 0.3, 0.4 m/s is a straight line: no jerk.
    jerk = rms_jerk(np.array([0.0, 0.1, 0.2, 0.3]), np.array([0.1, 0.2, 0.3, 0.4]))
    assert jerk == pytest.approx(0.0, abs=1e-9)
    # v = t^2 from rest at t = 0 has d2v/dt2 = 2 (the three-point rule is exact on it).
    t = np.linspace(0.1, 0.9, 9)
    assert rms_jerk(t, np.square(t)) == pytest.approx(2.0)


def test_a_run_that_did_not_reach_has_no_time_to_goal() -> None:
    metrics = measure_trace(
        straight_line(), ROBOT, start=Pose(0, 0, 0), goal=Pose(3.0, 0, 0),
        final=Pose(0.5, 0, 0), reason="timeout", end_time_s=1.0, steps=10,
        wheel_speed_rad_s=5.0,
    )  # fmt: skip
    assert not metrics.reached
    assert math.isnan(metrics.time_to_goal_s)
    assert math.isnan(metrics.time_over_bound)
    assert metrics.position_error_m == pytest.approx(2.5)


def test_p3dx_reference_cases_by_hand() -> None:
    speed = P3DX.wheel_radius * 10.0  # m/s at phi_norm = 10 rad/s
    origin = Pose(0.0, 0.0, 0.0)
    forward = Pose(2.0, 0.0, 0.0)
    assert wheel_bound_time(origin, forward, P3DX, 10.0) == pytest.approx(2.0 / speed)
    assert rtr_time(origin, forward, P3DX, 10.0) == pytest.approx(2.0 / speed)
    turn = Pose(0.0, 0.0, math.pi)
    assert wheel_bound_time(origin, turn, P3DX, 10.0) == pytest.approx(2 * 0.1655 / speed)
    assert rtr_time(origin, turn, P3DX, 10.0) == pytest.approx(0.1655 * math.pi / speed)
    # Goal behind, facing the same way: backing straight up beats two half turns.
    behind = Pose(-2.0, 0.0, 0.0)
    assert rtr_time(origin, behind, P3DX, 10.0) == pytest.approx(2.0 / speed)


poses = st.builds(
    Pose,
    st.floats(-50, 50),
    st.floats(-50, 50),
    st.floats(-math.pi, math.pi),
)


@given(poses, poses, st.floats(0.5, 20.0))
def test_the_wheel_bound_never_exceeds_rotate_translate_rotate(
    start: Pose, goal: Pose, wheel_speed: float
) -> None:
    # Rotate-translate-rotate is a feasible plan, so no lower bound may exceed it.
    bound = wheel_bound_time(start, goal, P3DX, wheel_speed)
    assert bound <= rtr_time(start, goal, P3DX, wheel_speed) * (1 + 1e-12) + 1e-12


def test_path_deviation_is_the_hausdorff_distance_of_the_paths() -> None:
    def path(*points: tuple[float, float]) -> Trace:
        return make_trace([(x, y, 0.0, 0.0, 0.0, "translate") for x, y in points])

    straight = path((0.0, 0.0), (1.0, 0.0), (2.0, 0.0))
    shifted = path((0.0, 0.01), (2.0, 0.01))  # 1 cm to the left, other samples
    longer = path((0.0, 0.0), (2.5, 0.0))  # half a metre further
    assert path_deviation(straight, shifted) == pytest.approx(0.01)
    assert path_deviation(straight, longer) == pytest.approx(0.5)  # symmetric: b's far end
    assert path_deviation(longer, straight) == pytest.approx(0.5)
    assert path_deviation(straight, straight) == 0.0
