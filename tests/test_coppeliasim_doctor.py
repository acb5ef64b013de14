"""``posectl doctor`` against the test server: all ✓ on a good scene, the failing check
named on each broken one, exit 0 / 1 / 2, and the scene left as found."""

from __future__ import annotations

import io
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
import zmq
from coppeliasim_zmqremoteapi_client import RemoteAPIClient

from posectl.cli import main
from posectl.geometry import Pose
from posectl.testing.coppeliasim import Standin, free_port


def _doctor(capsys: pytest.CaptureFixture[str], port: int, *more: str) -> tuple[int, list[str]]:
    status = main(["doctor", "--host", "127.0.0.1", "--port", str(port), *more])
    out, err = capsys.readouterr()
    assert "Traceback" not in out + err
    return status, out.splitlines()


def _line(lines: list[str], name: str) -> str:
    (found,) = [line for line in lines if line[2:].startswith(name + ":")]
    return found


def test_a_good_scene_passes_every_check_and_is_left_as_found(
    capsys: pytest.CaptureFixture[str],
) -> None:
    with Standin(goal=Pose.from_deg(2, 1, 90)) as server:
        before = (server.robot_pose(), server.model_property(), server.paths())
        status, lines = _doctor(capsys, server.port, "--goal-object", "/Goal")
        assert status == 0, lines
        names = [line[2:].split(":")[0] for line in lines]
        assert names == [
            "CoppeliaSim", "robot base", "left motor", "right motor", "wheel geometry",
            "stock script", "stepping", "wheel test", "goal object",
        ]  # fmt: skip
        assert all(line.startswith("✓ ") for line in lines)
        assert "4.10.0-rev0" in lines[0] and "protocol 2" in lines[0]
        assert "R 0.0975 m (Pioneer P3DX 0.0975 m)" in _line(lines, "wheel geometry")
        assert "measured 2.00, 1.00 rad/s" in _line(lines, "wheel test")
        assert "x 2.000 m, y 1.000 m, yaw 90.0°" in _line(lines, "goal object")
        assert server.state == 0 and server.clients == {} and server.drawing_count == 0
        assert (server.robot_pose(), server.model_property(), server.paths()) == before


def test_cannot_connect_is_one_line_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    port = free_port()
    status = main(["doctor", "--host", "127.0.0.1", "--port", str(port)])
    out, err = capsys.readouterr()
    assert status == 2 and out == ""
    (line,) = err.strip().splitlines()
    assert line.startswith("posectl: error: nothing listens at")


LEFT, RIGHT = "/PioneerP3DX/leftMotor", "/PioneerP3DX/rightMotor"


def _make_not_a_model(server: Standin) -> None:
    server.world.objects[server.handle("/PioneerP3DX")].model_property = 0xF000


def _slow_right_motor(server: Standin) -> None:
    server.world.objects[server.handle("/PioneerP3DX/rightMotor")].joint_max_velocity = 1.0


@pytest.mark.parametrize(
    ("standin", "prepare", "more", "failing", "words"),
    [
        ({"version": 4_060_005}, None, (), "CoppeliaSim", "upgrade to 4.6.0-rev10"),
        (
            {"legacy_names": True},
            None,
            (),
            "robot base",
            "close matches in the scene: /Pioneer_p3dx",
        ),
        ({}, None, ("--left-motor", LEFT[:-5]), "left motor", LEFT),
        ({}, None, ("--left-motor", RIGHT), "wheel geometry", "L not measurable"),
        ({}, _make_not_a_model, (), "stock script", "not a model"),
        ({}, _slow_right_motor, (), "wheel test", "do not follow their target velocity"),
        ({}, None, ("--left-motor", RIGHT, "--right-motor", LEFT), "wheel test", "motors swapped"),
        ({}, None, ("--goal-object", "/Gaol"), "goal object", "close matches"),
    ],
)
def test_each_broken_scene_names_its_failing_check_exit_1(
    standin: dict[str, object],
    prepare: Callable[[Standin], None] | None,
    more: tuple[str, ...],
    failing: str,
    words: str,
    capsys: pytest.CaptureFixture[str],
) -> None:
    with Standin(goal=Pose(1, 0, 0), **standin) as server:  # type: ignore[arg-type]
        if prepare is not None:
            prepare(server)
        status, lines = _doctor(capsys, server.port, *more)
        assert status == 1, lines
        line = _line(lines, failing)
        assert line.startswith("✗ ") and words in line, lines
        assert server.state == 0 and server.clients == {}


def test_a_paused_simulation_fails_the_stepping_check(capsys: pytest.CaptureFixture[str]) -> None:
    with Standin(running=True) as server:
        server.user_pause()
        status, lines = _doctor(capsys, server.port)
        assert status == 1
        assert _line(lines, "stepping").startswith("✗ stepping: the simulation is paused")
        assert _line(lines, "wheel test").startswith("– ")


def test_a_running_simulation_is_stepped_but_not_driven(capsys: pytest.CaptureFixture[str]) -> None:
    with Standin(running=True) as server:
        base = server.model_property()
        status, lines = _doctor(capsys, server.port)
        assert status == 0, lines
        assert _line(lines, "stepping").startswith("✓ ")
        assert _line(lines, "wheel test").startswith("– wheel test: the simulation is running")
        assert server.state == 17 and server.clients == {} and server.model_property() == base


def test_a_simulation_held_by_another_client_fails_the_stepping_check(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with Standin(running=True) as server:
        other = RemoteAPIClient("127.0.0.1", server.port)
        other.socket.setsockopt(zmq.LINGER, 0)
        try:
            other.require("sim").setStepping(True)  # and never steps
            config = tmp_path / "fast.toml"
            config.write_text("[coppeliasim]\ncall_timeout = 1.0\n")
            status, lines = _doctor(capsys, server.port, "--config", str(config))
            assert status == 1
            line = _line(lines, "stepping")
            assert line.startswith("✗ ") and "another client holds a stepping level" in line
        finally:
            other.context.destroy(linger=0)


@pytest.fixture
def held(tmp_path: Path) -> Iterator[tuple[Standin, str]]:
    """A running simulation held by another client (a level, never a step), and a config
    file with a short call timeout."""
    with Standin(running=True) as server:
        other = RemoteAPIClient("127.0.0.1", server.port)
        other.socket.setsockopt(zmq.LINGER, 0)
        config = tmp_path / "fast.toml"
        config.write_text("[coppeliasim]\ncall_timeout = 1.0\n")
        try:
            other.require("sim").setStepping(True)  # and never steps
            yield server, str(config)
        finally:
            other.context.destroy(linger=0)


def test_release_ends_every_clients_stepping_after_a_yes(
    held: tuple[Standin, str], capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    server, config = held
    monkeypatch.setattr("sys.stdin", io.StringIO("y\n"))
    status, lines = _doctor(capsys, server.port, "--config", config, "--release")
    assert status == 0, lines
    release = _line(lines, "release")
    assert release.startswith("✓ release: sim.stopSimulation released every client's stepping")
    assert "at t = " in release and "is now stopped" in release
    assert _line(lines, "stepping").startswith("✓ ")  # the checks after it: no longer held
    assert server.stepping_levels() == [0] and server.state == 0


def test_release_asks_first_and_a_no_changes_nothing(
    held: tuple[Standin, str], monkeypatch: pytest.MonkeyPatch
) -> None:
    server, config = held
    for answer in ("n\n", ""):  # "no", and no answer at all (stdin closed)
        monkeypatch.setattr("sys.stdin", io.StringIO(answer))
        status = main(["doctor", "--host", "127.0.0.1", "--port", str(server.port),
                       "--config", config, "--release"])  # fmt: skip
        assert status == 1
        assert server.stepping_levels() == [1] and server.state == 17  # still held


def test_release_with_yes_does_not_ask(
    held: tuple[Standin, str], capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    server, config = held
    monkeypatch.setattr("sys.stdin", io.StringIO(""))  # nothing to read: asking would fail
    status, lines = _doctor(capsys, server.port, "--config", config, "--release", "--yes")
    assert status == 0 and lines[0].startswith("✓ release: "), lines
    assert server.stepping_levels() == [0]


def test_yes_without_release_is_one_line_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    status = main(["doctor", "--port", str(free_port()), "--yes"])
    _, err = capsys.readouterr()
    assert status == 2 and err.strip() == "posectl: error: --yes only applies to --release"


def test_the_held_stepping_check_says_how_to_release(
    held: tuple[Standin, str], capsys: pytest.CaptureFixture[str]
) -> None:
    server, config = held
    status, lines = _doctor(capsys, server.port, "--config", config)
    assert status == 1
    line = _line(lines, "stepping")
    assert "posectl doctor --release" in line and "10 min" in line
