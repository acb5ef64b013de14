"""No text over text: the run figure, the animation's frames and the bench paths figure
are drawn, and every pair of visible texts is checked for intersecting boxes
(``Text.get_window_extent`` on the drawn canvas); no text is cut at the figure's edge."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest
from _viz_fixtures import SavedRun, drawn_texts, overlapping_texts, saved_run, texts_outside
from matplotlib.figure import Figure

from posectl.bench import parse_settings, resolve_suite, run_bench
from posectl.bench.plots import paths_figure
from posectl.config import load_config
from posectl.jobs import run, run_to_folder, summary_of
from posectl.record.files import load_run
from posectl.record.summary import RunSummary
from posectl.record.trace import Trace
from posectl.views.animate import plan_frames, render_frames, run_scene, scene_spec
from posectl.views.plot import make_figure

KINEMATIC = load_config(overrides={"run": {"backend": "kinematic"}})


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, SavedRun]:
    """The default MuJoCo run (the one the README shows), a kinematic turn on the spot,
    and a timeout far from the goal."""
    folder = tmp_path_factory.mktemp("mujoco")
    run_to_folder(load_config(), folder)
    files = load_run(folder)
    return {
        "mujoco": SavedRun(folder, files.trace, files.summary),
        "turn": saved_run(tmp_path_factory.mktemp("turn"), (0.0, 0.0, 120.0)),
        "timeout": saved_run(tmp_path_factory.mktemp("late"), (-3.0, 2.0, -90.0), time_limit=2.0),
    }


def _assert_clean(figure: Figure) -> None:
    assert len(drawn_texts(figure)) > 10  # the check sees the figure's texts
    assert overlapping_texts(figure) == []
    assert texts_outside(figure) == []


@pytest.mark.parametrize("name", ["mujoco", "turn", "timeout"])
def test_the_run_figure_has_no_text_over_text(runs: dict[str, SavedRun], name: str) -> None:
    figure = make_figure(runs[name].trace, runs[name].summary)
    figure.canvas.draw()
    _assert_clean(figure)


@pytest.mark.parametrize("name", ["mujoco", "turn", "timeout"])
@pytest.mark.parametrize("measured", [False, True])
def test_animation_frames_have_no_text_over_text(
    runs: dict[str, SavedRun], name: str, measured: bool
) -> None:
    saved = runs[name]
    # The measured-speed title takes two lines; both layouts are checked.
    spec = replace(scene_spec(saved.trace, saved.summary), measured=measured)
    scene = run_scene(spec)
    plan = plan_frames(saved.trace["t"], max_frames=6)
    frames = render_frames(saved.trace, saved.summary, plan, scene=scene, copy=False)
    for index, _ in enumerate(frames):
        if index in (0, len(plan) // 2, len(plan) - 1):  # the last one has the outcome
            _assert_clean(scene.figure)
    assert "from the goal" in scene.figure.axes[1].texts[-1].get_text()


def test_the_detector_sees_an_overlap() -> None:
    figure = make_figure(*_one_run())
    figure.axes[0].text(0.5, 0.5, "over", transform=figure.axes[0].transAxes)
    figure.axes[0].text(0.5, 0.5, "under", transform=figure.axes[0].transAxes)
    figure.canvas.draw()
    assert ("over", "under") in overlapping_texts(figure)


def _one_run() -> tuple[Trace, RunSummary]:
    result = run(KINEMATIC)
    return result.trace, summary_of(result, KINEMATIC)


def test_bench_paths_labels_are_placed_apart() -> None:
    # The reference suite: five cases start at the goal or within millimetres of it.
    bench = run_bench(resolve_suite("reference"), parse_settings(["pinv"], KINEMATIC), jobs=1)
    figure = paths_figure(bench.results, "reference")
    figure.canvas.draw()
    texts = [text.get_text() for text in drawn_texts(figure)]
    assert "rotate-90, rotate-180, across-seam" in texts and "tiny-move" in texts
    _assert_clean(figure)


def test_bench_paths_with_many_cases_stay_unlabelled(tmp_path: Path) -> None:
    bench = run_bench(resolve_suite("random:30:1"), parse_settings(["pinv"], KINEMATIC), jobs=1)
    figure = paths_figure(bench.results, "random")
    figure.canvas.draw()
    _assert_clean(figure)
