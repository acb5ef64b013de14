"""The pose control law, both velocity generators, normalization and the end checks,
each against hand-worked numbers and as properties over random inputs."""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from posectl.control import (
    GoalChecker,
    InverseKinematicsGenerator,
    LatchedTolerance,
    LectureController,
    PoseControlLaw,
    ProgressChecker,
    PseudoInverseGenerator,
    SquareTolerance,
    stability_warnings,
    wheel_jacobian,
)
from posectl.control import normalize as normalize3
from posectl.control import pose_error as pose_error_kernel
from posectl.control.contract import Command
from posectl.control.generator import jacobian_pinv
from posectl.geometry import Pose
from posectl.robot import P3DX, DiffDriveRobot

R, L = P3DX.wheel_radius, P3DX.half_track
finite = st.floats(min_value=-100, max_value=100, allow_nan=False, allow_infinity=False)
angles = st.floats(min_value=-10, max_value=10, allow_nan=False)


# -- the kernels seen one robot at a time, as the hand-worked numbers are -------------


class Error(NamedTuple):
    e_x: float
    e_y: float
    e_yaw: float
    theta: float

    @property
    def distance(self) -> float:
        return math.hypot(self.e_x, self.e_y)


class Task(NamedTuple):
    xc_dot: float
    yc_dot: float
    yawc_dot: float


class Wheels(NamedTuple):
    phi_r: float
    phi_l: float
    v: float
    omega: float


def pose_error(pose: Pose, goal: Pose) -> Error:
    values = pose_error_kernel(pose.x, pose.y, pose.yaw, goal.x, goal.y, goal.yaw)
    return Error(*(float(v) for v in values))


def TaskVelocity(xc: float, yc: float, yawc: float) -> Task:
    return Task(xc, yc, yawc)


def command(law: PoseControlLaw, error: Error, yaw: float, inside: bool) -> Task:
    return Task(*(float(v) for v in law(*error, yaw, inside)))


def generate(
    generator: PseudoInverseGenerator | InverseKinematicsGenerator, task: Task, angle: float
) -> Wheels:
    return Wheels(*(float(v) for v in generator(*task, np.cos(angle), np.sin(angle))))


def normalize(phi_r: float, phi_l: float, phi_norm: float) -> tuple[float, float]:
    phi_rn, phi_ln, _ = normalize3(phi_r, phi_l, phi_norm)
    return float(phi_rn), float(phi_ln)


def PoseController(robot: DiffDriveRobot, **settings: Any) -> LectureController:
    return LectureController.from_settings(robot, **settings)


def step_one(controller: LectureController, pose: Pose, goal: Pose) -> Command:
    controller.reset(goal.as_row())
    return controller.step(pose.as_row(), goal.as_row())


class Checker:
    """The progress checker for one robot, answering with its sentence or None."""

    def __init__(self, checker: ProgressChecker) -> None:
        self.checker = checker
        self.state = checker.reset(np.array([0.0]))

    def reset(self, start_distance: float) -> None:
        self.state = self.checker.reset(np.array([start_distance]))

    def update(self, dt: float, error: Error, inside: bool) -> str | None:
        distance = np.array([error.distance])
        grew, stalled = self.checker.update(self.state, dt, distance, np.array([inside]))
        if not (grew[0] or stalled[0]):
            return None
        return self.checker.why(self.state, bool(grew[0]), error.distance, 0)


# -- errors and the law ---------------------------------------------------------------


def test_errors_and_bearing_hand_worked() -> None:
    error = pose_error(Pose(0.0, 0.0, 0.0), Pose.from_deg(2.0, 1.0, 90.0))
    assert (error.e_x, error.e_y) == (2.0, 1.0)
    assert error.e_yaw == pytest.approx(math.pi / 2)
    assert error.theta == pytest.approx(math.atan2(1.0, 2.0))  # 0.46365 rad
    assert error.distance == pytest.approx(math.sqrt(5.0))


@pytest.mark.parametrize(
    ("goal", "theta_deg"),
    [((0.0, 1.0), 90.0), ((0.0, -1.0), -90.0), ((-1.0, 0.0), 180.0), ((-1.0, -1.0), -135.0)],
)
def test_bearing_uses_both_arguments(goal: tuple[float, float], theta_deg: float) -> None:
    # tg^-1(e_y/e_x) alone would divide by zero at e_x = 0 and lose the quadrant.
    error = pose_error(Pose(0.0, 0.0, 0.0), Pose(goal[0], goal[1], 0.0))
    assert math.degrees(error.theta) == pytest.approx(theta_deg)


def test_heading_error_wraps_across_the_seam() -> None:
    error = pose_error(Pose.from_deg(0, 0, 170), Pose.from_deg(0, 0, -170))
    assert math.degrees(error.e_yaw) == pytest.approx(20.0)


def test_law_outside_the_tolerance() -> None:
    law = PoseControlLaw(k1=0.5, k2=0.8, k3=1.5)
    error = pose_error(Pose(0.0, 0.0, 0.0), Pose.from_deg(2.0, 1.0, 90.0))
    task = command(law, error, yaw=0.0, inside=False)
    assert task.xc_dot == pytest.approx(1.0)  # K1 e_x
    assert task.yc_dot == pytest.approx(0.8)  # K2 e_y
    assert task.yawc_dot == pytest.approx(math.atan2(1.0, 2.0))  # theta - yaw, no gain


def test_law_bearing_error_is_wrapped() -> None:
    law = PoseControlLaw(0.5, 0.5, 1.0)
    # Robot faces +170 deg, goal straight behind-left at bearing -170 deg: turn +20 deg.
    error = pose_error(Pose.from_deg(0, 0, 170), Pose(-1.0, -math.tan(math.radians(10)), 0.0))
    task = command(law, error, yaw=math.radians(170), inside=False)
    assert math.degrees(task.yawc_dot) == pytest.approx(20.0)


def test_law_inside_the_tolerance() -> None:
    law = PoseControlLaw(k1=0.5, k2=0.5, k3=1.5)
    error = pose_error(Pose(0.0, 0.0, 0.0), Pose.from_deg(0.01, 0.0, 90.0))
    task = command(law, error, yaw=0.0, inside=True)
    assert (task.xc_dot, task.yc_dot) == (0.0, 0.0)
    assert task.yawc_dot == pytest.approx(1.5 * math.pi / 2)  # K3 e_yaw


# -- tolerance policies ---------------------------------------------------------------


class Region:
    """A tolerance policy for one robot, with its state kept here (False at a reset)."""

    def __init__(self, policy: SquareTolerance | LatchedTolerance) -> None:
        self.policy, self.state = policy, np.array([False])

    def inside(self, error: Error) -> bool:
        self.state = self.policy.inside(np.array([error.e_x]), np.array([error.e_y]), self.state)
        return bool(self.state[0])

    def reset(self) -> None:
        self.state = np.array([False])


def _err(e_x: float, e_y: float) -> Error:
    return pose_error(Pose(0.0, 0.0, 0.0), Pose(e_x, e_y, 0.0))


def test_square_tolerance_is_the_handouts_square() -> None:
    square = Region(SquareTolerance(0.02))
    assert square.inside(_err(0.02, -0.02))
    assert not square.inside(_err(0.0201, 0.0))
    assert not square.inside(_err(0.0, -0.03))


def test_latched_tolerance_holds_until_the_band_is_left() -> None:
    latched = Region(LatchedTolerance(0.02, hysteresis=0.01))
    assert not latched.inside(_err(0.025, 0.0))  # not yet entered
    assert latched.inside(_err(0.019, 0.0))  # entered
    assert latched.inside(_err(0.029, 0.0))  # drifted out, within band
    assert not latched.inside(_err(0.031, 0.0))  # left the band
    assert not latched.inside(_err(0.025, 0.0))  # must re-enter the square
    latched.inside(_err(0.0, 0.0))
    latched.reset()
    assert not latched.inside(_err(0.025, 0.0))


# -- velocity generators --------------------------------------------------------------


def test_formulation_1_hand_worked_straight() -> None:
    # theta = 0, commanded 1 m/s along x: both wheels 1/R = 10.2564 rad/s.
    wheels = generate(PseudoInverseGenerator(P3DX), TaskVelocity(1.0, 0.0, 0.0), 0.0)
    assert (wheels.phi_r, wheels.phi_l) == pytest.approx((1 / R, 1 / R))
    assert (wheels.v, wheels.omega) == pytest.approx((1.0, 0.0))


def test_formulation_1_hand_worked_turning() -> None:
    # theta = 90 deg, yc_dot = 0.5 m/s and yawc_dot = 1 rad/s:
    # phi_r = (0.5 + 0.1655)/0.0975 = 6.8256, phi_l = (0.5 - 0.1655)/0.0975 = 3.4308.
    wheels = generate(PseudoInverseGenerator(P3DX), TaskVelocity(0.0, 0.5, 1.0), math.pi / 2)
    assert (wheels.phi_r, wheels.phi_l) == pytest.approx((6.825641025641026, 3.430769230769231))


def test_pseudo_inverse_keeps_only_the_component_along_the_angle() -> None:
    # A command across the robot cannot be followed; the least-squares answer drops it.
    wheels = generate(PseudoInverseGenerator(P3DX), TaskVelocity(1.0, 1.0, 0.0), 0.0)
    assert (wheels.phi_r, wheels.phi_l) == pytest.approx((1 / R, 1 / R))


def test_first_step_of_the_default_run_hand_worked() -> None:
    # Start (0,0,0), goal (2,1,90 deg), K1=K2=0.5: xc=1, yc=0.5, yawc=theta=0.46365;
    # v = cos(theta) + 0.5 sin(theta) = 1.11803, omega = 0.46365,
    # phi_r = (v + L omega)/R = 12.2540, phi_l = 10.6800; normalized to 10 -> phi_l 8.71550.
    controller = PoseController(
        P3DX, k1=0.5, k2=0.5, k3=1.5, e_tol=0.02, yaw_tol=math.radians(1), phi_norm=10.0
    )
    step = step_one(controller, Pose(0.0, 0.0, 0.0), Pose.from_deg(2.0, 1.0, 90.0))
    assert controller.modes[step.mode[0]] == "translate"
    assert step.columns["v_gen"][0] == pytest.approx(1.118033988749895)
    assert (step.columns["phi_r"][0], step.columns["phi_l"][0]) == pytest.approx(
        (12.254027364507984, 10.6800031739514)
    )
    assert tuple(step.wheels[0]) == pytest.approx((10.0, 8.71550458984977))


@given(finite, finite, finite, angles)
def test_the_two_formulations_agree(xc: float, yc: float, yawc: float, angle: float) -> None:
    task = TaskVelocity(xc, yc, yawc)
    one = generate(PseudoInverseGenerator(P3DX), task, angle)
    two = generate(InverseKinematicsGenerator(P3DX), task, angle)
    assert one.phi_r == pytest.approx(two.phi_r, abs=1e-9)
    assert one.phi_l == pytest.approx(two.phi_l, abs=1e-9)
    assert one.v == pytest.approx(two.v, abs=1e-9)
    assert one.omega == pytest.approx(two.omega, abs=1e-9)


@given(
    angles,
    st.floats(min_value=0.01, max_value=1.0),
    st.floats(min_value=0.05, max_value=1.0),
)
def test_pseudo_inverse_factors_as_ik_times_g_transpose(
    angle: float, r: float, half: float
) -> None:
    robot = DiffDriveRobot("any", r, half, 10.0)
    g = np.array([[math.cos(angle), 0.0], [math.sin(angle), 0.0], [0.0, 1.0]])
    expected = np.linalg.inv(robot.forward_matrix()) @ g.T  # M^-1 G^+
    assert np.linalg.pinv(wheel_jacobian(robot, angle)) == pytest.approx(expected, abs=1e-9)


# -- normalization --------------------------------------------------------------------


def test_normalize_hand_worked() -> None:
    assert normalize(5.0, 3.0, 10.0) == (5.0, 3.0)  # under the limit: passed through
    assert normalize(20.0, 10.0, 10.0) == pytest.approx((10.0, 5.0))
    # The reverse wheel is the fast one: the handout's max(phi_r, phi_l) would miss it.
    assert normalize(2.0, -20.0, 10.0) == pytest.approx((1.0, -10.0))


@given(finite, finite, st.floats(min_value=0.1, max_value=50))
def test_normalize_bounds_and_keeps_the_ratio(phi_r: float, phi_l: float, phi_norm: float) -> None:
    phi_rn, phi_ln = normalize(phi_r, phi_l, phi_norm)
    assert max(abs(phi_rn), abs(phi_ln)) <= phi_norm
    # One factor for both wheels: the ratio (the path's curvature) is kept.
    assert phi_rn * phi_l == pytest.approx(phi_ln * phi_r, rel=1e-9, abs=1e-9)
    if max(abs(phi_r), abs(phi_l)) <= phi_norm:
        assert (phi_rn, phi_ln) == (phi_r, phi_l)
    else:
        assert max(abs(phi_rn), abs(phi_ln)) == phi_norm


# -- end checks ---------------------------------------------------------------------


def test_goal_checker_needs_position_and_heading() -> None:
    checker = GoalChecker(yaw_tol=math.radians(1.0))
    near = pose_error(Pose(0.0, 0.0, 0.0), Pose.from_deg(0.0, 0.0, 0.9))
    far_heading = pose_error(Pose(0.0, 0.0, 0.0), Pose.from_deg(0.0, 0.0, 5.0))
    assert checker.reached(near.e_yaw, inside=True)
    assert not checker.reached(near.e_yaw, inside=False)  # heading alone is not the goal
    assert not checker.reached(far_heading.e_yaw, inside=True)  # position alone is not either


def test_progress_checker_sees_runaway_and_stall() -> None:
    checker = Checker(ProgressChecker(diverge_factor=3.0, stall_time=2.0))
    checker.reset(start_distance=1.0)
    goal = Pose(0.0, 0.0, 0.0)
    assert checker.update(0.05, pose_error(Pose(0.9, 0.0, 0.0), goal), inside=False) is None
    why = checker.update(0.05, pose_error(Pose(4.5, 0.0, 0.0), goal), inside=False)
    assert why is not None and "grew past 4.00 m" in why
    checker.reset(start_distance=1.0)
    at_one = pose_error(Pose(1.0, 0.0, 0.0), goal)  # an orbit: the distance stays 1 m
    results = [checker.update(0.05, at_one, inside=False) for _ in range(40)]
    assert results[:39] == [None] * 39
    assert results[-1] is not None and "no progress for 2.0 s of the law's time" in results[-1]


def test_normalization_factor_of_a_step() -> None:
    controller = PoseController(
        P3DX, k1=0.5, k2=0.5, k3=1.5, e_tol=0.02, yaw_tol=math.radians(1), phi_norm=10.0
    )
    step = step_one(controller, Pose(0.0, 0.0, 0.0), Pose.from_deg(2.0, 1.0, 90.0))
    assert step.time_scale[0] == pytest.approx(10.0 / 12.254027364507984)
    slow = step_one(controller, Pose(0.0, 0.0, 0.0), Pose.from_deg(0.1, 0.0, 0.0))
    assert slow.time_scale[0] == 1.0


def test_progress_checker_ignores_the_rotate_regime() -> None:
    checker = Checker(ProgressChecker(diverge_factor=3.0, stall_time=1.0))
    checker.reset(start_distance=0.01)
    error = pose_error(Pose(0.01, 0.0, 0.0), Pose(0.0, 0.0, 0.0))
    assert all(checker.update(0.05, error, inside=True) is None for _ in range(100))


def test_controller_stops_when_reached_and_rejects_unknown_names() -> None:
    controller = PoseController(
        P3DX, k1=0.5, k2=0.5, k3=1.5, e_tol=0.02, yaw_tol=math.radians(1), phi_norm=10.0
    )
    step = step_one(controller, Pose(0.01, 0.0, 0.0), Pose.from_deg(0.0, 0.0, 0.5))
    assert step.done[0] and tuple(step.wheels[0]) == (0.0, 0.0)
    with pytest.raises(ValueError, match="formulation"):
        PoseController(P3DX, k1=1, k2=1, k3=1, e_tol=1, yaw_tol=1, phi_norm=1, formulation="x")


def test_stability_warnings_say_why() -> None:
    assert stability_warnings(0.5, 0.9, 1.5, 0.05, "bearing") == []
    spiral = stability_warnings(1.2, 0.5, 1.5, 0.05, "bearing")
    assert len(spiral) == 1 and "spirals" in spiral[0] and "1.2" in spiral[0]
    orbit = stability_warnings(0.5, 2.0, 1.5, 0.05, "bearing")
    assert len(orbit) == 1 and "orbits" in orbit[0]
    assert stability_warnings(3.0, 3.0, 1.5, 0.05, "heading") == []  # stable at any gain
    overshoot = stability_warnings(0.5, 0.5, 25.0, 0.05, "bearing")
    assert len(overshoot) == 1 and "k3 * dt" in overshoot[0]


# -- N robots at once ------------------------------------------------------------------


def test_the_closed_form_pseudo_inverse_is_numpys_on_the_whole_stack() -> None:
    rng = np.random.default_rng(9)
    angles = rng.uniform(-10.0, 10.0, 2000)
    for robot in (P3DX, DiffDriveRobot("any", 0.03, 0.4, 10.0)):
        stack = wheel_jacobian(robot, angles)
        assert stack.shape == (2000, 3, 2)
        entries = jacobian_pinv(angles, robot.wheel_radius, robot.half_track)
        closed = np.stack(np.broadcast_arrays(*entries), axis=-1).reshape(2000, 2, 3)
        np.testing.assert_allclose(closed, np.linalg.pinv(stack), rtol=0.0, atol=1e-12)


@pytest.mark.parametrize("formulation", ["pinv", "ik"])
@pytest.mark.parametrize("tolerance", ["latched", "square"])
def test_a_batch_step_is_the_single_steps_side_by_side(formulation: str, tolerance: str) -> None:
    rng = np.random.default_rng(3)
    poses = np.column_stack(
        [rng.uniform(-1, 1, 64), rng.uniform(-1, 1, 64), rng.uniform(-3, 3, 64)]
    )
    goals = poses + rng.normal(0.0, 0.02, (64, 3)) * np.array([1.0, 1.0, 50.0])
    settings = dict(k1=0.5, k2=0.5, k3=1.5, e_tol=0.02, yaw_tol=math.radians(1), phi_norm=10.0,
                    formulation=formulation, tolerance=tolerance, hysteresis=0.01)  # fmt: skip
    batch = PoseController(P3DX, **settings)
    batch.reset(goals)
    together = batch.step(poses, goals)
    for index in range(64):
        alone = step_one(PoseController(P3DX, **settings), Pose.from_row(poses[index]),
                         Pose.from_row(goals[index]))  # fmt: skip
        assert np.array_equal(alone.wheels[0], together.wheels[index])
        assert alone.mode[0] == together.mode[index] and alone.done[0] == together.done[index]
        for name in batch.columns:
            assert alone.columns[name][0] == together.columns[name][index]


def test_parts_can_be_passed_as_objects() -> None:
    controller = LectureController.from_settings(
        P3DX, k1=0.5, k2=0.5, k3=1.5, e_tol=0.02, yaw_tol=math.radians(1), phi_norm=10.0,
        formulation=InverseKinematicsGenerator(P3DX), tolerance=SquareTolerance(0.0001),
    )  # fmt: skip
    step = step_one(controller, Pose(0.0, 0.0, 0.0), Pose(0.001, 0.0, 0.0))
    assert controller.modes[step.mode[0]] == "translate"
