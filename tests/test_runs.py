"""Whole runs on the kinematic backend: every reference case and 200 seeded random
pairs reach the goal with the defaults, and every way a run can end is handled."""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np
import pytest

from posectl import load_config, run
from posectl.backends.base import RunEnded
from posectl.backends.kinematic import KinematicBackend
from posectl.cases import REFERENCE_CASES, Case, random_cases
from posectl.config import Config
from posectl.errors import BackendError
from posectl.geometry import Pose
from posectl.jobs import make_controller, make_progress
from posectl.loop import RunResult, drive
from posectl.record.trace import path_deviation

DEFAULTS = Config()
E_TOL = DEFAULTS.control.e_tol
YAW_TOL_DEG = DEFAULTS.control.yaw_tol
PHI_NORM = DEFAULTS.control.phi_norm


def kinematic(case: Case, **control: Any) -> Config:
    run_settings = {"backend": "kinematic", "start": list(case.start), "goal": list(case.goal)}
    run_settings.update(control.pop("run", {}))
    return load_config(overrides={"run": run_settings, "control": control})


def assert_reached(result: RunResult) -> None:
    assert result.reason == "reached", result.detail
    assert result.position_error <= math.sqrt(2) * E_TOL
    assert math.degrees(result.heading_error) <= YAW_TOL_DEG
    assert result.trace.max_wheel_speed() <= PHI_NORM
    last = list(result.trace.rows())[-1]
    assert last[result.trace.columns.index("mode")] == "reached"
    assert result.trace["phi_r_n"][-1] == 0.0 and result.trace["phi_l_n"][-1] == 0.0


@pytest.mark.parametrize("case", REFERENCE_CASES, ids=lambda c: c.name)
def test_reference_case_reaches_the_goal(case: Case) -> None:
    assert_reached(run(kinematic(case)))


def test_200_random_pairs_reach_the_goal() -> None:
    cases = random_cases(200, seed=2026)
    assert max(abs(c.goal[0]) for c in cases) > 500  # goals far from the origin too
    failures = []
    for case in cases:
        result = run(kinematic(case))
        ok = (
            result.reached
            and result.position_error <= math.sqrt(2) * E_TOL
            and math.degrees(result.heading_error) <= YAW_TOL_DEG
            and result.trace.max_wheel_speed() <= PHI_NORM
        )
        if not ok:
            failures.append((case.name, result.reason, result.position_error))
    assert failures == []


@pytest.mark.parametrize("case", REFERENCE_CASES[:6] + REFERENCE_CASES[-3:], ids=lambda c: c.name)
def test_both_formulations_give_the_same_trace(case: Case) -> None:
    one = run(kinematic(case, formulation="pinv")).trace
    two = run(kinematic(case, formulation="ik")).trace
    assert len(one) == len(two)
    assert one.modes() == two.modes()
    for column in one.columns:
        if column != "mode":
            np.testing.assert_allclose(one[column], two[column], rtol=0, atol=1e-9)


@pytest.mark.parametrize("case", REFERENCE_CASES, ids=lambda c: c.name)
def test_heading_projection_reaches_too(case: Case) -> None:
    assert_reached(run(kinematic(case, projection="heading")))


def test_rotation_goals_really_turn_in_place() -> None:
    # A known weakness elsewhere: doing nothing when only the heading is off.
    for name in ("rotate-90", "rotate-180", "across-seam"):
        case = next(c for c in REFERENCE_CASES if c.name == name)
        result = run(kinematic(case))
        assert_reached(result)
        assert result.trace.path_length() < 1e-9
        assert set(result.trace.modes()) == {"rotate", "reached"}
    seam = run(kinematic(next(c for c in REFERENCE_CASES if c.name == "across-seam")))
    # From +170 to -170 deg the short way is +20 deg counter-clockwise, not -340.
    assert np.all(seam.trace["omega"][:-1] > 0)
    assert seam.time_s < 3.0


def test_latched_runs_switch_regime_once() -> None:
    # Re-deciding every step chatters; the latched tolerance switches translate -> rotate once.
    for case in REFERENCE_CASES + tuple(random_cases(20, seed=5)):
        modes = run(kinematic(case)).trace.modes()
        switches = sum(a != b for a, b in itertools.pairwise(modes) if b != "reached")
        assert switches <= 1, case.name


def test_normalization_slows_the_robot_but_keeps_the_path() -> None:
    # Clipping each wheel separately would bend the path; one common factor does not.
    case = Case("curve", (0.0, 0.0, 0.0), (3.0, 2.0, 0.0))
    fast = run(kinematic(case, phi_norm=12.0)).trace
    slow = run(kinematic(case, phi_norm=3.0)).trace
    assert slow["t"][-1] > 1.5 * fast["t"][-1]
    # Same curve: no point of either path lies farther than 2 mm from the other.
    assert path_deviation(fast, slow) < 0.002


def test_literal_square_tolerance_is_selectable() -> None:
    for case in REFERENCE_CASES:
        assert_reached(run(kinematic(case, tolerance="square")))


@pytest.mark.parametrize("goal", [(-25.0, 0.0, 0.0), (-40.0, 3.0, 90.0), (30.0, -30.0, 0.0)])
def test_far_goals_are_not_judged_stalled(goal: tuple[float, float, float]) -> None:
    # Normalization stretches a far run's time (not its path); the stall clock must not.
    result = run(kinematic(Case("far", (0.0, 0.0, 0.0), goal)))
    assert_reached(result)
    assert result.time_s > 50.0


def test_timeout_stops_the_wheels() -> None:
    result = run(kinematic(Case("far", (0, 0, 0), (8, 4, 0)), run={"time_limit": 2.0}))
    assert result.reason == "timeout" and not result.reached
    assert result.time_s == pytest.approx(2.0)
    assert result.trace.modes()[-1] == "stop"
    assert result.trace["phi_r_n"][-1] == 0.0 and result.trace["phi_l_n"][-1] == 0.0


# K = 1.6 just past pi/2: the robot settles on an orbit; K >= 2: alpha* > 90 deg, it runs away.
@pytest.mark.parametrize(
    ("gain", "sign"), [(1.6, "no progress"), (2.0, "grew past"), (3.0, "grew past")]
)
def test_unstable_literal_gains_are_detected_as_divergence(gain: float, sign: str) -> None:
    result = run(kinematic(Case("c", (0, 0, 0), (2, 1, 90)), k1=gain, k2=gain))
    assert result.reason == "diverged" and sign in result.detail
    assert result.trace["phi_r_n"][-1] == 0.0


def test_same_seed_same_run_with_noise() -> None:
    config = load_config(overrides={
        "run": {"backend": "kinematic", "seed": 7},
        "kinematic": {"noise_xy": 0.002, "noise_yaw": 0.2, "wheel_accel_limit": 40.0},
    })  # fmt: skip
    one, two = run(config), run(config)
    assert one.reached and two.reached
    np.testing.assert_array_equal(one.trace["x"], two.trace["x"])
    assert one.trace.has("x_true") and one.trace.has("phi_r_meas")
    other = run(config.updated({"run": {"seed": 8}}))
    assert not np.array_equal(one.trace["x"][:20], other.trace["x"][:20])


class FailingBackend(KinematicBackend):
    """The kinematic simulator with a failure injected at a given step."""

    def __init__(self, fail_at: int, failure: BaseException) -> None:
        super().__init__(DEFAULTS.robot.description())
        self.fail_at, self.failure = fail_at, failure
        self.commands: list[tuple[float, float]] = []

    def command(self, wheels: Any) -> None:
        self.commands.append((float(wheels[0][0]), float(wheels[0][1])))
        super().command(wheels)

    def step(self) -> None:
        if len(self.commands) >= self.fail_at:
            raise self.failure
        super().step()


@pytest.mark.parametrize(
    ("failure", "reason"),
    [
        (KeyboardInterrupt(), "interrupted"),
        (RunEnded("simulation-stopped", "the simulation was stopped"), "simulation-stopped"),
        (BackendError("connection lost", reason="connection-lost"), "connection-lost"),
        (RuntimeError("boom"), "error"),
    ],
)
def test_every_ending_stops_the_wheels_and_keeps_the_trace(
    failure: BaseException, reason: str
) -> None:
    config = kinematic(Case("c", (0, 0, 0), (2, 1, 90)))
    backend = FailingBackend(fail_at=30, failure=failure)
    result = drive(
        backend,
        make_controller(config, backend.robot),
        config.goal,
        start=config.start,
        progress=make_progress(config),
    )
    assert result.reason == reason and not result.reached
    assert backend.commands[-1] == (0.0, 0.0)  # the wheels were stopped
    assert len(result.trace) == 30  # everything recorded before the failure is kept
    assert result.final == Pose.from_row(backend.ground_truth()[0])
    if reason == "error":
        assert isinstance(result.exception, RuntimeError) and "boom" in result.detail
