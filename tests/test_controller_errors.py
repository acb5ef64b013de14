"""A controller of one's own that breaks during a run: it raises, answers with NaN or
infinity, or with the wrong shape or dtype. Its runs end with ``controller-error``, the
one line names its file, line and step, the wheels are stopped, what was recorded is
kept, and the traceback goes to a report file (posectl.control.guard, posectl.crash)."""

from __future__ import annotations

import inspect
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
