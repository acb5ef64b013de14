"""What a run prints: the goal check and the bounds the errors were held to, plain
lines (no trailing spaces), no empty line on stderr, errors said once, zeros as 0."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from posectl.cli import main
from posectl.geometry import Pose
from posectl.views.outcome import GoalCheck


def _run(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    status = main(args)
    captured = capsys.readouterr()
    return status, captured.out, captured.err


def test_a_reached_run_above_e_tol_says_the_square_allowed_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # 23.1 mm from the goal with e_tol 20 mm: inside the square, near its corner.
    args = ["run", "--backend", "kinematic", "--tolerance", "square", "--goal", "-1,0.5,30"]
    status, out, _ = _run([*args, "--out", str(tmp_path / "r")], capsys)
    assert status == 0
    summary = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert summary["reached"] and summary["position_error_m"] > 0.020
    lines = {line[:16].strip(): line[17:] for line in out.splitlines()[1:]}
    assert lines["goal check"] == (
        "inside the e_tol square (|e_x|, |e_y| ≤ 20 mm) and within yaw_tol (|e_γ| ≤ 1°)"
    )
    error_mm = summary["position_error_m"] * 1000
    assert lines["position error"] == (
        f"{error_mm:.1f} mm (bound 28.3 mm = √2·e_tol: the square's corner)"
    )
    assert lines["heading error"].endswith("(bound yaw_tol 1°)")
    assert "square square" not in out


def test_the_latched_square_states_its_wider_hold(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    status, out, _ = _run(["run", "--backend", "kinematic", "--hysteresis", "0.005",
                           "--out", str(tmp_path / "r")], capsys)  # fmt: skip
    assert status == 0
    assert "(|e_x|, |e_y| ≤ 20 mm, latched ≤ 25 mm once inside)" in out
    assert f"bound {math.sqrt(2) * 25:.1f} mm = √2·(e_tol + hysteresis)" in out


def test_summary_lines_end_in_no_space_and_stderr_holds_no_empty_line(tmp_path: Path) -> None:
    # A real process with pipes, as in a script or CI log.
    result = subprocess.run(
        [sys.executable, "-m", "posectl.cli", "run", "--backend", "kinematic", "--out",
         str(tmp_path / "r")], capture_output=True, text=True, timeout=120, check=False,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    # Off a terminal the progress is plain lines, and nothing else: no empty line.
    progress = result.stderr.splitlines()
    assert progress and all(line.startswith("posectl: kinematic t ") for line in progress)
    assert [line for line in progress if line != line.rstrip()] == []
    lines = result.stdout.splitlines()
    assert len(lines) >= 10
    assert [line for line in lines if line != line.rstrip()] == []


def test_a_bad_trace_is_called_not_a_trace_once(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "summary.json").write_text("{}")
    (tmp_path / "trace.csv").write_text("a,b\n1,2\n")
    status, _, err = _run(["plot", str(tmp_path)], capsys)
    assert status == 2
    assert err.count("not a posectl trace") == 1
    assert err.strip().endswith("(unexpected header; expected t, x, y, yaw, …)")


def test_zeros_are_saved_as_zero(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert Pose(1e-20, -0.0, -6.9e-34).as_dict() == {"x": 0.0, "y": 0.0, "yaw_deg": 0.0}
    assert math.copysign(1.0, Pose(0.0, -0.0, 0.0).as_dict()["y"]) == 1.0
    # MuJoCo's start heading comes from a quaternion: -3.9e-32 degrees before.
    status, out, _ = _run(["run", "--time-limit", "0.2", "--out", str(tmp_path / "m")], capsys)
    assert status == 1
    start = json.loads((tmp_path / "m" / "summary.json").read_text())["start"]
    assert start == {"x": 0.0, "y": 0.0, "yaw_deg": 0.0}
    assert "x 0.000 m  y 0.000 m  yaw 0.0°" in out


def test_goal_check_reads_old_and_partial_summaries() -> None:
    check = GoalCheck.of({})
    assert (check.e_tol_m, check.yaw_tol_deg, check.tolerance) == (0.02, 1.0, "latched")
    square = GoalCheck.of({"config": {"control": {"e_tol": 0.05, "tolerance": "square"}}})
    assert square.position_bound_m == pytest.approx(math.sqrt(2) * 0.05)
    # A reached run past the bound was judged on a pose that drifted from the truth.
    assert "drifted" in square.position_text(0.08, reached=True)
    assert "drifted" not in square.position_text(0.08, reached=False)
