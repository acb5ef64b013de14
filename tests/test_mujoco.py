"""The MuJoCo P3DX: the reference cases in physics, agreement with the kinematic backend
on a slow run, an upright robot, determinism, wheel odometry, and the model's facts.

Every bound below is a measured figure with a margin, stated where it is asserted;
docs/mujoco.md has the measurements.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from posectl.backends import make_backend
from posectl.backends.mujoco import MujocoBackend, from_config
from posectl.cases import REFERENCE_CASES, Case
from posectl.config import BACKEND_NAMES, Config, load_config
from posectl.errors import ConfigError
from posectl.geometry import Pose, wrap_angle
from posectl.jobs import run
from posectl.record.trace import path_deviation

CASES = {case.name: case for case in REFERENCE_CASES}
R, L = 0.0975, 0.1655


def case_config(case: Case, **sections: dict[str, Any]) -> Config:
    """The default configuration (no backend named) for ``case``, plus ``sections``."""
    run_settings = {"start": list(case.start), "goal": list(case.goal)}
    run_settings.update(sections.pop("run", {}))
    return load_config(overrides={"run": run_settings, **sections})


def test_mujoco_is_the_default_backend() -> None:
    assert BACKEND_NAMES[0] == "mujoco"
    assert Config().run.backend == "mujoco"
    assert isinstance(make_backend(Config()), MujocoBackend)


@pytest.mark.parametrize("case", REFERENCE_CASES, ids=lambda case: case.name)
def test_reference_case_reaches_the_goal_in_physics(case: Case) -> None:
    config = case_config(case)
    result = run(config)
    control = config.control
    assert result.backend == "mujoco"
    assert result.reason == "reached", result.detail
    assert result.position_error <= math.sqrt(2.0) * control.e_tol
    assert result.heading_error <= math.radians(control.yaw_tol)
    trace = result.trace
    assert trace.max_wheel_speed() <= control.phi_norm
    # The wheels follow their commands: never faster than the motors' limit.
    measured = np.abs(np.concatenate([trace["phi_r_meas"], trace["phi_l_meas"]]))
    assert measured.max() <= config.robot.max_wheel_speed
    # Upright on the floor: the axle stays at wheel height (tyres sink < 1 mm under
    # 9 kg), and the chassis tilts by a fraction of a degree (measured <= 0.2 deg).
    assert np.all(np.abs(trace["z"] - R) < 0.002)
    assert np.degrees(np.abs(trace["roll"])).max() < 1.0
    assert np.degrees(np.abs(trace["pitch"])).max() < 1.0


@pytest.mark.parametrize("name", ["u-turn", "rotate-180"])
def test_hard_turns_stay_upright_and_turn_about_the_axle(name: str) -> None:
    result = run(case_config(CASES[name]))
    trace = result.trace
    assert result.reached
    modes = trace.modes()
    rotating = np.array([mode == "rotate" for mode in modes])
    assert rotating.sum() > 20, "the robot must turn in place for a while"
    # Turning in place at up to 8 rad/s the axle centre moves (the chassis' centre of
    # mass, 45 mm behind the axle, pulls on it); measured 5.4 mm over 180 degrees.
    x, y = trace["x"][rotating], trace["y"][rotating]
    drift = math.hypot(x[-1] - x[0], y[-1] - y[0])
    assert 1e-4 < drift < 0.01
    assert np.all(np.abs(trace["z"] - R) < 0.002)
    assert np.degrees(np.abs(trace["roll"])).max() < 1.0
    assert np.degrees(np.abs(trace["pitch"])).max() < 1.0


@pytest.mark.parametrize("name", ["lateral", "diagonal-turn", "parallel-park", "goal-behind"])
def test_slow_run_agrees_with_the_kinematic_backend(name: str) -> None:
    """At phi_norm = 1 rad/s (0.1 m/s) inertia, torque limits and tyre creep barely
    matter: the physical path stays within 5 mm of the exact kinematic one (measured
    <= 1.1 mm) and both end on the same pose (measured <= 0.4 mm apart). What is left is
    the servos' lag (about 5 ms) and the swing of the caster at the start."""
    slow = {"control": {"phi_norm": 1.0}, "run": {"time_limit": 300.0, "stall_time": 0.0}}
    physics = run(case_config(CASES[name], **slow))
    kinematic = run(
        case_config(CASES[name], **{**slow, "run": {**slow["run"], "backend": "kinematic"}})
    )
    assert physics.reached and kinematic.reached
    assert physics.backend == "mujoco" and kinematic.backend == "kinematic"
    assert path_deviation(physics.trace, kinematic.trace) < 0.005
    assert physics.final.distance_to(kinematic.final) < 0.002
    yaw_gap = abs(wrap_angle(physics.final.yaw - kinematic.final.yaw))
    assert yaw_gap <= 2.0 * math.radians(Config().control.yaw_tol)
    assert physics.time_s == pytest.approx(kinematic.time_s, rel=0.05)


def test_full_speed_run_differs_from_kinematic_but_reaches() -> None:
    """At the default phi_norm the robot needs time to speed up and to turn: its path
    departs from the kinematic one by centimetres (measured 89 mm on goal-behind), which
    the slow run above does not show; both still reach."""
    case = CASES["goal-behind"]
    physics = run(case_config(case))
    kinematic = run(case_config(case, run={"backend": "kinematic"}))
    assert physics.reached and kinematic.reached
    assert 0.03 < path_deviation(physics.trace, kinematic.trace) < 0.3


def test_identical_configs_give_identical_runs() -> None:
    config = case_config(CASES["diagonal-turn"], run={"seed": 7})
    first, second = run(config), run(config)
    assert first.steps == second.steps
    assert list(first.trace.rows()) == list(second.trace.rows())
    assert first.final == second.final


def extra_values(backend: MujocoBackend) -> dict[str, float]:
    """The one robot's extra trace columns, as floats."""
    return {name: float(values[0]) for name, values in backend.extras().items()}


def reset_one(backend: MujocoBackend, start: Pose | None) -> Pose:
    """Reset ``backend`` to one robot at ``start`` (None: where it stands); its pose."""
    return Pose.from_row(backend.reset(None if start is None else start.as_row())[0])


def test_one_backend_reset_twice_repeats_itself() -> None:
    backend = from_config(Config())
    traces = []
    for _ in range(2):
        reset_one(backend, Pose(1.0, -2.0, 0.3))
        backend.command(np.array([[6.0, 2.0]]))
        rows = []
        for _ in range(40):
            backend.step()
            truth = Pose.from_row(backend.ground_truth()[0])
            rows.append((truth, tuple(extra_values(backend).values())))
        traces.append(rows)
    assert traces[0] == traces[1]


def test_odometry_localization_reaches_and_drifts() -> None:
    """With dead reckoning the controller reaches the goal as it sees it, and the true
    pose has drifted (measured 11.8 mm and 0.12 deg on diagonal-turn): the tyres roll on
    a radius 0.35 mm under the nominal R (they sink into the floor) and creep while the
    motors accelerate at their torque limit, which the encoders do not see."""
    config = case_config(CASES["diagonal-turn"], mujoco={"localization": "odometry"})
    result = run(config)
    assert result.reached
    trace = result.trace
    seen = Pose(float(trace["x"][-1]), float(trace["y"][-1]), float(trace["yaw"][-1]))
    truth = Pose(
        float(trace["x_true"][-1]), float(trace["y_true"][-1]), float(trace["yaw_true"][-1])
    )
    assert truth == result.final
    assert seen.distance_to(result.goal) <= math.sqrt(2.0) * config.control.e_tol
    drift = seen.distance_to(truth)
    yaw_drift = abs(wrap_angle(seen.yaw - truth.yaw))
    assert 5e-4 < drift < 0.05
    assert math.radians(0.02) < yaw_drift < math.radians(3.0)
    # With truth localization the same run sees no difference at all.
    assert not run(case_config(CASES["diagonal-turn"])).trace.has("x_true")


def test_measured_wheel_speeds_follow_the_commands() -> None:
    backend = from_config(Config())
    reset_one(backend, Pose(0.0, 0.0, 0.0))
    backend.command(np.array([[8.0, 4.0]]))
    backend.step()
    early = extra_values(backend)
    # The motors are torque-limited (1.2 N m): after one 50 ms period they are still
    # speeding up.
    assert 0.0 < early["phi_r_meas"] < 8.0
    assert early["tau_r"] == pytest.approx(1.2)
    for _ in range(40):
        backend.step()
    steady = extra_values(backend)
    assert steady["phi_r_meas"] == pytest.approx(8.0, rel=0.01)
    assert steady["phi_l_meas"] == pytest.approx(4.0, rel=0.01)
    v, omega = backend.robot.forward(8.0, 4.0)
    assert v == pytest.approx(0.585) and omega == pytest.approx(R * 4.0 / (2 * L))


def test_model_facts_and_info() -> None:
    backend = from_config(Config())
    facts = backend.facts
    assert facts.mass == pytest.approx(9.0)
    assert facts.wheel_radius == pytest.approx(R)
    assert facts.half_track == pytest.approx(L)
    assert backend.robot.wheel_radius == facts.wheel_radius
    assert backend.robot.half_track == facts.half_track
    start = reset_one(backend, Pose(3.0, 4.0, 1.0))
    # The chassis frame is the axle midpoint: localization starts exactly at the start,
    # at wheel height.
    assert start.x == pytest.approx(3.0, abs=1e-12)
    assert start.y == pytest.approx(4.0, abs=1e-12)
    assert start.yaw == pytest.approx(1.0, abs=1e-12)
    assert extra_values(backend)["z"] == pytest.approx(R, abs=0.001)
    info = backend.info()
    assert info["dt_s"] == 0.05 and info["physics_dt_s"] == 0.005 and info["substeps"] == 10
    assert info["model"]["mass_kg"] == pytest.approx(9.0)
    assert info["model"]["wheel_radius_m"] == pytest.approx(R)
    assert info["model"]["half_track_m"] == pytest.approx(L)


def test_periods_are_configurable() -> None:
    config = load_config(overrides={"mujoco": {"dt": 0.1, "physics_dt": 0.0025}})
    backend = from_config(config)
    assert backend.substeps == 40
    reset_one(backend, Pose(0.0, 0.0, 0.0))
    for _ in range(3):
        backend.step()
    assert backend.time == pytest.approx(0.3)
    assert backend.groups[0].data.time == pytest.approx(0.3)
    result = run(case_config(CASES["lateral"], mujoco={"dt": 0.1, "physics_dt": 0.0025}))
    assert result.reached and result.steps < 200


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"mujoco": {"physics_dt": 0.003}}, "[mujoco] dt = 0.05 s is not a whole multiple of"),
        ({"mujoco": {"physics_dt": 0.01}}, "[mujoco] physics_dt = 0.01: out of range"),
        ({"robot": {"wheel_radius": 0.1}}, "[robot] wheel_radius = 0.1 m: the MuJoCo model's"),
        ({"robot": {"half_track": 0.19}}, "[robot] half_track = 0.19 m: the MuJoCo model's"),
    ],
)
def test_settings_the_model_cannot_honour_are_refused(
    overrides: dict[str, dict[str, float]], message: str
) -> None:
    with pytest.raises(ConfigError) as info:
        from_config(load_config(overrides=overrides))
    assert message in str(info.value)
    assert "\n" not in str(info.value)


def test_motor_speed_limit_follows_the_robot_settings() -> None:
    backend = from_config(load_config(overrides={"robot": {"max_wheel_speed": 5.0}}))
    assert backend.robot.max_wheel_speed == 5.0
    reset_one(backend, Pose(0.0, 0.0, 0.0))
    backend.command(np.array([[10.0, 10.0]]))
    for _ in range(40):
        backend.step()
    assert extra_values(backend)["phi_r_meas"] == pytest.approx(5.0, rel=0.01)


def test_stop_and_close_are_safe() -> None:
    backend = from_config(Config())
    reset_one(backend, None)
    backend.command(np.array([[5.0, 5.0]]))
    backend.stop()
    assert list(backend.groups[0].data.ctrl) == [0.0, 0.0]
    backend.close()
    backend.close()
    backend.stop()
