"""`posectl animate`, `posectl run --animate` and `posectl run --show` from the outside:
files written, one-line errors with exit status 2, and --show without a display."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from _viz_fixtures import SavedRun, saved_run
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from PIL import Image

from posectl import cli_viz
from posectl.cli import main
from posectl.robot import DiffDriveRobot
from posectl.views import animate, live

KINEMATIC = ["--backend", "kinematic"]


@pytest.fixture(scope="module")
def short_run(tmp_path_factory: pytest.TempPathFactory) -> SavedRun:
    """2.45 s: a 45 degree turn on the spot."""
    return saved_run(tmp_path_factory.mktemp("short"), (0.0, 0.0, 45.0))


def _one_error_line(err: str) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith("posectl: error: ")
    return lines[0]


def test_animate_writes_into_the_run_folder(
    short_run: SavedRun, capsys: pytest.CaptureFixture[str]
) -> None:
    status = main(["animate", str(short_run.folder), "--fps", "10", "--format", "gif"])
    assert status == 0
    gif = short_run.folder / "animation.gif"
    with Image.open(gif) as image:
        assert image.n_frames == 26  # 2.45 s at 10 frames/s, and the last row
    assert f"wrote {gif}" in capsys.readouterr().out


def test_animate_speed_shortens_the_animation(short_run: SavedRun, tmp_path: Path) -> None:
    assert (
        main(["animate", str(short_run.folder), "--fps", "10", "--speed", "2", "--format", "gif"])
        == 0
    )
    with Image.open(short_run.folder / "animation.gif") as image:
        assert image.n_frames == 14


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["--speed", "0"], "--speed"),
        (["--speed", "-1"], "--speed"),
        (["--speed", "fast"], "--speed"),
        (["--fps", "0"], "--fps"),
        (["--fps", "500"], "--fps"),
        (["--fps", "2.5"], "--fps"),
        (["--format", "avi"], "--format"),
    ],
)
def test_animate_bad_options_are_one_line_and_exit_2(
    short_run: SavedRun, capsys: pytest.CaptureFixture[str], args: list[str], fragment: str
) -> None:
    assert main(["animate", str(short_run.folder), *args]) == 2
    assert fragment in _one_error_line(capsys.readouterr().err)


def test_animate_bad_run_folders_are_one_line_and_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["animate", str(tmp_path / "missing")]) == 2
    assert "no such folder" in _one_error_line(capsys.readouterr().err)
    assert main(["animate", str(tmp_path)]) == 2
    assert "not a posectl run folder" in _one_error_line(capsys.readouterr().err)
    (tmp_path / "summary.json").write_text("{}")
    (tmp_path / "trace.csv").write_text("a,b\n1,2\n")
    assert main(["animate", str(tmp_path)]) == 2
    assert "not a posectl trace" in _one_error_line(capsys.readouterr().err)
    file = tmp_path / "summary.json"
    assert main(["animate", str(file)]) == 2
    _one_error_line(capsys.readouterr().err)


def test_animate_mp4_without_an_encoder_is_refused(
    short_run: SavedRun, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setattr(animate, "mp4_encoder", lambda: None)
    assert main(["animate", str(short_run.folder), "--format", "mp4"]) == 2
    assert "no MP4 encoder" in _one_error_line(capsys.readouterr().err)
    assert main(["animate", str(short_run.folder), "--fps", "5"]) == 0
    assert "no MP4 encoder" in capsys.readouterr().err


def test_run_animate_writes_gif_and_mp4_with_the_run(tmp_path: Path) -> None:
    pytest.importorskip("imageio_ffmpeg")
    out = tmp_path / "run"
    status = main(["run", *KINEMATIC, "--goal", "0,0,15", "--out", str(out), "--animate", "-q"])
    assert status == 0
    assert {"summary.json", "trace.csv", "plot.png", "animation.gif", "animation.mp4"} <= {
        path.name for path in out.iterdir()
    }
    with Image.open(out / "animation.gif") as image:
        steps = json.loads((out / "summary.json").read_text())["steps"]
        assert image.n_frames == steps + 1 and image.size == (960, 540)  # a frame per row


def test_run_show_without_a_display_says_so_and_writes_the_animation(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr("sys.platform", "linux")
    out = tmp_path / "run"
    status = main(["run", *KINEMATIC, "--goal", "0,0,15", "--out", str(out), "--show"])
    assert status == 0
    err = capsys.readouterr().err
    notes = [line for line in err.splitlines() if "--show" in line]
    assert len(notes) == 1 and "no display" in notes[0]
    assert (out / "animation.gif").is_file()
    # An unpaced run: without a window there is nothing to wait for.
    assert json.loads((out / "summary.json").read_text())["config"]["run"]["realtime"] is False


def test_run_show_with_a_display_follows_the_run_in_a_window(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    opened: list[live.LiveView] = []

    def open_view(robot: DiffDriveRobot, **options: object) -> live.LiveView:
        figure = Figure(figsize=(9.6, 5.4))
        FigureCanvasAgg(figure)
        view = live.LiveView(figure, robot, e_tol=float(options["e_tol"]),  # type: ignore[arg-type]
                             phi_norm=float(options["phi_norm"]))  # type: ignore[arg-type]  # fmt: skip
        opened.append(view)
        return view

    waited: list[live.LiveView] = []
    monkeypatch.setattr(live, "live_view_unavailable", lambda: None)
    monkeypatch.setattr(live, "open_live_view", open_view)
    monkeypatch.setattr(live, "wait_until_closed", waited.append)
    # The window paces the run to the wall clock; the test has no time for that.
    monkeypatch.setattr(cli_viz.Watch, "realtime", property(lambda self: False))
    out = tmp_path / "run"
    assert main(["run", *KINEMATIC, "--goal", "0.2,0.1,30", "--out", str(out), "--show", "-q"]) == 0
    assert len(opened) == 1 and waited == opened
    view = opened[0]
    summary = json.loads((out / "summary.json").read_text())
    assert view.steps == summary["steps"]
    assert 1 <= view.redraws <= view.steps + 1  # at most every pose: steps + 1 rows
    state = view.state()
    assert state is not None and "reached" in state.result and state.mode == "reached"
    assert not (out / "animation.gif").exists()


def test_the_realtime_pacing_comes_with_a_window(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(live, "live_view_unavailable", lambda: None)
    assert cli_viz.Watch(animate=False, show=True, quiet=True).realtime
    assert not cli_viz.Watch(animate=True, show=False, quiet=True).realtime


def test_the_help_states_the_frame_bound_and_the_default_fps() -> None:
    from posectl.cli_viz import animate_command
    from posectl.views.animate import DEFAULT_FPS, MAX_FRAMES

    assert f"At most {MAX_FRAMES} frames" in (animate_command.help or "")
    fps = next(param for param in animate_command.params if param.name == "fps")
    assert fps.default == DEFAULT_FPS
