"""The command line: the main job, `config`, `plot`, every class of bad input, warnings,
and Ctrl-C. Bad input must give one line, exit 2, no traceback and no results folder."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from posectl.cli import main

POSECTL = [sys.executable, "-m", "posectl.cli"]


def run_cli(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    status = main(args)
    captured = capsys.readouterr()
    return status, captured.out, captured.err


def test_main_job_writes_a_successful_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "D"
    status, stdout, _ = run_cli(
        [
            "run",
            "--backend",
            "kinematic",
            "--start",
            "0,0,0",
            "--goal",
            "2,1,90",
            "--out",
            str(out),
        ],
        capsys,
    )
    assert status == 0
    assert "reached the goal" in stdout
    summary = json.loads((out / "summary.json").read_text())
    assert summary["reached"] is True and summary["reason"] == "reached"
    for key in ("time_s", "steps", "start", "goal", "final", "position_error_m",
                "heading_error_deg", "path_length_m", "max_wheel_speed_rad_s", "backend",
                "formulation", "config", "version"):  # fmt: skip
        assert key in summary
    assert summary["goal"] == {"x": 2.0, "y": 1.0, "yaw_deg": pytest.approx(90.0)}
    assert summary["backend"] == "kinematic" and summary["formulation"] == "pinv"
    assert summary["max_wheel_speed_rad_s"] <= summary["config"]["control"]["phi_norm"]
    header = (out / "trace.csv").read_text().splitlines()[0].split(",")
    assert header[:18] == ["t", "x", "y", "yaw", "e_x", "e_y", "e_yaw", "theta", "xc_dot",
                           "yc_dot", "yawc_dot", "v", "omega", "phi_r", "phi_l", "phi_r_n",
                           "phi_l_n", "mode"]  # fmt: skip
    assert (out / "plot.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_both_formulations_from_the_command_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    traces = []
    for formulation in ("pinv", "ik"):
        out = tmp_path / formulation
        status, _, _ = run_cli(["run", "--backend", "kinematic", "--formulation", formulation,
                                "--out", str(out), "-q"], capsys)  # fmt: skip
        assert status == 0
        traces.append((out / "trace.csv").read_text().splitlines())
    assert len(traces[0]) == len(traces[1])
    for a, b in zip(traces[0][1:], traces[1][1:], strict=True):
        va, vb = a.split(","), b.split(",")
        assert va[-1] == vb[-1]
        assert all(abs(float(x) - float(y)) <= 1e-9 for x, y in zip(va[:-1], vb[:-1], strict=True))


def test_not_reached_exits_1(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    status, stdout, _ = run_cli(["run", "--backend", "kinematic", "--time-limit", "1",
                                 "--out", str(tmp_path / "D")], capsys)  # fmt: skip
    assert status == 1 and "not reached: timeout" in stdout
    assert json.loads((tmp_path / "D" / "summary.json").read_text())["reason"] == "timeout"


def test_config_command_prints_effective_toml(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "c.toml"
    path.write_text("[control]\nk1 = 0.3\nk2 = 0.4\n")
    status, stdout, _ = run_cli(["config", "--config", str(path), "--k2", "0.6"], capsys)
    assert status == 0
    parsed = tomllib.loads(stdout)
    assert parsed["control"]["k1"] == 0.3 and parsed["control"]["k2"] == 0.6


def test_plot_command_redraws(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "D"
    assert main(["run", "--backend", "kinematic", "--out", str(out), "-q"]) == 0
    (out / "plot.png").unlink()
    status, stdout, _ = run_cli(["plot", str(out)], capsys)
    assert status == 0 and "wrote" in stdout and (out / "plot.png").stat().st_size > 10_000


BAD_INPUTS = [
    (["--k1", "abc"], "--k1 'abc': not a number"),
    (["--k1", "nan"], "--k1 'nan': expected a finite number > 0"),
    (["--time-limit", "inf"], "--time-limit 'inf': expected a finite number > 0"),
    (["--goal", "1,nan,0"], "--goal '1,nan,0': 'nan' is not finite"),
    (["--goal", "1,2"], "--goal '1,2': 2 values; expected x,y,yaw_deg"),
    (["--start", "1,2,3,4"], "--start '1,2,3,4': 4 values"),
    (["--goal", "a,b,c"], "'a' is not a number"),
    (["--phi-norm", "0"], "--phi-norm '0': out of range; expected a finite number > 0"),
    (["--e-tol", "-1"], "--e-tol '-1': out of range"),
    (["--yaw-tol", "0"], "--yaw-tol '0': out of range"),
    (["--wheel-radius", "0"], "--wheel-radius '0': out of range"),
    (["--half-track", "-0.2"], "--half-track '-0.2': out of range"),
    (["--time-limit", "-5"], "--time-limit '-5': out of range"),
    (["--backend", "gazebo"], "--backend 'gazebo': unknown; expected one of"),
    (["--formulation", "3"], "--formulation '3': unknown; expected one of pinv, ik"),
    (["--seed", "1.5"], "--seed '1.5': expected an integer"),
    (["--config", "/nonexistent/c.toml"], "config file '/nonexistent/c.toml': no such file"),
    (["--k9", "1"], "--k9"),  # click's wording varies by version: "No such option"
    (["--k1"], "Option '--k1' requires an argument"),
]


@pytest.mark.parametrize(("args", "message"), BAD_INPUTS, ids=[" ".join(a) for a, _ in BAD_INPUTS])
def test_bad_input_gets_one_line_and_exit_2(
    args: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "D"
    status, _, stderr = run_cli(["run", "--backend", "kinematic", "--out", str(out), *args], capsys)
    assert status == 2
    assert stderr.startswith("posectl: error: ") and message in stderr
    assert stderr.count("\n") == 1 and "Traceback" not in stderr
    if args[0] == "--k9":
        assert "no such option" in stderr.lower()
    assert not out.exists()  # no results folder that looks like a success


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[control\n", "malformed TOML"),
        ("[control]\nspeed = 2\n", "unknown setting 'speed' in [control]"),
        ("[control]\nk1 = -2\n", "[control] k1 in"),
    ],
)
def test_bad_config_files_on_the_command_line(
    text: str, message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "c.toml"
    path.write_text(text)
    status, _, stderr = run_cli(
        ["run", "--config", str(path), "--out", str(tmp_path / "D")], capsys
    )
    assert status == 2 and message in stderr and stderr.count("\n") == 1
    assert not (tmp_path / "D").exists()


def test_unstable_gains_warn_and_strict_refuses(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    args = ["run", "--backend", "kinematic", "--k1", "1.2", "--k2", "1.2"]
    status, _, stderr = run_cli([*args, "--out", str(tmp_path / "A")], capsys)
    assert "posectl: warning: max(k1, k2) = 1.2 >= 1" in stderr and "spirals in" in stderr
    assert json.loads((tmp_path / "A" / "summary.json").read_text())["warnings"]
    assert status == 0
    status, _, stderr = run_cli([*args, "--strict", "--out", str(tmp_path / "B")], capsys)
    assert status == 2 and "refused (--strict): max(k1, k2)" in stderr
    assert not (tmp_path / "B").exists()


def test_bad_run_folder_for_plot(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    status, _, stderr = run_cli(["plot", str(tmp_path / "none")], capsys)
    assert status == 2 and "no such folder" in stderr
    (tmp_path / "empty").mkdir()
    status, _, stderr = run_cli(["plot", str(tmp_path / "empty")], capsys)
    assert status == 2 and "no summary.json" in stderr


def test_help_says_units_and_defaults() -> None:
    result = subprocess.run([*POSECTL, "run", "--help"], capture_output=True, text=True, check=True)
    for fragment in ("[1/s]", "Default 0.5", "[rad/s]", "x, y, yaw", "[m, m, deg]", "[s]"):
        assert fragment in result.stdout


def test_real_process_bad_input_has_no_traceback(tmp_path: Path) -> None:
    result = subprocess.run([*POSECTL, "run", "--k1", "nan", "--out", str(tmp_path / "D")],
                            capture_output=True, text=True)  # fmt: skip
    assert result.returncode == 2
    assert (
        result.stderr.startswith("posectl: error: --k1 'nan'") and "Traceback" not in result.stderr
    )


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_interrupt_stops_and_writes_results(tmp_path: Path, sig: signal.Signals) -> None:
    out = tmp_path / "D"
    process = subprocess.Popen(
        [*POSECTL, "run", "--backend", "kinematic", "--goal", "8,4,-90", "--realtime",
         "--out", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env={**os.environ, "COLUMNS": "120"},
    )  # fmt: skip
    assert process.stderr is not None
    for _ in range(2):  # progress lines: the first at step 1, the next seconds into the run
        line = process.stderr.readline()
        assert line.startswith("posectl: kinematic t "), line
    process.send_signal(sig)
    # a bound, not a wait: the figure it then draws took 35 s on a 2-core machine at load 12
    _, stderr = process.communicate(timeout=180)
    assert process.returncode == 130, stderr
    said = "terminated (SIGTERM)" if sig == signal.SIGTERM else "interrupted"
    assert f"posectl: {said}; wheels stopped" in stderr and "Traceback" not in stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["reason"] == "interrupted" and summary["reached"] is False
    detail = "terminated (SIGTERM)" if sig == signal.SIGTERM else "interrupted by the user (Ctrl-C)"
    assert summary["detail"] == detail
    assert 0.0 < summary["time_s"] < 15.0
    rows = (out / "trace.csv").read_text().splitlines()
    assert len(rows) > 2


def test_brackets_in_paths_and_messages_are_printed_as_written(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # rich reads [words] as markup: paths and messages must be printed plain.
    out = tmp_path / "[run]"
    status, stdout, _ = run_cli(["run", "--backend", "kinematic", "--out", str(out)], capsys)
    assert status == 0 and f"{out}" in stdout
    status, stdout, _ = run_cli(["plot", str(out)], capsys)
    assert f"wrote {out}" in stdout
