"""A bench on a simulator outside the process (CoppeliaSim, here its stand-in): one
run at a time, each case from its own start pose, the robot put back afterwards."""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Any

import pytest

from posectl import Config, Pose
from posectl.bench import Suite, parse_settings, run_bench
from posectl.bench.report import case_records, external_notes
from posectl.cases import Case
from posectl.cli import main
from posectl.errors import BackendError
from posectl.geometry import wrap_angle
from posectl.testing.coppeliasim import Standin

SCENE_START = Pose.from_deg(1.0, 2.0, 0.0)  # where the robot stands in the scene
CASES = (
    Case("ahead", (-1.0, 0.5, 30.0), (0.0, 1.0, 30.0)),
    Case("turn", (2.0, -1.0, 90.0), (2.0, -1.0, 180.0)),  # a quarter turn in place
)


def _forced(server: Standin) -> dict[str, dict[str, Any]]:
    coppeliasim: dict[str, Any] = {"host": "127.0.0.1", "port": server.port, "goal_object": ""}
    return {"run": {"backend": "coppeliasim"}, "coppeliasim": coppeliasim}


def _near(pose: Pose, x: float, y: float, yaw_deg: float) -> bool:
    """Within 1 mm and 0.1 degree."""
    return math.hypot(pose.x - x, pose.y - y) < 1e-3 and abs(
        wrap_angle(pose.yaw - math.radians(yaw_deg))
    ) < math.radians(0.1)


def test_each_case_runs_from_its_own_start_one_at_a_time() -> None:
    with Standin(robot_pose=SCENE_START) as server:
        bench = run_bench(
            Suite("two", CASES), parse_settings([], Config(), _forced(server)), jobs=2
        )
        assert server.robot_pose().distance_to(SCENE_START) < 1e-9  # put back each time
        assert server.state == 0
    assert bench.external == ("defaults",)
    assert bench.jobs == 1  # one scene: no parallel runs
    ahead, turn = bench.results
    assert ahead.metrics.reached and turn.metrics.reached
    for result in bench.results:
        assert _near(result.start, *result.case.start)
        assert result.path[0] == pytest.approx(result.case.start[:2], abs=1e-3)
    assert turn.metrics.path_length_m < 0.01  # turned in place: it did start there
    assert ahead.metrics.path_length_m > 1.0
    record = case_records(bench)[1]
    assert record["run_start_x"] == pytest.approx(record["start_x"], abs=1e-6)
    [note] = external_notes(bench)
    assert "placed at the case's start" in note


def test_a_running_simulation_fails_the_bench_before_any_run() -> None:
    with Standin(robot_pose=SCENE_START, running=True, free_run_rate=0.0) as server:
        settings = parse_settings([], Config(), _forced(server))
        with pytest.raises(BackendError, match="cannot be placed while the simulation is running"):
            run_bench(Suite("two", CASES), settings, jobs=1)
        assert server.stepped_steps == 0 and server.robot_pose() == SCENE_START


def test_posectl_bench_on_coppeliasim_starts_each_run_at_its_case(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cases = tmp_path / "cases.csv"
    cases.write_text(
        "name,start_x,start_y,start_yaw_deg,goal_x,goal_y,goal_yaw_deg\n"
        + "".join(f"{c.name},{','.join(map(str, c.start + c.goal))}\n" for c in CASES)
    )
    out = tmp_path / "bench"
    with Standin(robot_pose=SCENE_START) as server:
        status = main(["bench", "--backend", "coppeliasim", "--host", "127.0.0.1",
                       "--port", str(server.port), "--cases", str(cases),
                       "--out", str(out), "--traces", "--no-plots"])  # fmt: skip
        assert server.robot_pose().distance_to(SCENE_START) < 1e-9
    _, err = capsys.readouterr()
    assert status == 0, err
    assert "warning" not in err
    for case in CASES:
        with (out / "runs" / "defaults" / case.name / "trace.csv").open() as f:
            first = next(csv.DictReader(f))
        pose = Pose(float(first["x"]), float(first["y"]), float(first["yaw"]))
        assert _near(pose, *case.start), (case.name, pose)
    with (out / "cases.csv").open() as f:
        for record in csv.DictReader(f):
            for axis in ("x", "y", "yaw_deg"):
                run_value, case_value = (
                    float(record[f"run_start_{axis}"]),
                    float(record[f"start_{axis}"]),
                )
                assert run_value == pytest.approx(case_value, abs=1e-6)
