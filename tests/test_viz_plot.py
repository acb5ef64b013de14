"""plot.png: the panels, what each one holds, and `posectl plot` reproducing it."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from _viz_fixtures import SavedRun, nearest_in_patch, saved_run
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from PIL import Image

from posectl.cli import main
from posectl.record.files import PLOT
from posectl.views.plot import PANELS, make_figure, outline_indices, plot_run


@pytest.fixture(scope="module")
def turn_run(tmp_path_factory: pytest.TempPathFactory) -> SavedRun:
    return saved_run(tmp_path_factory.mktemp("turn"), (0.6, 0.3, 90.0))


@pytest.fixture(scope="module")
def figure(turn_run: SavedRun) -> Figure:
    return make_figure(turn_run.trace, turn_run.summary)


def _panel(figure: Figure, title: str) -> Axes:
    matches = [ax for ax in figure.axes if ax.get_title(loc="left") == title]
    assert len(matches) == 1, title
    return matches[0]


def test_the_figure_has_the_panels_in_order(figure: Figure) -> None:
    titles = [ax.get_title(loc="left") for ax in figure.axes if ax.get_title(loc="left")]
    assert tuple(titles) == PANELS
    assert PANELS == ("path", "position error", "heading error", "wheel speeds", "body velocity")


def test_error_panels_are_linear_inside_their_tolerance_band(
    figure: Figure, turn_run: SavedRun
) -> None:
    control = turn_run.summary.config["control"]
    for title, band in (
        ("position error", control["e_tol"]),
        ("heading error", control["yaw_tol"]),
    ):
        ax = _panel(figure, title)
        assert ax.get_yscale() == "symlog"
        assert ax.yaxis.get_transform().linthresh == pytest.approx(band)
        # The band itself is drawn: a patch spanning exactly -band..+band in y.
        spans = [
            patch.get_path().transformed(patch.get_patch_transform()).get_extents()
            for patch in ax.patches
        ]
        assert any(
            math.isclose(span.y0, -band) and math.isclose(span.y1, band) for span in spans
        ), title


def test_the_rotate_regime_is_shaded_where_the_trace_rotates(
    figure: Figure, turn_run: SavedRun
) -> None:
    t, modes = turn_run.trace["t"], turn_run.trace.modes()
    begin = t[modes.index("rotate")]
    for title in PANELS[1:]:
        ax = _panel(figure, title)
        handles, labels = ax.get_legend_handles_labels()
        assert "rotate regime" in labels, title
        shade = handles[labels.index("rotate regime")]
        x0 = shade.get_path().transformed(shade.get_patch_transform()).get_extents().x0
        assert x0 == pytest.approx(begin), title


def test_wheel_panel_shows_phi_norm_and_both_stages(figure: Figure, turn_run: SavedRun) -> None:
    phi_norm = turn_run.summary.config["control"]["phi_norm"]
    ax = _panel(figure, "wheel speeds")
    levels = {
        round(float(line.get_ydata()[0]), 6)
        for line in ax.lines
        if len(set(np.asarray(line.get_ydata(), dtype=float))) == 1
    }
    assert {phi_norm, -phi_norm} <= levels
    labels = ax.get_legend_handles_labels()[1]
    assert sum("before" in label for label in labels) == 2
    assert sum("sent" in label for label in labels) == 2


def test_path_panel_draws_outlines_and_a_goal_zoom(figure: Figure, turn_run: SavedRun) -> None:
    ax = _panel(figure, "path")
    # Start, goal and final robot, plus the outlines on the way: 4 patches each.
    assert len(ax.patches) >= 4 * 4
    insets = [child for child in ax.child_axes if "goal zoom" in child.get_title()]
    assert len(insets) == 1
    x0, x1 = insets[0].get_xlim()
    assert x0 < 0.6 < x1
    # Everything travelled is inside the view.
    x_lo, x_hi = ax.get_xlim()
    y_lo, y_hi = ax.get_ylim()
    x, y = turn_run.trace["x"], turn_run.trace["y"]
    assert x_lo < x.min() and x.max() < x_hi and y_lo < y.min() and y.max() < y_hi


def test_the_final_robot_is_drawn_at_the_final_pose(turn_run: SavedRun) -> None:
    figure = make_figure(turn_run.trace, turn_run.summary)
    figure.canvas.draw()
    image = np.asarray(figure.canvas.buffer_rgba())  # type: ignore[attr-defined]
    ax = _panel(figure, "path")
    x, y, yaw = (turn_run.trace[name][-1] for name in ("x", "y", "yaw"))
    half_track = turn_run.summary.robot.half_track
    height = image.shape[0]
    for sign in (1, -1):
        wx, wy = x - sign * half_track * math.sin(yaw), y + sign * half_track * math.cos(yaw)
        px, py = ax.transData.transform((wx, wy))
        assert nearest_in_patch(image, round(px), round(height - py), "tab:blue", 1) < 12


def test_outlines_follow_turns_on_the_spot() -> None:
    x = np.zeros(50)
    yaw = np.linspace(0.0, math.pi, 50)
    assert outline_indices(x, x, spacing=0.3) == []
    turning = outline_indices(x, x, spacing=0.3, yaw=yaw, turn_radius=0.24)
    assert len(turning) == 2 and all(0 < i < 49 for i in turning)


def test_posectl_plot_reproduces_the_run_figure(turn_run: SavedRun, tmp_path: Path) -> None:
    written = Image.open(turn_run.folder / PLOT)
    again = tmp_path / "again.png"
    assert main(["plot", str(turn_run.folder), "-o", str(again)]) == 0
    assert written.size == Image.open(again).size == (1540, 935)
    assert np.array_equal(np.asarray(written), np.asarray(Image.open(again)))


def test_a_figure_of_a_run_that_went_nowhere_still_draws(tmp_path: Path) -> None:
    run = saved_run(tmp_path, (0.0, 0.0, 0.0))
    plot_run(run.trace, run.summary, tmp_path / "p.png")
    assert Image.open(tmp_path / "p.png").size == (1540, 935)


def test_a_trace_cut_at_a_line_end_is_refused_against_the_summarys_steps(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run = saved_run(tmp_path / "run", (2.0, 1.0, 90.0))
    trace = run.folder / "trace.csv"
    lines = trace.read_text(encoding="utf-8").splitlines(keepends=True)
    trace.write_text("".join(lines[: len(lines) // 2]), encoding="utf-8")  # whole rows
    assert main(["plot", str(run.folder), "-o", str(tmp_path / "p.png")]) == 2
    err = capsys.readouterr().err.strip()
    rows = len(lines) // 2 - 1
    assert err.startswith("posectl: error: ") and len(err.splitlines()) == 1, err
    assert f"{rows} rows, but summary.json says {len(lines) - 2} steps" in err, err
    assert not (tmp_path / "p.png").exists()
