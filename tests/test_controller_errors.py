"""A controller of one's own that breaks during a run: it raises, answers with NaN or
infinity, or with the wrong shape or dtype. Its runs end with ``controller-error``, the
one line names its file, line and step, the wheels are stopped, what was recorded is
kept, and the traceback goes to a report file (posectl.control.guard, posectl.crash)."""

from __future__ import annotations

import inspect
import json
import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from posectl.backends.kinematic import KinematicBackend
from posectl.control.checks import CONTROLLER_ERROR
from posectl.control.common import ControlSetup
from posectl.control.contract import Command, Controller
from posectl.control.guard import ControllerError, StepGuard, is_builtin
from posectl.control.laws import LAWS, build_law
from posectl.crash import CONTROLLER_REPORT_PREFIX, write_controller_report
from posectl.loop import END_REASONS, drive_batch
from posectl.record.outdir import ResultFiles
from posectl.robot import P3DX

GOALS = np.array([[1.0, 0.5, 0.0], [-1.0, 0.5, 0.0], [0.8, -0.6, 0.5], [-0.7, -0.2, 1.0]])


class Wrapped:
    """The lecture's controller, with a fault from step ``at`` on (``kind``): ``raise``,
    ``nan`` (NaN wheels for the robots whose goal x is negative), ``shape`` or ``dtype``."""

    def __init__(self, kind: str, at: int = 3) -> None:
        self.inner = build_law("lecture", ControlSetup(P3DX, dt_s=0.05))
        self.name, self.modes, self.columns = "wrapped", self.inner.modes, self.inner.columns
        self.paused_modes, self.kept_when_stopped = self.inner.paused_modes, ()
        self.csv_layout = self.inner.csv_layout
        self.kind, self.at, self.calls = kind, at, 0

    def reset(self, goals: Any) -> None:
        self.calls = 0
        self.inner.reset(goals)

    def step(self, poses: Any, goals: Any) -> Command:
        command = self.inner.step(poses, goals)
        self.calls += 1
        if self.calls <= self.at:
            return command
        if self.kind == "raise":
            raise ZeroDivisionError("the student divided by zero")  # RAISED HERE
        if self.kind == "nan":
            wheels = command.wheels.copy()
            wheels[goals[:, 0] < 0.0] = np.nan
            return replace(command, wheels=wheels)
        if self.kind == "shape":
            return replace(command, wheels=command.wheels[:, :1])
        return replace(command, wheels=command.wheels.astype(np.int64))


def _line_of(marker: str) -> int:
    lines, first = inspect.getsourcelines(Wrapped)
    return first + next(i for i, line in enumerate(lines) if marker in line)


def _drive(controller: Controller) -> tuple[Any, KinematicBackend]:
    backend = KinematicBackend(P3DX)
    result = drive_batch(backend, controller, GOALS, starts=np.zeros((4, 3)), time_limit=30.0)
    return result, backend


def _wheels_stopped(backend: KinematicBackend) -> bool:
    """The backend still holds the robots where they ended after one more step."""
    before = backend.ground_truth().copy()
    backend.step()
    return bool(np.array_equal(backend.ground_truth(), before))


def test_the_reason_is_one_of_the_loops() -> None:
    assert CONTROLLER_ERROR == "controller-error" and CONTROLLER_ERROR in END_REASONS


def test_a_raising_controller_ends_every_robot_of_the_call_at_its_step() -> None:
    result, backend = _drive(Wrapped("raise", at=3))
    assert list(result.reason) == [CONTROLLER_ERROR] * 4
    line = f"({__file__}:{_line_of('RAISED HERE')})"
    expected = (f"controller wrapped {line} raised ZeroDivisionError: the student divided by "
                "zero at control step 3")  # fmt: skip
    assert result.detail == [expected] * 4
    assert list(result.steps) == [3] * 4 and np.allclose(result.time_s, 0.15)
    assert _wheels_stopped(backend)
    assert result.traces is not None
    assert all(len(result.traces.trace(i)) == 3 for i in range(4))  # steps 0-2 kept
    error = result.exception
    assert isinstance(error, ControllerError) and "Traceback" in error.details
    assert "RAISED HERE" in error.details


def test_nan_rows_end_only_their_robots_and_the_others_reach() -> None:
    result, backend = _drive(Wrapped("nan", at=5))
    assert list(result.reason) == ["reached", CONTROLLER_ERROR, "reached", CONTROLLER_ERROR]
    assert list(result.steps[[1, 3]]) == [5, 5] and result.steps[0] > 50
    step_line = inspect.getsourcelines(Wrapped.step)[1]
    assert result.detail[1] == (
        f"controller wrapped ({__file__}:{step_line}) returned NaN or infinity for robots "
        "1, 3 of 4 at control step 5"
    )
    assert _wheels_stopped(backend)
    assert result.traces is not None
    broken = result.traces.trace(1)
    assert len(broken) == 6 and broken["phi_r_n"][-1] == 0.0  # its last row a stop
    assert broken.modes()[-1] == "stop"
    assert np.isfinite(broken["phi_r_n"]).all()  # no NaN reached the record


@pytest.mark.parametrize(
    ("kind", "said"),
    [("shape", "returned wheels of shape (4, 1), expected (4, 2)"),
     ("dtype", "returned wheels of dtype int64, expected float64")],
)  # fmt: skip
def test_the_wrong_shape_or_dtype_ends_every_robot(kind: str, said: str) -> None:
    result, backend = _drive(Wrapped(kind, at=2))
    assert list(result.reason) == [CONTROLLER_ERROR] * 4
    assert said in result.detail[0] and "at control step 2" in result.detail[0]
    assert _wheels_stopped(backend)


def test_a_controller_without_the_stop_mode_is_told_what_it_lacks() -> None:
    controller = Wrapped("raise")
    controller.modes = ("go", "reached")
    result, _ = _drive(controller)
    assert list(result.reason) == [CONTROLLER_ERROR] * 4
    assert "has modes ('go', 'reached'): a tuple naming 'reached' and 'stop'" in result.detail[0]


def test_posectls_own_controllers_are_not_watched() -> None:
    setup = ControlSetup(P3DX, dt_s=0.05)
    assert all(is_builtin(build_law(name, setup)) for name in LAWS)
    assert not is_builtin(Wrapped("raise"))


def test_the_error_survives_pickling_with_its_process() -> None:
    import pickle

    error = StepGuard(Wrapped("raise")).failed(7, "returned NaN")
    again = pickle.loads(pickle.dumps(error))
    assert str(again) == str(error) and again.where == error.where


def test_the_report_holds_each_traceback_once(tmp_path: Path) -> None:
    result, _ = _drive(Wrapped("raise"))
    files = ResultFiles(tmp_path)
    files.text("summary.json", "{}")  # a folder the command has written into
    errors = [(f"case {i}", result.exception) for i in range(3)]
    path = write_controller_report(errors, files)
    assert path is not None and path.parent == tmp_path
    assert path.name.startswith(CONTROLLER_REPORT_PREFIX) and path in files.written
    text = path.read_text()
    assert text.count("Traceback (most recent call last)") == 1
    assert "traceback (3 runs: case 0, case 1, case 2)" in text and "RAISED HERE" in text
    assert text.count("case 1: controller wrapped") == 1


# --- plug-in files through the command line ---------------------------------------------

PLUGIN = '''
import numpy as np
from posectl.control.contract import Command, ControllerBase


class Broken(ControllerBase):
    """Drives straight at its goal; breaks where the goal x is negative."""

    name = "broken"
    modes = ("drive", "reached", "stop")
    columns = ()

    def __init__(self, setup):
        self.setup = setup

    def reset(self, goals):
        self.steps = 0

    def step(self, poses, goals):
        self.steps += 1
        n = len(poses)
        dx, dy = goals[:, 0] - poses[:, 0], goals[:, 1] - poses[:, 1]
        done = np.hypot(dx, dy) < 0.05
        speed = np.where(done, 0.0, 4.0)
        turn = np.arctan2(dy, dx) - poses[:, 2]
        turn = np.arctan2(np.sin(turn), np.cos(turn))
        wheels = np.column_stack([speed + 3.0 * turn, speed - 3.0 * turn])
        wheels[done] = 0.0
        if self.steps > 3 and np.any(goals[:, 0] < 0.0):
            FAULT
        r, half = self.setup.robot.wheel_radius, self.setup.robot.half_track
        v = r * (wheels[:, 0] + wheels[:, 1]) / 2.0
        omega = r * (wheels[:, 0] - wheels[:, 1]) / (2.0 * half)
        mode = np.where(done, 1, 0).astype(np.int8)
        return Command(wheels, v, omega, mode, done, np.ones(n))
'''
FAULTS = {
    "raise": "raise ValueError('negative goals are not my business')",
    "nan": "wheels[goals[:, 0] < 0.0] = np.nan",
}
POSECTL = [sys.executable, "-m", "posectl.cli"]
CASES = """name,start_x,start_y,start_yaw_deg,goal_x,goal_y,goal_yaw_deg
ahead,0,0,0,1,0.2,0
left,0,0,0,0.5,0.8,0
behind,0,0,0,-0.8,0.3,0
"""


def _plugin(folder: Path, fault: str) -> Path:
    path = folder / f"broken_{fault}.py"
    path.write_text(PLUGIN.replace("FAULT", FAULTS[fault]))
    return path


def _line_in(path: Path, text: str) -> int:
    return next(i for i, line in enumerate(path.read_text().splitlines(), 1) if text in line)


def _posectl(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*POSECTL, *args], capture_output=True, text=True, cwd=cwd,
                          timeout=600)  # fmt: skip


@pytest.mark.parametrize("fault", ["raise", "nan"])
def test_posectl_run_ends_on_a_broken_plugin_with_one_line(tmp_path: Path, fault: str) -> None:
    plugin = _plugin(tmp_path, fault)
    out = tmp_path / "run"
    done = _posectl("run", "--law", f"{plugin.name}:Broken", "--backend", "kinematic",
                    "--goal", "-1,0.5,0", "--out", str(out), cwd=tmp_path)  # fmt: skip
    assert done.returncode == 2, done.stderr
    assert "Traceback" not in done.stderr + done.stdout
    [line] = [line for line in done.stderr.splitlines() if "controller broken" in line]
    where = (f"({plugin}:{_line_in(plugin, FAULTS[fault])})" if fault == "raise"
             else f"({plugin}:{_line_in(plugin, 'def step')})")  # fmt: skip
    said = ("raised ValueError: negative goals are not my business" if fault == "raise"
            else "returned NaN or infinity for robot 0 of 1")  # fmt: skip
    assert line.startswith(
        f"posectl: controller broken {where} {said} at control step 3; "
        f"wheels stopped, results written to {out}, traceback in "
    )
    summary = json.loads((out / "summary.json").read_text())
    assert summary["reason"] == CONTROLLER_ERROR and summary["steps"] == 3
    trace = (out / "trace.csv").read_text().splitlines()
    assert len(trace) >= 4  # the header and the steps before it broke
    [report] = out.glob("controller-error-*.txt")
    assert line.endswith(str(report))
    text = report.read_text()
    assert "controller broken" in text and "versions:" in text
    assert ("Traceback (most recent call last)" in text) == (fault == "raise")


def _check_many(done: subprocess.CompletedProcess[str], out: Path, broken: int) -> str:
    assert done.returncode == 1, done.stderr
    assert "Traceback" not in done.stderr + done.stdout
    lines = [line for line in done.stderr.splitlines() if "ended with controller-error" in line]
    assert len(lines) == 1, done.stderr
    assert lines[0].startswith(f"posectl: {broken} run{'s' if broken > 1 else ''} ended with "
                               "controller-error (first: controller broken (")  # fmt: skip
    [report] = out.glob("controller-error-*.txt")
    assert lines[0].endswith(f"; tracebacks in {report}")
    text = report.read_text()
    assert text.count("Traceback (most recent call last)") == 1  # one line broke, once
    return text


def test_a_bench_goes_on_past_the_broken_case(tmp_path: Path) -> None:
    plugin = _plugin(tmp_path, "raise")
    (tmp_path / "cases.csv").write_text(CASES)
    out = tmp_path / "bench"
    args = ["bench", "--law", f"{plugin}:Broken", "--cases", "cases.csv", "--backend",
            "kinematic", "-j", "2", "--out", str(out)]  # fmt: skip
    done = _posectl(*args, cwd=tmp_path)
    text = _check_many(done, out, 1)
    assert "defaults / behind: controller broken" in text
    rows = {line.split(",")[1]: line for line in (out / "cases.csv").read_text().splitlines()[1:]}
    assert ",True,reached," in rows["ahead"] and ",True,reached," in rows["left"]
    assert f",False,{CONTROLLER_ERROR}," in rows["behind"]


@pytest.mark.parametrize("where", ["local", "dask"])
def test_a_sweep_goes_on_past_the_broken_runs(
    tmp_path: Path, where: str, capsys: pytest.CaptureFixture[str]
) -> None:
    plugin = _plugin(tmp_path, "raise")
    (tmp_path / "cases.csv").write_text(CASES)
    out = tmp_path / "sweep"
    args = ["sweep", "--law", f"{plugin}:Broken", "--cases", str(tmp_path / "cases.csv"),
            "--backend", "kinematic", "--grid", "e_tol=0.02:0.04:2", "--chunk-runs", "2",
            "--out", str(out)]  # fmt: skip
    if where == "local":
        done = _posectl(*args, "-j", "2", cwd=tmp_path)
    else:  # an in-process cluster, as the other Dask tests start one; the command here too
        distributed = pytest.importorskip("distributed")
        from posectl.cli import main

        with distributed.LocalCluster(
            n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None
        ) as cluster:
            status = main([*args, "--scheduler", cluster.scheduler_address])
        said = capsys.readouterr()
        done = subprocess.CompletedProcess(args, status, said.out, said.err)
    text = _check_many(done, out, 2)  # the case behind at each of the two points
    assert "point 0 case behind: controller broken" in text
    runs = (out / "runs.csv").read_text().splitlines()
    header = runs[0].split(",")
    reasons = [dict(zip(header, line.split(","), strict=False))["reason"] for line in runs[1:]]
    assert sorted(reasons) == [CONTROLLER_ERROR] * 2 + ["reached"] * 4


def test_run_batch_gives_each_robot_its_reason(tmp_path: Path) -> None:
    from posectl import load_config, run_batch

    plugin = _plugin(tmp_path, "nan")
    config = load_config(overrides={"run": {"backend": "kinematic"},
                                    "control": {"law": f"{plugin}:Broken"}})  # fmt: skip
    goals = np.array([[1.0, 0.2, 0.0], [-0.8, 0.3, 0.0], [0.5, 0.8, 0.0]])
    batch = run_batch(config, np.zeros((3, 3)), goals)
    assert list(batch.reason) == ["reached", CONTROLLER_ERROR, "reached"]
    assert "returned NaN or infinity for robot 1 of 3" in batch.detail[1]
    plugin = _plugin(tmp_path, "raise")
    config = config.updated({"control": {"law": f"{plugin}:Broken"}})
    batch = run_batch(config, np.zeros((3, 3)), goals)
    assert list(batch.reason) == [CONTROLLER_ERROR] * 3  # which robot raised: unknown


def test_a_plugin_that_cannot_be_built_is_one_line(tmp_path: Path) -> None:
    plugin = tmp_path / "unbuilt.py"
    plugin.write_text(PLUGIN.replace("self.setup = setup", "self.setup = setup.no_such_field"))
    cache = tmp_path / "cache"
    done = subprocess.run(
        [*POSECTL, "run", "--law", f"{plugin}:Broken", "--backend", "kinematic", "--out",
         str(tmp_path / "run")], capture_output=True, text=True, cwd=tmp_path, timeout=600,
        env={**os.environ, "POSECTL_CACHE": str(cache)},
    )  # fmt: skip
    assert done.returncode == 2 and "Traceback" not in done.stderr
    [line] = done.stderr.splitlines()
    assert line.startswith(
        f"posectl: error: controller {plugin}:Broken ({plugin}:{_line_in(plugin, 'no_such')}) "
        "raised AttributeError: "
    )
    [report] = cache.glob("controller-error-*.txt")
    assert line.endswith(f"when built (Class(setup)); traceback in {report}")
    assert "Traceback (most recent call last)" in report.read_text()
