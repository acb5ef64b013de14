"""The controllers beyond the lecture law (polar, graceful, rtr, fastest): each reaches
every reference case and 200 seeded random cases on the kinematic backend and the
reference cases on MuJoCo, within the Euclidean e_tol and yaw_tol; polar never
reverses; the gain checks; the kernels against hand-worked numbers; batch and single
steps agree."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from posectl import load_config
from posectl.cases import REFERENCE_CASES, Case, random_cases
from posectl.config import Config
from posectl.control.common import (
    ControlSetup,
    brake_speed,
    common_scale,
    rate_limit,
)
from posectl.control.contract import floats_of, step_kernel
from posectl.control.fastest import FastestGains, fastest_warnings
from posectl.control.graceful import GracefulGains, graceful_warnings
from posectl.control.laws import LAWS, build_law, gains_from
from posectl.control.polar import PolarGains, polar_warnings
from posectl.control.rtr import RtrGains, rtr_warnings, segment_time
from posectl.evaluate.bounds import rtr_time, tlb_time, wheel_bound_time
from posectl.evaluate.metrics import REVERSAL_SPEED_M_S
from posectl.evaluate.runs import case_config
from posectl.geometry import Pose
from posectl.jobs import control_setup, run, run_batch
from posectl.loop import BatchResult
from posectl.robot import P3DX

NAMES = tuple(name for name in LAWS if name != "lecture")  # goal check: the circle
SETUP = ControlSetup(P3DX)


def law_config(name: str, backend: str = "kinematic", **control: Any) -> Config:
    """The default configuration with law ``name`` on ``backend``."""
    return load_config(overrides={"run": {"backend": backend}, "control": {"law": name, **control}})


def arrays(cases: Sequence[Case]) -> tuple[np.ndarray, np.ndarray]:
    """Starts and goals of ``cases`` as (N, 3) arrays (m, m, rad)."""
    starts = np.vstack([c.start_pose.as_row() for c in cases])
    goals = np.vstack([c.goal_pose.as_row() for c in cases])
    return starts, goals


def assert_all_within_tolerance(batch: BatchResult, cases: Sequence[Case]) -> None:
    missed = [c.name for c, ok in zip(cases, batch.reached, strict=True) if not ok]
    assert not missed, missed
    assert np.all(batch.position_error_m <= SETUP.e_tol_m + 1e-9)
    assert np.all(batch.heading_error_rad <= SETUP.yaw_tol_rad + 1e-9)


# -- every controller reaches every case, through the loop ---------------------------------


@pytest.mark.parametrize("name", NAMES)
def test_reaches_every_reference_case_on_the_kinematic_backend(name: str) -> None:
    batch = run_batch(law_config(name), *arrays(REFERENCE_CASES))
    assert_all_within_tolerance(batch, REFERENCE_CASES)


@pytest.mark.parametrize("name", NAMES)
def test_reaches_200_random_cases_on_the_kinematic_backend(name: str) -> None:
    cases = random_cases(200, 0)
    assert_all_within_tolerance(run_batch(law_config(name), *arrays(cases)), cases)


@pytest.mark.parametrize("name", NAMES)
def test_reaches_every_reference_case_on_mujoco(name: str) -> None:
    config = law_config(name, "mujoco")
    for case in REFERENCE_CASES:
        result = run(case_config(config, case))
        assert result.reached, case.name
        assert result.position_error <= SETUP.e_tol_m + 1e-9, case.name
        assert result.heading_error <= SETUP.yaw_tol_rad + 1e-9, case.name


def test_fastest_plans_with_the_plant_it_drives() -> None:
    from posectl.backends.mujoco import MujocoBackend

    plant = MujocoBackend()
    setup = control_setup(law_config("fastest", "mujoco"), plant.robot, plant)
    assert setup.wheel_accel_max_rad_s2 == pytest.approx(24.65, abs=0.01)
    assert setup.response_lag_s == pytest.approx(0.025) and setup.dt_s == 0.05
    kinematic = control_setup(law_config("fastest"), P3DX)
    assert kinematic.wheel_accel_max_rad_s2 == math.inf and kinematic.response_lag_s == 0.0
    limited = law_config("fastest").updated({"kinematic": {"wheel_accel_limit": 20.0}})
    assert control_setup(limited, P3DX).wheel_accel_max_rad_s2 == 20.0


def test_fastest_meets_the_bound_on_the_easy_cases() -> None:
    # Straight ahead and a turn on the spot: T_LB is reachable up to one landing step
    # and one step to see the goal reached; the goal check accepts a stop up to e_tol
    # (or yaw_tol) short of the goal, so a run may end that much before the bound.
    config = law_config("fastest")
    speed = P3DX.wheel_radius * SETUP.wheel_speed_max_rad_s
    early = max(SETUP.e_tol_m, P3DX.half_track * SETUP.yaw_tol_rad) / speed
    for case in (REFERENCE_CASES[0], REFERENCE_CASES[8]):
        result = run(case_config(config, case))
        bound = tlb_time(case.start_pose, case.goal_pose, P3DX, SETUP.wheel_speed_max_rad_s)
        assert result.reached
        assert bound - early <= result.time_s <= bound + 2 * SETUP.dt_s + 1e-9


# -- polar: the direction of travel is chosen once ---------------------------------------


def test_polar_never_reverses_its_direction_of_travel() -> None:
    cases = [*REFERENCE_CASES, *random_cases(200, 0)]
    batch = run_batch(law_config("polar"), *arrays(cases), traces=True)
    backwards = 0
    for index, case in enumerate(cases):
        v = batch.run(index).trace["v"]
        signs = set(np.sign(v[np.abs(v) > REVERSAL_SPEED_M_S]).tolist())
        assert len(signs) <= 1, case.name
        backwards += signs == {-1.0}
    assert backwards > 0  # goals behind are driven to backwards


def test_polar_chooses_backwards_for_a_goal_behind() -> None:
    controller = build_law("polar", SETUP)
    goals = np.array([[-2.0, 0.0, 0.0]])
    controller.reset(goals)
    command = controller.step(np.zeros((1, 3)), goals)
    assert command.v[0] < 0.0 and command.columns["direction"][0] == -1.0


def test_polar_scales_both_wheels_by_one_factor() -> None:
    controller = build_law("polar", SETUP)
    goals = np.array([[50.0, 20.0, 1.0]])
    controller.reset(goals)
    command = controller.step(np.array([[0.0, 0.0, 0.3]]), goals)
    gains = PolarGains()
    dx, dy = 50.0, 20.0
    alpha = math.atan2(dy, dx) - 0.3
    beta = 1.0 - 0.3 - alpha
    v, omega = gains.k_rho * math.hypot(dx, dy), gains.k_alpha * alpha + gains.k_beta * beta
    # the curvature omega / v is the law's, the fastest wheel at the limit
    assert command.omega[0] / command.v[0] == pytest.approx(omega / v)
    assert np.max(np.abs(command.wheels)) == pytest.approx(SETUP.wheel_speed_max_rad_s)
    assert command.time_scale[0] < 1.0


# -- gain checks -------------------------------------------------------------------------


def test_polar_gain_checks() -> None:
    assert polar_warnings(PolarGains(), SETUP) == []
    texts = " ".join(polar_warnings(PolarGains(k_beta=0.5), SETUP))
    assert "k_beta = 0.5 >= 0" in texts
    texts = " ".join(polar_warnings(PolarGains(k_rho=3.0, k_alpha=2.0), SETUP))
    assert "k_alpha - k_rho = -1 <= 0" in texts
    # kα - kρ > 0 holds but the strong condition 8 + 5/3 (-3) - 2/π 3 < 0 fails
    texts = " ".join(polar_warnings(PolarGains(k_rho=3.0, k_alpha=4.0, k_beta=-1.5), SETUP))
    assert "strong stability condition fails" in texts and "k_alpha - k_rho" not in texts
    assert "k_alpha * dt = 1" in " ".join(polar_warnings(PolarGains(k_alpha=20.0), SETUP))


def test_graceful_rtr_fastest_gain_checks() -> None:
    assert graceful_warnings(GracefulGains(), SETUP) == []
    assert "wheels are scaled down" in " ".join(
        graceful_warnings(GracefulGains(v_linear_max=1.2), SETUP)
    )
    assert "oscillate" in " ".join(
        graceful_warnings(GracefulGains(v_angular_min_in_place=2), SETUP)
    )
    assert rtr_warnings(RtrGains(), SETUP) == []
    limited = ControlSetup(P3DX, wheel_accel_max_rad_s2=5.0)
    assert "above the plant's wheel acceleration" in " ".join(rtr_warnings(RtrGains(), limited))
    assert "k_heading * dt" in " ".join(rtr_warnings(RtrGains(k_heading=25.0), SETUP))
    assert fastest_warnings(FastestGains(), limited) == []
    assert "no margin" in " ".join(fastest_warnings(FastestGains(1.0), limited))


def test_gains_are_validated_with_one_line_errors() -> None:
    with pytest.raises(ValueError, match=r"^k_rho = -1 1/s: out of range; expected a finite"):
        gains_from("polar", {"k_rho": -1})
    with pytest.raises(ValueError, match="unknown gain 'k9' of law polar; expected one of k_rho"):
        gains_from("polar", {"k9": 1})
    with pytest.raises(
        ValueError, match=r"lambda_ = 0\.5: out of range; expected a finite number >= 1"
    ):
        gains_from("graceful", {"lambda_": 0.5})
    with pytest.raises(ValueError, match="accel_fraction = 2: out of range"):
        gains_from("fastest", {"accel_fraction": 2})


# -- kernels against hand-worked numbers --------------------------------------------------


def test_brake_speed_lands_in_one_step_without_an_acceleration_limit() -> None:
    assert brake_speed(0.05, np.inf, 0.05) == pytest.approx(1.0)
    # staircase 0.4, 0.3, 0.2, 0.1 m/s over 0.05 s steps covers 0.05 m
    assert brake_speed(0.05, 2.0, 0.05) == pytest.approx(0.4)
    assert brake_speed(-1.0, 2.0, 0.05) == 0.0


def test_common_scale_and_rate_limit() -> None:
    assert common_scale(np.array([20.0]), np.array([-5.0]), 10.0)[0] == pytest.approx(0.5)
    assert common_scale(np.array([2.0]), np.array([-5.0]), 10.0)[0] == 1.0
    assert rate_limit(10.0, 0.0, 1.0) == 1.0 and rate_limit(-10.0, 0.0, np.inf) == -10.0


def test_segment_time_trapezoid_and_triangle() -> None:
    assert segment_time(10.0, 10.0, np.inf) == pytest.approx(1.0)
    assert segment_time(10.0, 10.0, 20.0) == pytest.approx(1.5)  # 1 s + 10/20 s
    assert segment_time(1.25, 10.0, 20.0) == pytest.approx(0.5)  # 2 sqrt(1.25/20)


# -- one definition for one robot and for many --------------------------------------------


@pytest.mark.parametrize("name", NAMES)
def test_batch_and_single_controller_steps_agree(name: str) -> None:
    cases = [*REFERENCE_CASES, *random_cases(30, 3)]
    goals = np.array([[c.goal_pose.x, c.goal_pose.y, c.goal_pose.yaw] for c in cases])
    poses = np.array([[c.start_pose.x, c.start_pose.y, c.start_pose.yaw] for c in cases])
    batch = build_law(name, SETUP)
    singles = [build_law(name, SETUP) for _ in cases]
    batch.reset(goals)
    for i, single in enumerate(singles):
        single.reset(goals[i : i + 1])
    rng = np.random.default_rng(0)
    for _ in range(40):
        together = batch.step(poses, goals)
        for i, single in enumerate(singles):
            alone = single.step(poses[i : i + 1], goals[i : i + 1])
            np.testing.assert_array_equal(alone.wheels[0], together.wheels[i])
            assert alone.mode[0] == together.mode[i] and alone.done[0] == together.done[i]
        # move each robot along its command, with a little seeded disturbance
        v, omega = together.v, together.omega
        poses = poses + 0.05 * np.stack(
            [v * np.cos(poses[:, 2]), v * np.sin(poses[:, 2]), omega], axis=1
        )
        poses[:, :2] += rng.normal(0.0, 1e-3, size=(len(cases), 2))


# -- the physical yardstick T_LB ---------------------------------------------------------


def test_tlb_hand_worked() -> None:
    speed = P3DX.wheel_radius * 10.0
    origin = Pose(0.0, 0.0, 0.0)
    assert tlb_time(origin, Pose(2.0, 0.0, 0.0), P3DX, 10.0) == pytest.approx(2.0 / speed)
    assert tlb_time(origin, Pose(0.0, 0.0, math.pi), P3DX, 10.0) == pytest.approx(
        0.1655 * math.pi / speed
    )
    # across the seam: 170 -> -170 degrees is a 20 degree turn
    seam = tlb_time(Pose.from_deg(0, 0, 170), Pose.from_deg(0, 0, -170), P3DX, 10.0)
    assert seam == pytest.approx(0.1655 * math.radians(20.0) / speed)
    # parallel park: no net turn, so T_LB is the distance alone; rtr must turn twice
    park = Pose(0.0, 1.0, 0.0)
    assert tlb_time(origin, park, P3DX, 10.0) == pytest.approx(1.0 / speed)
    assert rtr_time(origin, park, P3DX, 10.0) == pytest.approx((1.0 + 0.1655 * math.pi) / speed)


coordinate = st.floats(min_value=-5.0, max_value=5.0, allow_nan=False)
heading = st.floats(min_value=-math.pi, max_value=math.pi, allow_nan=False)


@given(coordinate, coordinate, heading, coordinate, coordinate, heading)
def test_wheel_bound_below_tlb_below_rtr(
    x0: float, y0: float, a0: float, x1: float, y1: float, a1: float
) -> None:
    start, goal = Pose(x0, y0, a0), Pose(x1, y1, a1)
    wheel = wheel_bound_time(start, goal, P3DX, 10.0)
    tlb = tlb_time(start, goal, P3DX, 10.0)
    assert wheel <= tlb * (1 + 1e-12) + 1e-12
    assert tlb <= rtr_time(start, goal, P3DX, 10.0) * (1 + 1e-12) + 1e-12


@pytest.mark.parametrize("name", NAMES)
def test_batch_and_single_runs_agree(name: str) -> None:
    cases = [*REFERENCE_CASES[:6], *random_cases(6, 1)]
    config = law_config(name)
    batch = run_batch(config, *arrays(cases))
    for index, case in enumerate(cases):
        single = run(case_config(config, case))
        assert single.reason == batch.reason[index], case.name
        assert single.time_s == pytest.approx(batch.time_s[index])
        np.testing.assert_allclose(single.final.as_row()[0], batch.final[index], atol=1e-12)


def test_the_bench_timing_wrapper_keeps_the_plant_limits() -> None:
    from posectl.backends.mujoco import MujocoBackend
    from posectl.evaluate.timing import TimedBackend

    inner = MujocoBackend()
    timed = TimedBackend(inner)
    assert timed.wheel_accel_limit_rad_s2 == inner.wheel_accel_limit_rad_s2 < math.inf
    assert timed.response_lag_s == inner.response_lag_s > 0.0


def test_reports_judge_the_other_laws_by_the_circle() -> None:
    from posectl.views.outcome import GoalCheck

    control = {"e_tol": 0.02, "yaw_tol": 1.0, "tolerance": "latched", "hysteresis": 0.01}
    lecture = GoalCheck.of({"config": {"control": control}})
    polar = GoalCheck.of({"config": {"control": {**control, "law": "polar"}}})
    assert lecture.position_bound_m == pytest.approx(math.sqrt(2.0) * 0.03)
    assert polar.position_bound_m == pytest.approx(0.02)
    assert "distance ≤ 20 mm" in polar.rule() and "the circle" in polar.position_text(0.01, True)


# -- one builder for N robots, every law from the registry ---------------------------------


VARIED = {
    "lecture": [
        {"k1": k1, "e_tol": e_tol} for k1, e_tol in ((0.3, 0.01), (0.5, 0.02), (0.9, 0.05))
    ],
    "polar": [{"yaw_tol": yaw, "polar": {"k_rho": k}} for yaw, k in ((1, 1.0), (2, 2.0), (3, 3.0))],
    "rtr": [{"rtr": {"k_heading": k}} for k in (1.0, 2.0, 4.0)],
}
"""Three robots' [control] values per law (a law's gains in its own table)."""


@pytest.mark.parametrize("name", list(VARIED))
def test_one_controller_of_n_configurations_steps_as_their_single_controllers(name: str) -> None:
    from posectl.jobs import make_controller

    configs = [
        load_config(overrides={"run": {"backend": "kinematic"}, "control": {"law": name, **v}})
        for v in VARIED[name]
    ]
    rng = np.random.default_rng(5)
    poses = np.column_stack([rng.uniform(-1, 1, (3, 2)), rng.uniform(-3, 3, 3)])
    goals = np.zeros((3, 3))
    together = make_controller(configs, P3DX)
    together.reset(goals)
    singles = [make_controller(config, P3DX) for config in configs]
    for single, goal in zip(singles, goals, strict=True):
        single.reset(goal[None, :])
    for _ in range(3):
        command = together.step(poses, goals)
        for i, single in enumerate(singles):
            alone = single.step(poses[i : i + 1], goals[i : i + 1])
            assert np.array_equal(alone.wheels[0], command.wheels[i])
            assert alone.mode[0] == command.mode[i]
        poses = poses + 0.01


def test_a_controller_of_ones_own_inherits_the_contracts_defaults() -> None:
    from posectl.backends.kinematic import KinematicBackend
    from posectl.control.common import command
    from posectl.control.contract import Command, Controller, ControllerBase
    from posectl.loop import drive_batch

    class Stop(ControllerBase):
        """Reached at once, wherever it is."""

        name = "stop-at-once"
        modes = ("reached", "stop")
        columns = ()

        def reset(self, goals: np.ndarray) -> None:
            pass

        def step(self, poses: np.ndarray, goals: np.ndarray) -> Command:
            n = len(poses)
            return command(np.zeros(n), np.zeros(n), P3DX, 0, np.ones(n, bool), 1.0, {})

    assert isinstance(Stop(), Controller)
    batch = drive_batch(KinematicBackend(P3DX), Stop(), np.zeros((2, 3)),
                        starts=np.ones((2, 3)), time_limit=1.0, record=True)  # fmt: skip
    assert list(batch.reason) == ["reached", "reached"]


def test_the_record_imports_nothing_above_it() -> None:
    import ast
    from pathlib import Path

    import posectl.record

    for path in Path(posectl.record.__file__).parent.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.level == 2:
                # the floors below the record (kernels: the elementwise rules that the
                # metric row, record/metric_row.py, is written in)
                assert node.module in ("errors", "geometry", "kernels", "robot", "version"), (
                    path,
                    node.module,
                )
            assert not (isinstance(node, ast.ImportFrom) and node.level == 2 and not node.module)


_VARIANTS = [("lecture", {"formulation": f, "projection": p, "tolerance": t})
             for f in ("pinv", "ik") for p in ("bearing", "heading")
             for t in ("latched", "square")]  # fmt: skip


@pytest.mark.parametrize(
    ("name", "values"),
    [*_VARIANTS, *((name, {}) for name, law in LAWS.items() if name != "lecture" and law.form)],
)
def test_a_single_robot_on_floats_steps_as_on_arrays_bit_for_bit(
    name: str, values: dict[str, Any]
) -> None:
    """A single run's controller step calls its kernel on Python floats (step_kernel):
    every output, state included, has the bits of the same kernel on arrays of one
    robot, step after step, the stops at the goal included."""
    law = LAWS[name]
    assert law.form is not None and law.params is not None
    gains = gains_from(name, {"k1": 0.9, **values} if name == "lecture" else values)
    params = law.params(SETUP, gains)
    floats = floats_of(params)
    assert floats is not None
    rng = np.random.default_rng(7)
    for _ in range(40):
        goal = np.array([rng.uniform(-3, 3, 3)])
        pose = goal + rng.choice([1e-3, 0.05, 2.0]) * rng.standard_normal((1, 3))
        state: tuple[Any, ...] = tuple(np.array([s]) for s in law.form.state)
        for _ in range(30):  # the robot moves at random: every regime shows up
            on_floats = step_kernel(law.form.kernel, pose, goal, state, params, floats)
            on_arrays = step_kernel(law.form.kernel, pose, goal, state, params, None)
            assert len(on_floats) == len(on_arrays)
            for got, want in zip(on_floats, on_arrays, strict=True):
                want = np.asarray(want, dtype=float)
                assert got.shape == (1,) and got.view(np.int64) == want.view(np.int64)
            state = tuple(np.asarray(s, dtype=float) for s in on_arrays[5 : 5 + len(state)])
            pose = pose + 0.02 * rng.standard_normal((1, 3))
