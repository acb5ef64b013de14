"""The animation: which rows become frames, what a frame shows, and the files."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest
from _viz_fixtures import SavedRun, nearest_in_patch, saved_run
from PIL import Image, ImageSequence

from posectl.errors import ConfigError
from posectl.record.summary import RunSummary
from posectl.record.trace import Trace
from posectl.views import animate
from posectl.views.animate import (
    HOLD_S,
    MAX_FRAMES,
    frame_state,
    plan_frames,
    render_frames,
    run_scene,
    scene_spec,
    write_animation,
)
from posectl.views.drawing import REGIME_COLORS
from posectl.views.gif import gif_durations_ms

FRAME_SHAPE = (540, 960, 3)


@pytest.fixture(scope="module")
def turn_run(tmp_path_factory: pytest.TempPathFactory) -> SavedRun:
    """9 s: translate to (0.6, 0.3), then turn on the spot to 90 degrees."""
    return saved_run(tmp_path_factory.mktemp("turn"), (0.6, 0.3, 90.0))


# -- frame plan -------------------------------------------------------------------


def test_real_time_plan_has_one_frame_per_period_and_ends_on_the_last_row() -> None:
    t = np.arange(0.0, 9.0 + 1e-9, 0.05)  # 181 rows, 9 s
    plan = plan_frames(t, fps=20)
    assert len(plan) == 181
    assert plan.speed == 1.0 and not plan.capped
    assert plan.rows[0] == 0 and plan.rows[-1] == len(t) - 1
    assert np.all(np.diff(plan.rows) >= 0)
    np.testing.assert_allclose(np.diff(plan.times), 0.05)


def test_speed_and_fps_change_the_frame_count() -> None:
    t = np.arange(0.0, 9.0 + 1e-9, 0.05)
    assert len(plan_frames(t, fps=10)) == 91
    assert len(plan_frames(t, fps=20, speed=3.0)) == 61
    # Slow motion repeats rows: 0.5x at 20 fps is a frame every 25 ms of 50 ms rows.
    slow = plan_frames(t, fps=20, speed=0.5)
    assert len(slow) == 361
    assert slow.rows[1] == 0 and slow.rows[2] == 1


def test_a_frame_time_between_rows_shows_the_row_before() -> None:
    t = np.array([0.0, 0.3, 0.6, 0.9])
    plan = plan_frames(t, fps=5)  # every 0.2 s: 0, 0.2, 0.4, 0.6, 0.8, and the end 0.9
    assert plan.rows.tolist() == [0, 0, 1, 2, 2, 3]


def test_a_long_run_is_capped_at_the_frame_bound_and_plays_faster() -> None:
    t = np.arange(0.0, 60.0 + 1e-9, 0.05)  # a 60 s timeout: 1201 frames at real time
    plan = plan_frames(t, fps=20)
    assert len(plan) <= MAX_FRAMES
    assert len(plan) >= MAX_FRAMES - 1
    assert plan.capped
    assert plan.speed == pytest.approx(60.0 * 20 / (MAX_FRAMES - 1))
    assert plan.rows[-1] == len(t) - 1


def test_a_single_row_trace_is_one_frame() -> None:
    plan = plan_frames(np.array([0.0]))
    assert len(plan) == 1 and plan.rows.tolist() == [0]


@pytest.mark.parametrize(
    ("speed", "fps"),
    [(0.0, 20), (-1.0, 20), (math.nan, 20), (math.inf, 20), (1.0, 0), (1.0, 51), (1.0, 2.5)],
)
def test_bad_speed_or_fps_is_refused(speed: float, fps: int) -> None:
    with pytest.raises(ConfigError):
        plan_frames(np.array([0.0, 1.0]), speed=speed, fps=fps)


def test_gif_delays_are_whole_centiseconds_that_do_not_drift() -> None:
    durations = gif_durations_ms(90, 30, hold_s=0.0)
    assert all(d % 10 == 0 for d in durations)
    assert sum(durations[:30]) == 1000 and sum(durations) == 3000
    held = gif_durations_ms(3, 20, hold_s=HOLD_S)
    assert held == [50, 50, 50 + round(HOLD_S * 1000)]


# -- what a frame shows ------------------------------------------------------------


def _wheel_centres(x: float, y: float, yaw: float, half_track: float) -> list[tuple[float, float]]:
    return [
        (x - half_track * math.sin(yaw), y + half_track * math.cos(yaw)),
        (x + half_track * math.sin(yaw), y - half_track * math.cos(yaw)),
    ]


def test_frames_have_the_stated_size_and_differ_from_each_other(turn_run: SavedRun) -> None:
    plan = plan_frames(turn_run.trace["t"], fps=2)
    frames = list(render_frames(turn_run.trace, turn_run.summary, plan))
    assert len(frames) == len(plan) == 19
    for frame in frames:
        assert frame.shape == FRAME_SHAPE and frame.dtype == np.uint8
    for before, after in itertools.pairwise(frames):
        assert np.count_nonzero(np.any(before != after, axis=-1)) > 100
    # Not blank: the background is white but a frame holds many colours.
    assert len(np.unique(frames[0].reshape(-1, 3), axis=0)) > 20


def test_the_robot_is_drawn_where_the_trace_says_it_is(turn_run: SavedRun) -> None:
    trace, summary = turn_run.trace, turn_run.summary
    scene = run_scene(scene_spec(trace, summary))
    modes = trace.modes()
    robot = scene.spec.robot
    x, y, yaw = trace["x"], trace["y"], trace["yaw"]
    rotate_row = modes.index("rotate") + 5
    checked = 0
    for row in (0, 40, rotate_row, len(trace) - 1):
        frame = scene.render(frame_state(trace, row))
        colour = REGIME_COLORS[modes[row]]
        for wx, wy in _wheel_centres(x[row], y[row], yaw[row], robot.half_track):
            column, pixel_row = scene.world_to_pixel(wx, wy)
            assert nearest_in_patch(frame, column, pixel_row, colour, radius=0) < 12, (row, wx, wy)
        # The heading arrow points forward: its shaft is ahead of the body, not behind.
        ahead = scene.world_to_pixel(
            x[row] + 0.3 * math.cos(yaw[row]), y[row] + 0.3 * math.sin(yaw[row])
        )
        behind = scene.world_to_pixel(
            x[row] - 0.3 * math.cos(yaw[row]), y[row] - 0.3 * math.sin(yaw[row])
        )
        assert nearest_in_patch(frame, *ahead, colour, radius=1) < 12, row
        assert nearest_in_patch(frame, *behind, colour, radius=1) > 60, row
        checked += 1
    assert checked == 4


def test_the_robot_leaves_where_it_was_and_its_trail_stays(turn_run: SavedRun) -> None:
    trace, summary = turn_run.trace, turn_run.summary
    scene = run_scene(scene_spec(trace, summary))
    first = scene.render(frame_state(trace, 0))
    later = scene.render(frame_state(trace, 60))
    start_wheel = _wheel_centres(0.0, 0.0, 0.0, scene.spec.robot.half_track)[0]
    column, row = scene.world_to_pixel(*start_wheel)
    blue = REGIME_COLORS["translate"]
    assert nearest_in_patch(first, column, row, blue, radius=0) < 12
    assert nearest_in_patch(later, column, row, blue, radius=0) > 60
    # A point of the path already travelled is on the trail in the later frame only.
    trail_point = scene.world_to_pixel(trace["x"][30], trace["y"][30])
    trail = "#34495e"
    assert nearest_in_patch(later, *trail_point, trail, radius=1) < 40
    assert nearest_in_patch(first, *trail_point, trail, radius=1) > 100


def test_the_readout_changes_with_the_regime(turn_run: SavedRun) -> None:
    trace = turn_run.trace
    modes = trace.modes()
    scene = run_scene(scene_spec(trace, turn_run.summary))
    translate = frame_state(trace, 10)
    rotate = frame_state(trace, modes.index("rotate") + 2)
    scene.update(translate)
    assert scene._values[1].get_text() == "translate"
    assert f"{translate.t:7.2f} s" in scene._values[0].get_text()
    scene.update(rotate)
    assert scene._values[1].get_text() == "rotate"
    assert scene._values[1].get_color() == REGIME_COLORS["rotate"]


def test_the_trace_goal_is_used_when_the_summary_has_none(turn_run: SavedRun) -> None:
    data = {key: value for key, value in turn_run.summary.to_dict().items() if key != "goal"}
    summary = RunSummary.from_dict(data, trace=turn_run.trace)
    spec = scene_spec(turn_run.trace, summary)
    assert spec.goal[0] == pytest.approx(0.6) and spec.goal[1] == pytest.approx(0.3)
    assert spec.goal[2] == pytest.approx(math.pi / 2)


# -- the files --------------------------------------------------------------------


def test_gif_and_mp4_hold_the_rendered_frames(turn_run: SavedRun, tmp_path: Path) -> None:
    imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg")
    result = write_animation(turn_run.trace, turn_run.summary, tmp_path, fps=2)
    gif, mp4 = tmp_path / "animation.gif", tmp_path / "animation.mp4"
    assert result.paths == [gif, mp4]
    assert result.frames == 19 and result.size == (960, 540) and not result.capped
    assert result.render_fps > 1.0
    plan = plan_frames(turn_run.trace["t"], fps=2)
    rendered = list(render_frames(turn_run.trace, turn_run.summary, plan))
    with Image.open(gif) as image:
        assert image.size == (960, 540)
        assert image.n_frames == result.frames
        assert image.info.get("loop") == 0
        durations = []
        for index, frame in enumerate(ImageSequence.Iterator(image)):
            durations.append(frame.info["duration"])
            if index in (0, 9, 18):
                decoded = np.asarray(frame.convert("RGB"))
                # One palette for all frames: the decoded frame is the rendered one,
                # but for a few antialiased edge pixels.
                difference = np.abs(decoded.astype(int) - rendered[index].astype(int))
                assert np.mean(difference) < 1.0, index
    assert durations[:-1] == [500] * 18
    assert durations[-1] == 500 + round(HOLD_S * 1000)
    frames, _seconds = imageio_ffmpeg.count_frames_and_secs(str(mp4))
    assert frames == result.frames + round(HOLD_S * 2)


def test_without_an_encoder_both_writes_the_gif_and_says_so(
    turn_run: SavedRun, tmp_path: Path
) -> None:
    result = write_animation(
        turn_run.trace, turn_run.summary, tmp_path, fps=2, encoder=lambda: None
    )
    assert result.paths == [tmp_path / "animation.gif"]
    assert not (tmp_path / "animation.mp4").exists()
    assert any("no MP4 encoder" in note for note in result.notes)
    with pytest.raises(ConfigError, match="no MP4 encoder"):
        write_animation(turn_run.trace, turn_run.summary, tmp_path, fmt="mp4", encoder=lambda: None)


def test_format_gif_writes_no_mp4(turn_run: SavedRun, tmp_path: Path) -> None:
    result = write_animation(turn_run.trace, turn_run.summary, tmp_path, fps=2, fmt="gif")
    assert [p.name for p in result.paths] == ["animation.gif"]
    assert not (tmp_path / "animation.mp4").exists()


def test_a_capped_animation_notes_the_speed_it_used(turn_run: SavedRun, tmp_path: Path) -> None:
    result = write_animation(turn_run.trace, turn_run.summary, tmp_path, fmt="gif", max_frames=12)
    assert result.frames == 12 and result.capped
    assert result.speed == pytest.approx(9.0 * 20 / 11)
    assert any("played at" in note for note in result.notes)
    with Image.open(tmp_path / "animation.gif") as image:
        assert image.n_frames == 12


@pytest.mark.parametrize(
    "options",
    [{"speed": 0.0}, {"speed": -2.0}, {"fps": 0}, {"fps": 120}, {"fmt": "avi"}],
)
def test_bad_options_are_refused_before_anything_is_written(
    turn_run: SavedRun, tmp_path: Path, options: dict[str, object]
) -> None:
    with pytest.raises(ConfigError):
        write_animation(turn_run.trace, turn_run.summary, tmp_path, **options)  # type: ignore[arg-type]
    assert list(tmp_path.iterdir()) == []


def test_an_empty_trace_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="no rows"):
        write_animation(Trace(), {}, tmp_path)


def test_no_imageio_ffmpeg_means_no_encoder(monkeypatch: pytest.MonkeyPatch) -> None:
    import sys

    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)  # import now fails
    assert animate.mp4_encoder() is None
