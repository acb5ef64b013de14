"""``posectl scene`` and ``posectl run --backend coppeliasim`` against the stand-in.

Exit statuses and messages as a user sees them: 0 reached, 1 not reached (the
simulation was stopped), 2 with one line ``posectl: error: ...`` and no traceback
for a CoppeliaSim that is absent, too old, lost, or a scene without the objects;
results are written whenever a run began.
"""

from __future__ import annotations

import csv
import json
import math
import queue
import signal
import subprocess
import sys
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from posectl.cli import main
from posectl.geometry import Pose
from posectl.testing.coppeliasim import Standin, free_port


@pytest.fixture
def empty_scene() -> Iterator[Standin]:
    with Standin(robot=False) as server:
        yield server


def _posectl(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    status = main(list(args))
    out, err = capsys.readouterr()
    return status, out, err


def _at(server: Standin | int) -> list[str]:
    port = server if isinstance(server, int) else server.port
    return ["--host", "127.0.0.1", "--port", str(port)]


def _run(server: Standin | int, out: Path, *more: str) -> list[str]:
    return ["run", "--backend", "coppeliasim", *_at(server), "--out", str(out), "-q", *more]


def _summary(out: Path) -> dict[str, Any]:
    summary: dict[str, Any] = json.loads((out / "summary.json").read_text())
    return summary


def _one_error_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("posectl: error: "), err
    assert "Traceback" not in err
    return lines[0]


def _fast_config(tmp_path: Path) -> str:
    path = tmp_path / "fast.toml"
    # Only the call to the dead server is to time out: the connect keeps its default.
    path.write_text("[coppeliasim]\ncall_timeout = 1.0\n")
    return str(path)


def test_scene_then_run_reaches_the_goal_object(
    empty_scene: Standin, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    server = empty_scene
    status, out, _ = _posectl(capsys, "scene", *_at(server), "--start", "0,0,0", "--goal", "2,1,90")
    assert status == 0
    assert "posectl: robot /PioneerP3DX: loaded at x 0.000 m, y 0.000 m, yaw 0.0°" in out
    assert "posectl: goal /Goal: created at x 2.000 m, y 1.000 m, yaw 90.0°" in out
    assert "posectl run --backend coppeliasim --goal-object /Goal --host 127.0.0.1" in out

    status, _, err = _posectl(capsys, *_run(server, tmp_path / "run", "--goal-object", "/Goal"))
    assert status == 0, err
    summary = _summary(tmp_path / "run")
    assert summary["reached"] is True and summary["backend"] == "coppeliasim"
    assert summary["goal"] == pytest.approx({"x": 2.0, "y": 1.0, "yaw_deg": 90.0})
    info = summary["backend_info"]
    assert info["requests_per_step"] < 5.5 and info["stepping"].startswith("synchronous")
    assert server.motor_targets() == (0.0, 0.0) and server.drawing_count == 0
    assert server.stepped_steps == summary["steps"]
    assert (tmp_path / "run" / "trace.csv").exists() and (tmp_path / "run" / "plot.png").exists()


def test_scene_twice_moves_the_robot_and_the_goal(
    empty_scene: Standin, capsys: pytest.CaptureFixture[str]
) -> None:
    server = empty_scene
    assert _posectl(capsys, "scene", *_at(server))[0] == 0
    objects = server.paths()
    status, out, _ = _posectl(
        capsys, "scene", *_at(server), "--start", "1,1,45", "--goal", "-1,2,180"
    )
    assert status == 0
    assert "robot /PioneerP3DX: moved at x 1.000 m, y 1.000 m, yaw 45.0°" in out
    assert "goal /Goal: moved at x -1.000 m, y 2.000 m, yaw 180.0°" in out
    assert server.paths() == objects
    assert server.object_pose("/Goal").distance_to(Pose(-1, 2, 0)) < 1e-9


def test_nothing_listening_is_one_line_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    port = free_port()
    status, _, err = _posectl(capsys, *_run(port, tmp_path / "run"))
    assert status == 2
    line = _one_error_line(err)
    assert f"nothing listens at tcp://127.0.0.1:{port} (connection refused)" in line
    assert "start CoppeliaSim" in line
    status, _, err = _posectl(capsys, "scene", *_at(port))
    assert status == 2 and "nothing listens at" in _one_error_line(err)


def test_an_unknown_host_is_one_line_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    status, _, err = _posectl(capsys, "run", "--backend", "coppeliasim", "--host", "no.such.host",
                              "--goal", "1,0,0", "--out", str(tmp_path / "run"))  # fmt: skip
    assert status == 2
    assert "cannot find the host 'no.such.host' of CoppeliaSim" in _one_error_line(err)


def test_an_old_coppeliasim_is_one_line_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with Standin(protocol=1) as server:
        status, _, err = _posectl(capsys, *_run(server, tmp_path / "run"))
    assert status == 2
    assert "protocol 1 (CoppeliaSim 4.5.1 or older)" in _one_error_line(err)


def test_a_missing_path_names_it_and_the_close_matches(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with Standin(legacy_names=True) as server:
        status, _, err = _posectl(capsys, *_run(server, tmp_path / "run"))
    assert status == 2
    line = _one_error_line(err)
    assert "no object '/PioneerP3DX' (robot base)" in line and "/Pioneer_p3dx" in line


def test_coppeliasim_dying_mid_run_still_writes_the_results(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    with Standin(goal=Pose.from_deg(2, 1, 90), die_after_steps=30) as server:
        args = _run(server, out, "--goal-object", "/Goal", "--config", _fast_config(tmp_path))
        status, _, err = _posectl(capsys, *args)
    assert status == 2
    warning, error = err.strip().splitlines()  # it cannot be made safe: said so
    assert warning.startswith("posectl: warning: CoppeliaSim at ") and "does not answer" in warning
    line = _one_error_line(error)
    assert "lost the connection to CoppeliaSim" in line and f"results written to {out}" in line
    summary = _summary(out)
    assert summary["reason"] == "connection-lost" and summary["reached"] is False
    assert summary["steps"] == 29


def test_the_user_stopping_the_simulation_ends_with_status_1_and_results(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    with Standin(goal=Pose.from_deg(2, 1, 90), user_stop_after_steps=25) as server:
        status, _, _ = _posectl(capsys, *_run(server, out, "--goal-object", "/Goal"))
        assert server.motor_targets() == (0.0, 0.0)
    assert status == 1
    summary = _summary(out)
    # The stop lands after the 25th simulation step; the client sees it two requests
    # later, which is within that control step's reads or at the next step, depending
    # on how many _*wait*_ the 2 ms queue window repeated (timing, as with CoppeliaSim).
    assert summary["reason"] == "simulation-stopped" and summary["steps"] in (24, 25)


def _first_row(out: Path) -> list[float]:
    """x (m), y (m), yaw (rad) of the first row of a run's trace.csv."""
    with (out / "trace.csv").open() as f:
        row = next(csv.DictReader(f))
    return [float(row["x"]), float(row["y"]), float(row["yaw"])]


def test_an_explicit_start_places_the_robot_and_puts_it_back(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    home = Pose(1.0, -1.0, 0.5)
    with Standin(robot_pose=home, goal=Pose.from_deg(1, 1, 0)) as server:
        args = _run(server, tmp_path / "run", "--goal-object", "/Goal", "--start", "0.5,0.2,-45")
        status, _, err = _posectl(capsys, *[a for a in args if a != "-q"])
        assert server.robot_pose().distance_to(home) < 1e-9  # put back where it stood
        assert abs(server.robot_pose().yaw - home.yaw) < 1e-9
    assert status == 0, err
    assert "warning" not in err
    summary = _summary(tmp_path / "run")
    assert summary["reached"] is True
    assert summary["start"] == pytest.approx({"x": 0.5, "y": 0.2, "yaw_deg": -45.0}, abs=1e-6)
    assert summary["config"]["coppeliasim"]["place_robot"] is True
    assert _first_row(tmp_path / "run") == pytest.approx([0.5, 0.2, -math.pi / 4], abs=1e-6)


def test_without_start_the_robot_starts_where_it_stands(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with Standin(robot_pose=Pose(1.0, -1.0, 0.0), goal=Pose.from_deg(2, -1, 0)) as server:
        status, _, err = _posectl(capsys, *_run(server, tmp_path / "run", "--goal-object", "/Goal"))
    assert status == 0, err
    summary = _summary(tmp_path / "run")
    assert summary["start"] == pytest.approx({"x": 1.0, "y": -1.0, "yaw_deg": 0.0}, abs=1e-9)
    assert summary["config"]["coppeliasim"]["place_robot"] is False


def test_a_start_from_a_config_file_alone_is_said_to_be_unused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config = tmp_path / "c.toml"
    config.write_text("[run]\nstart = [3.0, 3.0, 0.0]\n")
    with Standin(robot_pose=Pose(1.0, -1.0, 0.0), goal=Pose.from_deg(2, -1, 0)) as server:
        args = ["run", "--backend", "coppeliasim", *_at(server), "--config", str(config),
                "--goal-object", "/Goal", "--out", str(tmp_path / "run")]  # fmt: skip
        status, _, err = _posectl(capsys, *args)
    assert status == 0, err
    assert "posectl: warning: [run] start is not used on CoppeliaSim" in err
    assert _summary(tmp_path / "run")["start"] == pytest.approx(
        {"x": 1.0, "y": -1.0, "yaw_deg": 0.0}, abs=1e-9
    )


def test_placing_while_the_simulation_runs_is_one_line_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    with Standin(running=True, free_run_rate=0.0, goal=Pose(1, 0, 0)) as server:
        status, _, err = _posectl(capsys, *_run(server, out, "--start", "1,1,0"))
        assert server.state == 17 and server.robot_pose() == Pose(0.0, 0.0, 0.0)
    assert status == 2
    line = _one_error_line(err)
    assert "the robot cannot be placed while the simulation is running in CoppeliaSim" in line
    assert "stop the simulation first (or, with posectl run, leave out --start" in line
    assert not out.exists()  # refused before the run began: nothing to write


def test_bad_coppeliasim_options_are_refused_before_connecting(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    status, _, err = _posectl(capsys, *_run(free_port(), tmp_path / "run", "--port", "70000"))
    assert status == 2 and "--port" in _one_error_line(err)
    status, _, err = _posectl(capsys, "scene", "--connect-timeout", "0")
    assert status == 2 and "--connect-timeout" in _one_error_line(err)


# -- what the real server does that a run must survive -----------------------------------


def _warnings(err: str) -> list[str]:
    assert "Traceback" not in err
    return [line for line in err.splitlines() if line.startswith("posectl: warning: ")]


@pytest.mark.parametrize("refused", ["addDrawingObjectItem", "addDrawingObject"])
def test_a_refused_drawing_call_is_one_warning_and_the_run_reaches_its_goal(
    refused: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with Standin(goal=Pose.from_deg(1.5, 0.5, 45), refuse={refused}) as server:
        status, _, err = _posectl(capsys, *_run(server, tmp_path / "run", "--goal-object", "/Goal"))
        assert status == 0, err
        (line,) = _warnings(err)
        assert "the travelled path is not drawn in the scene" in line
        assert f"refused sim.{refused}" in line and "the run goes on" in line
        summary = _summary(tmp_path / "run")
        assert summary["reached"] is True
        assert summary["backend_info"]["path_drawing"].startswith("not drawn: ")
        assert server.drawing_count == 0 and server.state == 0


def test_a_release_with_a_known_defect_is_warned_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with Standin(version=4_060_005, goal=Pose.from_deg(1, 0, 0)) as server:
        status, _, err = _posectl(capsys, *_run(server, tmp_path / "run", "--goal-object", "/Goal"))
        assert status == 0, err
        first, second = _warnings(err)
        assert first.startswith("posectl: warning: CoppeliaSim 4.6.0-rev5 at tcp://127.0.0.1:")
        assert "pressing stop during a run hangs posectl" in first
        assert "upgrade to 4.6.0-rev10 or later" in first
        assert "answers nothing while the simulation is paused" in second
        assert _summary(tmp_path / "run")["backend_info"]["coppeliasim_version"] == "4.6.0-rev5"


def test_scene_refuses_to_load_a_second_p3dx_beside_a_legacy_one(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with Standin(legacy_names=True) as server:
        before = server.paths()
        status, _, err = _posectl(capsys, "scene", *_at(server), "--goal", "2,1,90")
        assert status == 2
        line = _one_error_line(err)
        assert "a Pioneer P3DX from before CoppeliaSim 4.3 at /Pioneer_p3dx" in line
        assert "--robot /Pioneer_p3dx --left-motor /Pioneer_p3dx_leftMotor" in line
        assert "or remove it from the scene" in line
        assert server.paths() == before  # one robot, nothing added
        # Given its paths (a config file), scene moves that robot and adds the goal.
        config = tmp_path / "legacy.toml"
        config.write_text(
            '[coppeliasim]\nrobot = "/Pioneer_p3dx"\nleft_motor = "/Pioneer_p3dx_leftMotor"\n'
            'right_motor = "/Pioneer_p3dx_rightMotor"\n'
        )
        status, out, err = _posectl(
            capsys, "scene", *_at(server), "--goal", "2,1,90", "--config", str(config)
        )
        assert status == 0, err
        assert "robot /Pioneer_p3dx: moved" in out
        assert [p for p in server.paths() if p not in before] == ["/Goal", "/Goal/GoalHeading"]


def test_scene_without_the_goals_colour_and_arrow_is_one_warning(
    capsys: pytest.CaptureFixture[str],
) -> None:
    with Standin(robot=False, refuse={"setShapeColor"}) as server:
        status, out, err = _posectl(capsys, "scene", *_at(server), "--goal", "2,1,90")
        assert status == 0, err
        (line,) = _warnings(err)
        assert "the goal /Goal is there, but its colour or heading arrow is not" in line
        assert "goal /Goal: created" in out
        assert server.handle("/Goal") >= 0 and server.handle("/Goal/GoalHeading") == -1


def test_a_run_attached_to_a_paused_scene_names_the_pause_and_ctrl_c_ends_it(
    tmp_path: Path,
) -> None:
    out = tmp_path / "run"
    with Standin(paused=True, goal=Pose.from_deg(1, 0.5, 0)) as server:
        process = subprocess.Popen(
            [sys.executable, "-m", "posectl.cli", *_run(server, out, "--goal-object", "/Goal")],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
        lines: queue.Queue[str] = queue.Queue()
        assert process.stderr is not None
        stderr = process.stderr

        def read() -> None:
            for text in stderr:
                lines.put(text)

        threading.Thread(target=read, daemon=True).start()
        try:
            # Said as soon as the run attaches (a bounded wait for the line, not a sleep);
            # the deadline only keeps a broken build from hanging the suite.
            line = lines.get(timeout=60.0)
            assert line.rstrip("\n") == (
                "posectl: simulation paused in CoppeliaSim: waiting for play (Ctrl-C to stop)"
            )
            assert server.state == 8 and server.total_steps == 0
            process.send_signal(signal.SIGINT)
            process.wait(timeout=60.0)
        finally:
            process.kill()
        rest = []
        while not lines.empty():
            rest.append(lines.get())
        assert process.returncode == 130, rest
        assert "Traceback" not in "".join(rest)
        summary = _summary(out)
        assert summary["reason"] == "interrupted" and summary["steps"] == 0
        assert server.motor_targets() == (0.0, 0.0) and server.state == 8  # left as found
        assert server.clients == {}
