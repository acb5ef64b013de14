"""The CoppeliaSim backend against the stand-in, through the unchanged PyPI client.

Whole runs reach the goal and leave the scene as found; every failure a user can
meet ends with its own message, in bounded time.
"""

from __future__ import annotations

import contextlib
import math
import signal
import threading
import time
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
import zmq
from coppeliasim_zmqremoteapi_client import RemoteAPIClient

from posectl import load_config
from posectl.backends.coppeliasim import build_scene, from_config
from posectl.backends.coppeliasim.backend import PAUSED_LINE
from posectl.backends.coppeliasim.doctor import release_stepping
from posectl.backends.coppeliasim.objects import close_matches, place_robot
from posectl.backends.coppeliasim.remote import SERVER_IDLE_TIMEOUT_S, Remote, plain
from posectl.backends.coppeliasim.versions import Version
from posectl.config import Config
from posectl.errors import BackendError
from posectl.geometry import Pose, wrap_angle
from posectl.jobs import run
from posectl.loop import RunResult
from posectl.testing.coppeliasim import Standin, free_port


def _config(server: Standin | int, goal_object: str = "/Goal", **settings: Any) -> Config:
    """A configuration for ``server`` with posectl's own timeouts (5 s to connect, 10 s a
    call): a run that is to succeed must not depend on the machine being quick; a test
    of a timeout that expires passes its own, short, in ``settings``."""
    port = server if isinstance(server, int) else server.port
    coppeliasim = {"host": "127.0.0.1", "port": port, "goal_object": goal_object}
    coppeliasim.update(settings)
    return load_config(overrides={"run": {"backend": "coppeliasim"}, "coppeliasim": coppeliasim})


def _wait_for(condition: Any, timeout: float = 30.0) -> None:
    """Poll ``condition`` until it holds (a signal, not a fixed sleep); fail after ``timeout``."""
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError("the condition did not come true")
        time.sleep(0.01)


@contextlib.contextmanager
def _remote(server: Standin) -> Iterator[Remote]:
    """A bare connection to ``server``, closed afterwards."""
    remote = Remote("127.0.0.1", server.port, 5.0, 10.0)  # posectl's defaults
    try:
        yield remote
    finally:
        remote.close()


def _check_left_as_found(
    server: Standin, model_property: int = 0, path: str = "/PioneerP3DX"
) -> None:
    assert server.motor_targets(path) == (0.0, 0.0)
    assert server.drawing_count == 0
    assert server.model_property(path) == model_property
    assert not any(server.stepping_levels())


def _truth_error(server: Standin, goal: Pose) -> tuple[float, float]:
    truth = server.pose_at_stop()
    return truth.distance_to(goal), abs(wrap_angle(goal.yaw - truth.yaw))


CASES = {
    "forward": (Pose.from_deg(0, 0, 0), Pose.from_deg(2, 0, 0)),
    "lateral and turn": (Pose.from_deg(0, 0, 0), Pose.from_deg(2, 1, 90)),
    "behind, facing back": (Pose.from_deg(0, 0, 0), Pose.from_deg(-2, 0, 180)),
    "rotate 180": (Pose.from_deg(0, 0, 0), Pose.from_deg(0, 0, 180)),
    "across the seam": (Pose.from_deg(0, 0, 170), Pose.from_deg(0, 0, -170)),
    "far from the origin": (Pose.from_deg(50, -30, 45), Pose.from_deg(52, -29, -90)),
}


@pytest.mark.parametrize("case", CASES)
def test_whole_runs_reach_the_goal_and_leave_the_scene_as_found(case: str) -> None:
    start, goal = CASES[case]
    with Standin(robot_pose=start, goal=goal) as server:
        result = run(_config(server))
        assert result.reason == "reached", result.detail
        assert result.goal == goal
        distance, heading = _truth_error(server, goal)
        assert distance <= math.sqrt(2) * 0.02 + 1e-9 and heading <= math.radians(1.0)
        assert server.stepped_steps == result.steps == server.total_steps  # one sim.step each
        assert server.script_overrides == 0  # neutralised for the whole run
        assert server.state == 0  # posectl started it, posectl stopped it
        _check_left_as_found(server)
        assert server.calls["sim.addDrawingObject"] == server.calls["sim.removeDrawingObject"] == 1
        if result.trace.path_length() > 0.5:  # a point each 5 mm, sent 10 at a time
            assert result.backend_info["path_points_drawn"] >= 10


def test_the_goal_can_come_from_the_settings_instead_of_an_object() -> None:
    with Standin() as server:
        config = _config(server, goal_object="").updated({"run": {"goal": [1.0, -0.5, -45.0]}})
        result = run(config)
        assert result.reached and result.goal == Pose.from_deg(1.0, -0.5, -45.0)


def test_without_neutralising_the_stock_script_would_win() -> None:
    """The stand-in's stock script really overrides the motors: the check above can fail."""
    with Standin(running=True, free_run_rate=0.0) as server:
        client = RemoteAPIClient("127.0.0.1", server.port)
        sim = client.require("sim")
        sim.setStepping(True)
        sim.setJointTargetVelocity(sim.getObject("/PioneerP3DX/rightMotor"), 5.0)
        sim.step()
        assert server.motor_targets() == (2.0, 2.0) and server.script_overrides == 1


def test_attaches_to_a_running_simulation_and_leaves_it_running() -> None:
    goal = Pose.from_deg(1.5, 0.5, 30)
    with Standin(running=True, goal=goal, free_run_rate=0.0) as server:
        result = run(_config(server))
        assert result.reached, result.detail
        assert result.backend_info["simulation"] == "attached (left running)"
        assert server.state == 17  # still running
        assert server.robot_pose().distance_to(goal) <= 0.03
        _check_left_as_found(server)  # the stock script is active again, as it was


def test_one_backend_for_two_runs_holds_one_stepping_level_and_one_path() -> None:
    with Standin() as server:
        config = _config(server, goal_object="")
        with from_config(config) as backend:
            first = run(config.updated({"run": {"goal": [1.0, 0.0, 0.0]}}), backend=backend)
            assert server.stepping_levels() == [1] and server.drawing_count == 1
            second = run(config.updated({"run": {"goal": [1.0, 1.0, 90.0]}}), backend=backend)
            assert first.reached and second.reached
            assert second.start.distance_to(Pose(1.0, 0.0, 0.0)) < 0.03  # went on from there
            assert server.stepping_levels() == [1] and server.drawing_count == 1
        _check_left_as_found(server)
        assert server.state == 0


def test_r_and_l_are_measured_in_the_scene_and_reported() -> None:
    with Standin(goal=Pose(1, 0, 0)) as server:
        with from_config(_config(server)) as backend:
            assert (backend.robot.wheel_radius, backend.robot.half_track) == pytest.approx(
                (0.0975, 0.1655)
            )
            info = backend.info()
            assert info["geometry_source"] == {"wheel_radius": "scene", "half_track": "scene"}
            assert info["measured_half_track_m"] == pytest.approx(0.1655)
        config = _config(server, geometry="robot").updated({"robot": {"half_track": 0.2}})
        with from_config(config) as backend:
            assert backend.robot.half_track == 0.2


def test_heading_is_robust_to_a_tilted_body() -> None:
    start = Pose(0.3, -0.2, 1.0)
    server = Standin(robot_pose=start, tilt_deg=(4.0, 3.0), goal=Pose(1, 0, 0))
    with server, from_config(_config(server)) as backend:
        seen = backend.reset_pose(None)
        assert (seen.x, seen.y, seen.yaw) == pytest.approx((0.3, -0.2, 1.0), abs=1e-9)
        # The Euler angle gamma would be off by about 0.2 degrees here.
        gamma = backend.remote.call("getObjectOrientation", server.handle("/PioneerP3DX"), -1)[2]
        assert abs(gamma - 1.0) > 1e-3


def test_the_axle_midpoint_is_localized_when_the_base_origin_is_elsewhere() -> None:
    start, goal = Pose(1.0, 2.0, 0.5), Pose.from_deg(2.0, 2.5, -30)
    with Standin(robot_pose=start, axle_offset=-0.06, goal=goal) as server:
        result = run(_config(server))
        assert result.start.distance_to(start) < 1e-9
        assert result.reached and _truth_error(server, goal)[0] <= 0.03


def test_few_round_trips_per_step_counted_as_the_server_sees_them() -> None:
    with Standin(goal=Pose.from_deg(2, 1, 90)) as server:
        with from_config(_config(server)) as backend:
            result = run(_config(server), backend=backend)
            assert backend.remote.round_trips == server.requests  # one count, two sides
        info = result.backend_info
        # Requests: step + time + pose + wheels (2) + the path, 10 points per call.
        assert 5.0 <= info["requests_per_step"] <= 5.2
        # The server repeats _*wait*_ until the step advanced: one _*executed*_ each.
        assert info["waits_per_step"] >= 1.0
        assert info["round_trips_per_step"] == pytest.approx(
            info["requests_per_step"] + info["waits_per_step"]
        )
        executed = server.calls["_*executed*_"]
        # waits_per_step is a ratio: times the steps it is the count, up to rounding
        assert executed >= round(info["waits_per_step"] * info["control_steps"])


def test_numpy_values_are_sent_as_plain_numbers() -> None:
    assert plain(np.int64(3)) == 3 and type(plain(np.int64(3))) is int
    assert type(plain(np.float32(0.5))) is float
    assert plain((np.float64(1.0), [np.int32(2)], True, None)) == [1.0, [2], True, None]
    with Standin(goal=Pose(1, 0, 0)) as server, from_config(_config(server)) as backend:
        backend.reset_pose(None)
        backend.command_wheels(np.float64(1.5), np.float32(-1.5))
        assert server.motor_targets() == (1.5, -1.5)


def test_close_matches_find_pre_4_3_names() -> None:
    base = "/Pioneer_p3dx"
    scene = ["/Floor", base, f"{base}/Pioneer_p3dx_leftMotor", f"{base}/Pioneer_p3dx_rightMotor",
             f"{base}/Pioneer_p3dx_ultrasonicSensor1"]  # fmt: skip
    assert close_matches("/PioneerP3DX", scene) == ["/Pioneer_p3dx"]
    assert close_matches("/PioneerP3DX/leftMotor", scene) == [
        "/Pioneer_p3dx/Pioneer_p3dx_leftMotor"
    ]
    assert close_matches("/Goal", scene) == []


# -- failures ---------------------------------------------------------------------------


def test_nothing_listening_is_said_at_once_not_after_the_connect_timeout() -> None:
    port = free_port()
    began = time.monotonic()
    with pytest.raises(BackendError) as caught:
        from_config(_config(port, connect_timeout=5.0))
    assert time.monotonic() - began < 2.0  # refused: no need to wait the 5 s
    message = str(caught.value)
    assert f"nothing listens at tcp://127.0.0.1:{port} (connection refused)" in message
    assert "start CoppeliaSim 4.6 or later" in message and "\n" not in message
    assert caught.value.reason == "connection-failed"


def test_an_unknown_host_is_named_as_such() -> None:
    with pytest.raises(BackendError) as caught:
        from_config(_config(23000, host="no.such.host"))
    assert "cannot find the host 'no.such.host' of CoppeliaSim (name lookup failed" in str(
        caught.value
    )
    assert caught.value.reason == "connection-failed"


def test_a_server_that_accepts_but_never_answers_fails_within_the_connect_timeout() -> None:
    with Standin(stall_after_steps=0) as server:  # silent from the start, like a paused 4.6
        began = time.monotonic()
        with pytest.raises(BackendError) as caught:
            from_config(_config(server, connect_timeout=0.3))
        assert time.monotonic() - began < 3.0
        message = str(caught.value)
        assert "accepts connections but did not answer within" in message
        assert "CoppeliaSim 4.6 answers nothing while paused" in message
        server.end_stall()


def test_an_old_coppeliasim_speaking_protocol_1_is_named() -> None:
    with Standin(protocol=1) as server, pytest.raises(BackendError) as caught:
        from_config(_config(server))
    assert "protocol 1 (CoppeliaSim 4.5.1 or older)" in str(caught.value)
    assert "CoppeliaSim 4.6 or later" in str(caught.value)


def test_a_missing_robot_names_the_path_and_the_pre_4_3_match() -> None:
    with Standin(legacy_names=True, goal=Pose(1, 0, 0)) as server:
        with pytest.raises(BackendError) as caught:
            from_config(_config(server))
        message = str(caught.value)
        assert "no object '/PioneerP3DX' (robot base)" in message
        assert (
            "close matches in the scene: /Pioneer_p3dx (names from before CoppeliaSim 4.3)"
            in message
        )
        assert "--robot PATH" in message and caught.value.reason == "missing-object"
        with pytest.raises(BackendError, match="/Pioneer_p3dx/Pioneer_p3dx_leftMotor") as caught:
            from_config(_config(server, robot="/Pioneer_p3dx"))
        assert "--left-motor" in str(caught.value)
        legacy = {"robot": "/Pioneer_p3dx", "left_motor": "/Pioneer_p3dx_leftMotor",
                  "right_motor": "/Pioneer_p3dx_rightMotor"}  # fmt: skip
        result = run(_config(server, **legacy))
        assert result.reached, result.detail
        _check_left_as_found(server, path="/Pioneer_p3dx")


def test_a_missing_goal_object_says_how_to_make_one() -> None:
    with Standin() as server, pytest.raises(BackendError) as caught:
        from_config(_config(server))
    assert "no object '/Goal' (goal object)" in str(caught.value)
    assert "posectl scene" in str(caught.value)


def test_coppeliasim_dying_mid_run_ends_it_with_connection_lost_in_bounded_time() -> None:
    with Standin(goal=Pose.from_deg(2, 1, 90), die_after_steps=20) as server:
        began = time.monotonic()
        config = _config(server, call_timeout=1.0)  # the call to the dead server times out
        backend = from_config(config)
        result = run(config, backend=backend)
        backend.close()
        assert time.monotonic() - began < 4.0
        assert result.reason == "connection-lost"
        assert "lost the connection to CoppeliaSim at tcp://127.0.0.1" in result.detail
        # CoppeliaSim made its 20th step and vanished before answering the time read
        # that completes the 20th control step.
        assert result.steps == 19 and len(result.trace) == 20
        assert not server.alive


def test_the_user_stopping_the_simulation_ends_the_run_safely() -> None:
    with Standin(goal=Pose.from_deg(2, 1, 90), user_stop_after_steps=15) as server:
        result = run(_config(server))
        assert result.reason == "simulation-stopped"
        assert "stopped in CoppeliaSim" in result.detail
        # seen within the 15th control step's reads or at the 16th step's request,
        # depending on the _*wait*_ the queue window repeated (timing)
        assert result.steps in (14, 15) and server.stepped_steps == 15
        _check_left_as_found(server)  # including the stepping level the stop button kept


def test_a_paused_simulation_holds_the_run_until_it_resumes() -> None:
    with Standin(goal=Pose.from_deg(1, 0.5, 0)) as server:
        paused: list[bool] = []

        def hook(func: str) -> None:
            if func == "sim.step" and server.world.total_steps == 10 and not paused:
                paused.append(True)
                server.user_pause()
                threading.Timer(0.3, server.user_resume).start()

        server.on_request = hook
        began = time.monotonic()
        result = run(_config(server))
        assert result.reached, result.detail
        assert time.monotonic() - began >= 0.3
        assert server.stepped_steps == result.steps  # no control step without a sim step
        assert len(set(result.trace["t"])) == len(result.trace)  # time never stood still


def _interrupt_during(
    server: Standin, step: int, signals: int, remote: Remote | None = None
) -> None:
    """Send SIGINT to this process ``signals`` times while the server handles a sim.step;
    before the second, wait until the client's handler has taken the first (``remote``)."""
    main = threading.main_thread().ident
    assert main is not None

    def hook(func: str) -> None:
        if func == "sim.step" and server.world.total_steps == step:
            for index in range(signals):
                signal.pthread_kill(main, signal.SIGINT)
                if index + 1 < signals and remote is not None:
                    deadline = time.monotonic() + 30.0  # the client is blocked in this call
                    while not remote._interrupted and time.monotonic() < deadline:
                        time.sleep(0.001)

    server.on_request = hook


def test_an_attached_run_that_lost_its_connection_leaves_the_simulation_running() -> None:
    # A lost connection leaves the client's stepping level on the server (kept per
    # uuid); closing ends that client through a new connection, so the simulation
    # that posectl attached to advances again at once, not after the idle minute.
    with Standin(running=True, goal=Pose(2, 0, 0)) as server:
        backend = from_config(_config(server, call_timeout=1.0))
        backend.reset(None)
        server.stall_after_steps = server.total_steps + 3  # CoppeliaSim hangs a while
        with pytest.raises(BackendError) as caught:
            for _ in range(100):
                backend.command_wheels(1.0, 1.0)
                backend.step()
        assert caught.value.reason == "connection-lost"
        server.end_stall()  # it recovers
        backend.close()
        assert server.state == 17 and server.stepping_levels() == []
        steps = server.total_steps
        _wait_for(lambda: server.total_steps > steps)  # running on by itself


def test_an_attached_run_ends_its_client_at_close() -> None:
    with Standin(running=True, goal=Pose(0.5, 0, 0)) as server:
        result = run(_config(server))
        assert result.reached and server.clients == {}  # no level, no idle client left
        steps = server.total_steps
        _wait_for(lambda: server.total_steps > steps)


@pytest.mark.parametrize(
    ("version", "warned"),
    [
        (4_060_005, ["pressing stop during a run hangs posectl", "answers nothing while"]),
        (4_060_018, ["answers nothing while the simulation is paused"]),
        (4_070_000, []),
        (4_100_000, []),
    ],
)
def test_the_version_is_read_and_a_defective_release_warned_in_one_line(
    version: int, warned: list[str], caplog: pytest.LogCaptureFixture
) -> None:
    with Standin(version=version, goal=Pose(1, 0, 0)) as server:
        with caplog.at_level("WARNING"), from_config(_config(server)) as backend:
            info = backend.info()
        lines = [r.getMessage() for r in caplog.records]
        assert len(lines) == len(warned)
        for line, words in zip(lines, warned, strict=True):
            assert words in line and "\n" not in line
            assert line.startswith(f"posectl: warning: CoppeliaSim {Version(version)} at ")
        assert info["coppeliasim_version"] == str(Version(version))


def test_on_4_6_a_pause_ends_the_run_as_a_lost_connection_that_says_so() -> None:
    with Standin(version=4_060_018, goal=Pose(2, 0, 0)) as server:
        backend = from_config(_config(server, call_timeout=1.0))
        backend.reset(None)
        server.user_pause()
        with pytest.raises(BackendError) as caught:
            for _ in range(100):
                backend.command_wheels(1.0, 1.0)
                backend.step()
        assert caught.value.reason == "connection-lost"
        assert "CoppeliaSim 4.6.0-rev18 answers nothing while paused" in str(caught.value)
        server.user_resume()
        backend.close()
        assert server.state == 0 and server.clients == {}


@pytest.mark.skipif(threading.current_thread() is not threading.main_thread(), reason="signals")
def test_ctrl_c_waits_for_the_call_in_progress_then_stops_the_wheels() -> None:
    with Standin(goal=Pose.from_deg(2, 1, 90)) as server:
        _interrupt_during(server, step=10, signals=1)
        backend = from_config(_config(server))
        result = run(_config(server), backend=backend)
        assert result.reason == "interrupted"
        assert backend.remote.usable  # the exchange completed: the same socket zeroed the wheels
        backend.close()
        _check_left_as_found(server)
        assert server.state == 0 and server.clients == {}  # ended (_*end*_), not left idle


@pytest.mark.skipif(threading.current_thread() is not threading.main_thread(), reason="signals")
def test_a_second_ctrl_c_breaks_the_call_and_a_new_connection_cleans_up() -> None:
    with Standin(goal=Pose.from_deg(2, 1, 90)) as server:
        backend = from_config(_config(server))
        _interrupt_during(server, step=10, signals=2, remote=backend.remote)
        result = run(_config(server), backend=backend)
        assert result.reason == "interrupted" and not backend.remote.usable
        backend.close()
        _check_left_as_found(server)
        # Both clients ended: the broken one through the new connection (_*end*_).
        assert server.state == 0 and server.clients == {}


# -- placing the robot at a start pose ---------------------------------------------------


def _placing(server: Standin, start: Pose, **settings: Any) -> Config:
    """A configuration that places the robot at ``start`` (m, m, rad) before the run."""
    start_deg = [start.x, start.y, math.degrees(start.yaw)]
    return _config(server, place_robot=True, **settings).updated({"run": {"start": start_deg}})


def _base_pose(server: Standin) -> tuple[np.ndarray, np.ndarray]:
    """(rotation, position) of the robot's base object in the world."""
    rotation, position = server.world.world(server.handle("/PioneerP3DX"))
    return rotation.copy(), position.copy()


def _first_row(result: RunResult) -> Pose:
    trace = result.trace
    return Pose(float(trace["x"][0]), float(trace["y"][0]), float(trace["yaw"][0]))


def _check_at(pose: Pose, start: Pose) -> None:
    """Within 1 mm and 0.1 degree."""
    assert pose.distance_to(start) < 1e-3
    assert abs(wrap_angle(pose.yaw - start.yaw)) < math.radians(0.1)


PLACEMENTS: dict[str, tuple[dict[str, Any], dict[str, Any]]] = {
    "level scene": ({}, {}),
    "axle behind the base origin, tilted floor": (
        {"axle_offset": -0.06, "tilt_deg": (2.0, 3.0)},
        {},
    ),
    "geometry from [robot]: the base origin": ({"axle_offset": -0.06}, {"geometry": "robot"}),
}


@pytest.mark.parametrize("placement", PLACEMENTS)
def test_an_explicit_start_places_the_robot_and_close_puts_it_back(placement: str) -> None:
    scene, settings = PLACEMENTS[placement]
    home, start, goal = Pose(1.0, 2.0, 0.3), Pose.from_deg(-0.5, 0.4, 120), Pose.from_deg(0.5, 1, 0)
    with Standin(robot_pose=home, goal=goal, **scene) as server:
        before = _base_pose(server)
        result = run(_placing(server, start, **settings))
        assert result.reached, result.detail
        _check_at(_first_row(result), start)
        _check_at(result.start, start)
        assert result.backend_info["start"].startswith("robot placed at the start pose")
        if settings.get("geometry") != "robot":  # else R, L and the localized point differ
            assert _truth_error(server, goal)[0] <= math.sqrt(2) * 0.02 + 1e-9
        # The scene as found: the robot where it stood, not at the start or the goal.
        after = _base_pose(server)
        assert np.allclose(after[0], before[0], atol=1e-12)
        assert np.allclose(after[1], before[1], atol=1e-12)
        assert server.robot_pose().distance_to(home) < 1e-9
        assert server.state == 0
        _check_left_as_found(server)


def test_without_place_robot_the_start_setting_is_not_used() -> None:
    home = Pose(1.0, 2.0, 0.3)
    with Standin(robot_pose=home, goal=Pose(2, 2, 0)) as server:
        result = run(_config(server).updated({"run": {"start": [5.0, 5.0, 90.0]}}))
        assert result.reached
        _check_at(result.start, home)
        assert result.backend_info["start"] == "where the robot stood in the scene"


def test_a_second_placed_run_on_one_backend_stops_its_own_simulation_first() -> None:
    home = Pose(0.2, 0.1, 0.0)
    first_start, second_start = Pose.from_deg(1, 1, 45), Pose.from_deg(-1, 0.5, -90)
    with Standin(robot_pose=home) as server:
        config = _config(server, goal_object="", place_robot=True)
        with from_config(config) as backend:
            first = run(_placing(server, first_start, goal_object=""), backend=backend)
            assert server.state == 17  # left running between runs, as without placing
            second = run(_placing(server, second_start, goal_object=""), backend=backend)
            assert first.reached and second.reached
            _check_at(_first_row(first), first_start)
            _check_at(_first_row(second), second_start)
            assert server.stepping_levels() == [1] and server.drawing_count == 1
        assert server.robot_pose().distance_to(home) < 1e-9  # where it stood before the first
        assert abs(server.robot_pose().yaw - home.yaw) < 1e-9
        _check_left_as_found(server)


def test_placing_while_the_simulation_runs_is_refused_in_one_line() -> None:
    home = Pose(0.3, -0.2, 0.0)
    with Standin(robot_pose=home, running=True, free_run_rate=0.0, goal=Pose(1, 0, 0)) as server:
        with pytest.raises(BackendError) as caught:
            from_config(_config(server, place_robot=True))  # at connect, before any run
        message = str(caught.value)
        assert message.startswith("the robot cannot be placed while the simulation is running")
        assert "stop the simulation first" in message and "\n" not in message
        assert caught.value.reason == "simulation-running"
        refused = pytest.raises(BackendError, match="cannot be placed while the simulation")
        with from_config(_config(server)) as backend, refused:  # what reset(start) says too
            backend.reset_pose(Pose(1.0, 0.0, 0.0))
        assert server.robot_pose().distance_to(home) < 1e-12  # untouched
        assert server.state == 17


def test_a_placed_robot_is_put_back_after_the_user_stopped_the_run() -> None:
    home = Pose(0.5, 0.5, 1.0)
    with Standin(robot_pose=home, goal=Pose.from_deg(2, 1, 90), user_stop_after_steps=15) as server:
        result = run(_placing(server, Pose(-1.0, -1.0, 0.0)))
        assert result.reason == "simulation-stopped"
        assert server.robot_pose().distance_to(home) < 1e-9
        _check_left_as_found(server)


@pytest.mark.parametrize(
    ("euler", "axle"),
    [
        ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
        ((0.05, -0.03, 2.0), (-0.06, 0.01, -0.04)),
        ((math.pi / 2, 0.0, 0.4), (0.0, 0.0, -0.04)),
    ],
)
def test_place_robot_turns_about_the_vertical_and_keeps_height_roll_and_pitch(
    euler: tuple[float, float, float], axle: tuple[float, float, float]
) -> None:
    """On a body the stand-in does not put back on the floor (any object but a robot)."""
    target = Pose(1.5, -2.0, -2.5)
    with Standin(robot=False) as server, _remote(server) as remote:
        body = int(remote.call("createPrimitiveShape", 3, [0.4, 0.3, 0.2], 0))
        remote.call("setObjectPosition", body, [0.3, 0.2, 0.15], -1)
        remote.call("setObjectOrientation", body, list(euler), -1)
        old_r, old_p = server.world.world(body)
        old_axle = old_p + old_r @ np.array(axle)
        before = place_robot(remote, body, axle, target)
        new_r, new_p = server.world.world(body)
        new_axle = new_p + new_r @ np.array(axle)
        assert new_axle == pytest.approx([target.x, target.y, old_axle[2]], abs=1e-12)
        assert math.atan2(new_r[1, 0], new_r[0, 0]) == pytest.approx(target.yaw, abs=1e-12)
        turn = math.atan2(new_r[1, 0], new_r[0, 0]) - math.atan2(old_r[1, 0], old_r[0, 0])
        c, s = math.cos(turn), math.sin(turn)
        about_z = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        assert np.allclose(new_r, about_z @ old_r, atol=1e-12)  # the same attitude, turned
        remote.call("setObjectPose", body, before, -1)  # what it returns puts it back
        back_r, back_p = server.world.world(body)
        assert np.allclose(back_r, old_r, atol=1e-12) and np.allclose(back_p, old_p)


# -- the scene --------------------------------------------------------------------------


@pytest.fixture
def empty_scene() -> Iterator[Standin]:
    with Standin(robot=False) as server:
        yield server


def test_build_scene_loads_the_p3dx_and_creates_a_goal_with_a_heading(
    empty_scene: Standin,
) -> None:
    server = empty_scene
    start, goal = Pose.from_deg(0.5, -0.5, 30), Pose.from_deg(2, 1, 90)
    report = build_scene(_config(server).coppeliasim, start, goal)
    assert (report.robot_path, report.robot_action) == ("/PioneerP3DX", "loaded")
    assert (report.goal_path, report.goal_action) == ("/Goal", "created")
    assert report.script_neutralised and server.model_property() & 512
    assert server.robot_pose().distance_to(start) < 1e-9
    assert abs(server.robot_pose().yaw - start.yaw) < 1e-9
    assert server.object_pose("/Goal").distance_to(goal) < 1e-9
    assert abs(server.object_pose("/Goal").yaw - goal.yaw) < 1e-9
    heading = server.object_pose("/Goal/GoalHeading")  # the arrow lies along the heading
    assert math.atan2(heading.y - goal.y, heading.x - goal.x) == pytest.approx(goal.yaw)
    params = server.world.objects[server.handle("/Goal")].int_params
    assert params == {3003: 1, 3004: 0}  # static, not respondable
    assert server.state == 0 and server.clients == {}


def test_build_scene_again_moves_instead_of_adding(empty_scene: Standin) -> None:
    server = empty_scene
    settings = _config(server).coppeliasim
    build_scene(settings, Pose(0, 0, 0), Pose(1, 1, 0))
    paths = server.paths()
    report = build_scene(settings, Pose.from_deg(-1, 0, 180), Pose.from_deg(3, -1, -90))
    assert (report.robot_action, report.goal_action) == ("moved", "moved")
    assert server.paths() == paths  # nothing added
    assert server.robot_pose().distance_to(Pose(-1, 0, 0)) < 1e-9
    assert server.object_pose("/Goal").distance_to(Pose(3, -1, 0)) < 1e-9
    assert server.calls["sim.loadModel"] == 1


def test_build_scene_refuses_a_running_simulation() -> None:
    with Standin(running=True) as server, pytest.raises(BackendError, match="stop it first"):
        build_scene(_config(server).coppeliasim, Pose(0, 0, 0), Pose(1, 0, 0))


def test_scene_then_run_reaches_the_goal_object(empty_scene: Standin) -> None:
    server = empty_scene
    goal = Pose.from_deg(1.5, 1.0, 120)
    build_scene(_config(server).coppeliasim, Pose(0, 0, 0), goal)
    result: RunResult = run(_config(server))
    assert result.reached and result.goal.distance_to(goal) < 1e-9
    assert _truth_error(server, goal)[0] <= 0.03
    _check_left_as_found(server, model_property=512)  # as posectl scene left it


def test_on_4_6_0_rev5_the_stop_button_during_a_step_ends_the_run_instead_of_hanging() -> None:
    with Standin(version=4_060_005, goal=Pose.from_deg(2, 1, 90)) as server:

        def hook(func: str) -> None:
            if func == "sim.step" and server.world.total_steps == 10:
                server.user_stop()  # pressed while this step is under way

        server.on_request = hook
        began = time.monotonic()
        result = run(_config(server, call_timeout=1.0))
        assert result.reason == "simulation-stopped" and result.steps == 10
        assert "the step in progress did not return: CoppeliaSim 4.6.0-rev5" in result.detail
        assert time.monotonic() - began < 20.0
        _check_left_as_found(server)
        assert server.clients == {}


@contextlib.contextmanager
def _holder(server: Standin) -> Iterator[Any]:
    """Another client of ``server`` that takes a stepping level and never steps (a stepping
    program stopped with Ctrl-C leaves this behind); its ``sim``."""
    other = RemoteAPIClient("127.0.0.1", server.port)
    other.socket.setsockopt(zmq.LINGER, 0)
    try:
        sim = other.require("sim")
        sim.setStepping(True)
        yield sim
    finally:
        other.context.destroy(linger=0)


def test_a_simulation_held_by_another_client_ends_the_run_with_a_true_message() -> None:
    with Standin(running=True, goal=Pose(2, 0, 0)) as server, _holder(server):
        result = run(_config(server, call_timeout=1.0))
        assert result.reason == "simulation-held"
        detail = result.detail
        assert "another client holds a stepping level without stepping" in detail
        assert "posectl doctor --release" in detail and "\n" not in detail
        assert "10 min after its last message" in detail and "60 s for posectl's own" in detail
        assert server.stepping_levels() == [1]  # the other client's, none of posectl's
        assert server.state == 17  # attached: left running, and held


def test_the_stop_button_on_a_held_simulation_is_named_as_held_and_release_frees_it() -> None:
    """The classroom case: a stepping program was stopped with Ctrl-C, then the stop button
    pressed; the simulation stays in its last pass before the stop, for the holder."""
    with Standin(running=True, goal=Pose(2, 0, 0)) as server, _holder(server):
        server.user_stop()
        result = run(_config(server, call_timeout=1.0))
        assert result.reason == "simulation-held", result.detail
        assert "the stop button does not release it" in result.detail
        assert "posectl doctor --release" in result.detail
        assert server.state == 22
        release_stepping(_config(server).coppeliasim)
        assert server.state == 0 and server.stepping_levels() == [0]


def test_held_in_a_simulation_posectl_started_its_stop_releases_every_level() -> None:
    with Standin(goal=Pose(2, 0, 0)) as server, _holder(server):  # took its level while stopped
        result = run(_config(server, call_timeout=1.0))
        assert result.reason == "simulation-held"
        assert "posectl stopped the simulation it had started, which released every" in (
            result.detail
        )
        assert "doctor --release" not in result.detail
        assert server.state == 0 and server.stepping_levels() == [0]  # released by the stop


def test_after_a_held_step_the_next_request_is_a_new_client_with_posectls_idle_time() -> None:
    with Standin(running=True) as server, _holder(server), _remote(server) as remote:
        remote.call("setStepping", True)
        first = remote._client.uuid
        assert server.clients[first].timeout_s == SERVER_IDLE_TIMEOUT_S
        remote.call_timeout = 0.5
        assert remote.step() is False  # held: posectl's client ended itself (_*end*_)
        assert first not in server.clients
        remote.call("getSimulationTime")
        renewed = remote._client.uuid
        assert renewed != first and renewed in server.clients
        # ver and timeout came with its first request again: not the add-on's 600 s
        assert server.clients[renewed].timeout_s == SERVER_IDLE_TIMEOUT_S


def test_a_level_kept_over_the_stop_button_is_normalised_to_one_at_the_next_start() -> None:
    """The stop button keeps stepping levels and restarts the step count at 0; a level
    taken on top would keep the old step as the one waited for, and the next simulation
    would run free until it passed it."""
    with Standin(user_stop_after_steps=40) as server:
        config = _config(server, goal_object="")
        with from_config(config) as backend:
            first = run(config.updated({"run": {"goal": [3.0, 0.0, 0.0]}}), backend=backend)
            assert first.reason == "simulation-stopped"
            assert server.stepping_levels() == [1]  # the stop button kept it
            before = server.total_steps
            second = run(config.updated({"run": {"goal": [0.5, 0.0, 0.0]}}), backend=backend)
            assert second.reached, second.detail
            assert server.total_steps - before == second.steps  # no step ran free
            assert server.stepping_levels() == [1]
        _check_left_as_found(server)


def test_callbacks_forwarded_inside_a_step_are_answered_and_the_run_goes_on() -> None:
    with Standin(goal=Pose.from_deg(1, 0.5, 0)) as server:
        queued: list[int] = []

        def hook(func: str) -> None:
            steps = server.world.total_steps
            if func == "sim.step" and steps in (5, 9) and steps not in queued:
                queued.append(steps)
                server.queue_callback("sysCall_ext_custom", [1, "a"])

        server.on_request = hook
        result = run(_config(server))
        assert result.reached, result.detail
        assert server.callback_answers == [[], []]  # _*executed*_ with nothing returned
        assert server.protocol_violations == 0
        _check_left_as_found(server)


def test_close_leaves_alone_a_simulation_the_user_stopped_and_started_again() -> None:
    with Standin(goal=Pose.from_deg(2, 1, 90), user_stop_after_steps=15) as server:
        restarted: list[bool] = []

        def hook(func: str) -> None:
            if server.world.state == 0 and server.world.total_steps >= 15 and not restarted:
                restarted.append(True)
                server.world.request_start()  # the user presses play again

        server.on_request = hook
        result = run(_config(server))
        assert result.reason == "simulation-stopped" and restarted
        assert result.backend_info["simulation"] == "started by posectl"
        assert server.state == 17  # the user's simulation: left running
        _check_left_as_found(server)


def _count_polls_after_pause_line(server: Standin, caplog: pytest.LogCaptureFixture) -> None:
    """Resume the paused simulation after 20 state polls that follow the pause line."""
    polls: list[int] = []

    def hook(func: str) -> None:
        said = any(r.getMessage() == PAUSED_LINE for r in caplog.records)
        if said and func == "sim.getSimulationState" and server.world.state == 8:
            polls.append(1)
            if len(polls) == 20:
                server.world.state = 17  # the user presses play

    server.on_request = hook


def test_attaching_to_a_paused_simulation_names_the_pause_once(
    caplog: pytest.LogCaptureFixture,
) -> None:
    with Standin(paused=True, goal=Pose.from_deg(1, 0.5, 0)) as server:
        _count_polls_after_pause_line(server, caplog)
        with caplog.at_level("WARNING"):
            result = run(_config(server))
        assert result.reached, result.detail
        lines = [r.getMessage() for r in caplog.records]
        assert lines.count(PAUSED_LINE) == 1  # at the attach, not again at each poll
        assert PAUSED_LINE == (
            "posectl: simulation paused in CoppeliaSim: waiting for play (Ctrl-C to stop)"
        )


def test_a_pause_during_a_run_is_named_once_per_pause(caplog: pytest.LogCaptureFixture) -> None:
    with Standin(goal=Pose.from_deg(1, 0.5, 0)) as server:
        pauses: list[int] = []
        polls: list[int] = []

        def hook(func: str) -> None:
            steps = server.world.total_steps
            if func == "sim.step" and steps in (10, 20) and steps not in pauses:
                pauses.append(steps)
                server.user_pause()
            elif func == "sim.getSimulationState" and server.world.state == 8:
                polls.append(1)
                if len(polls) % 20 == 0:
                    server.user_resume()

        server.on_request = hook
        with caplog.at_level("WARNING"):
            result = run(_config(server))
        assert result.reached, result.detail
        assert pauses == [10, 20]
        assert [r.getMessage() for r in caplog.records].count(PAUSED_LINE) == 2
        assert server.stepped_steps == result.steps


def test_a_release_newer_than_4_10_is_read_through_the_property_api_and_warned(
    caplog: pytest.LogCaptureFixture,
) -> None:
    with Standin(version=4_110_000, absent={"getInt32Param"}, goal=Pose(1, 0, 0)) as server:
        with caplog.at_level("WARNING"), from_config(_config(server)) as backend:
            info = backend.info()
        assert info["coppeliasim_version"] == "4.11.0-rev0"
        (line,) = [r.getMessage() for r in caplog.records]
        assert line.startswith("posectl: warning: CoppeliaSim 4.11.0-rev0 at ")
        assert "newer than 4.10, untested" in line


def test_a_function_gone_in_a_newer_release_is_named_with_the_version() -> None:
    absent = {"getInt32Param", "getModelProperty"}
    with Standin(version=4_110_000, absent=absent, goal=Pose(1, 0, 0)) as server:
        result = run(_config(server))
        assert result.reason == "backend-error"
        message = result.detail
        assert "CoppeliaSim 4.11.0-rev0 at tcp://127.0.0.1" in message
        assert "has no function sim.getModelProperty" in message
        assert "newer than the releases posectl was checked against" in message
        assert "needs CoppeliaSim 4.6 or later" not in message


@pytest.mark.parametrize("version", [4_070_002, 4_100_000])
def test_r_is_measured_whether_get_shape_bb_gives_one_value_or_two(version: int) -> None:
    with Standin(version=version, goal=Pose(1, 0, 0)) as server:
        with from_config(_config(server)) as backend:
            info = backend.info()
        assert info["measured_wheel_radius_m"] == pytest.approx(0.0975)
        assert info["geometry_source"]["wheel_radius"] == "scene"
