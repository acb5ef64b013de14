"""The suite's figures: every path of a setting on one figure, and histograms of time
and errors with the settings overlaid."""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib import colormaps
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.colors import to_rgb
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator
from numpy.typing import NDArray

from ..evaluate.metrics import CaseResult
from ..record.outdir import ResultFiles, result_files
from ..views.labels import freeze_layout, place_labels
from .aggregate import BenchRecord, aggregate_bench
from .report import _backends, setting_file_names

__all__ = [
    "HISTOGRAMS",
    "LABELLED_CASES",
    "bench_html",
    "histograms_figure",
    "paths_figure",
    "plot_histograms",
    "plot_paths",
    "write_figures",
]

HISTOGRAMS = (
    ("time_to_goal_s", "time to goal [s]", 1.0),
    ("time_over_bound", "time / wheel bound", 1.0),
    ("position_error_m", "position error [mm]", 1000.0),
    ("heading_error_deg", "heading error [°]", 1.0),
)
"""(metric, axis label, scale) of the histogram panels, in order."""

_LINE_STYLES = ("-", "--", ":", "-.")

_ARROWS_PER_IN = 4.0  # the start headings' quiver scale: a unit arrow is 1/4 inch

LABELLED_CASES = 20
"""Suites of at most this many cases get their case names written at the starts."""


def plot_paths(results: Sequence[CaseResult], title: str, path: Path) -> None:
    """Write :func:`paths_figure` to ``path`` (PNG)."""
    paths_figure(results, title).savefig(path, dpi=110)


def paths_figure(results: Sequence[CaseResult], title: str) -> Figure:
    """Every path of ``results`` on one figure (an Agg canvas of its own).

    Each path is shifted so that its goal is at (0, 0): suites whose goals lie far
    apart (``random``, goals up to 1 km from the origin) still share one readable
    frame. Runs that did not reach their goal are drawn in red.
    """
    figure = Figure(figsize=(9, 8), layout="constrained")
    FigureCanvasAgg(figure)
    ax = figure.add_subplot()
    palette = colormaps["tab20"]
    colors = [palette(i % 20) if r.metrics.reached else "red" for i, r in enumerate(results)]
    goals = np.array([(r.goal.x, r.goal.y) for r in results]).reshape(-1, 2)
    starts = np.array([(r.start.x, r.start.y, r.start.yaw) for r in results]).reshape(-1, 3)
    starts[:, :2] -= goals
    # One collection per kind of mark: a suite of hundreds of runs draws in a
    # fraction of a second.
    ax.add_collection(LineCollection(
        [r.path - goal for r, goal in zip(results, goals, strict=True)], colors=colors,
        linewidths=[1.0 if r.metrics.reached else 1.6 for r in results], alpha=0.8,
        zorder=2,
    ))  # fmt: skip
    ax.scatter(starts[:, 0], starts[:, 1], s=12, c=colors, zorder=3)
    yaw = starts[:, 2]
    ax.quiver(starts[:, 0], starts[:, 1], np.cos(yaw), np.sin(yaw), color=colors,
              angles="xy", scale_units="inches", scale=_ARROWS_PER_IN, width=0.003,
              zorder=3)  # fmt: skip
    ax.autoscale_view()
    ax.plot(0.0, 0.0, marker="*", markersize=14, color="black", zorder=4,
            label="goal (every path shifted to it)")  # fmt: skip
    ax.plot([], [], color="red", label="not reached")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x - x_goal [m]")
    ax.set_ylabel("y - y_goal [m]")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    ax.set_title(title, fontsize=10)
    if len(results) <= LABELLED_CASES:
        _label_starts(figure, ax, results, starts, colors)
    return figure


def _label_starts(
    figure: Figure, ax: Axes, results: Sequence[CaseResult], starts: NDArray[np.float64],
    colors: list[Any],
) -> None:  # fmt: skip
    """Case names at the starts, placed apart (many cases start at the goal or near
    it); cases that start at the same point share one label."""
    names: dict[tuple[float, float], list[str]] = {}
    shades: dict[tuple[float, float], Any] = {}
    for result, (x, y, _), color in zip(results, starts, colors, strict=True):
        key = (round(float(x), 2), round(float(y), 2))
        names.setdefault(key, []).append(result.case.name)
        shades.setdefault(key, color)
    # The start dots and heading arrows as drawn (quiver: 1 / _ARROWS_PER_IN inches long).
    marks = [(float(x), float(y), math.cos(yaw) / _ARROWS_PER_IN, math.sin(yaw) / _ARROWS_PER_IN)
             for x, y, yaw in starts]  # fmt: skip
    # The goal's star, 14 points across: four arms of 7 points.
    arm = 7 / 72
    marks += [
        (0.0, 0.0, arm, 0.0),
        (0.0, 0.0, -arm, 0.0),
        (0.0, 0.0, 0.0, arm),
        (0.0, 0.0, 0.0, -arm),
    ]
    freeze_layout(figure)
    # Darker than the path colours, so that light ones (tab20's pastels) stay readable.
    text_colors = [tuple(0.6 * c for c in to_rgb(shades[key])) for key in names]
    place_labels(ax, list(names), [", ".join(group) for group in names.values()],
                 colors=text_colors, fontsize=7, marks=marks)  # fmt: skip


def _histogram(ax: Axes, bench: BenchRecord, metric: str, label: str, scale: float) -> None:
    values = {
        s.label: np.array(
            [v * scale for r in bench.of(s.label) if math.isfinite(v := getattr(r.metrics, metric))]
        )
        for s in bench.settings
    }
    pooled = np.concatenate([v for v in values.values() if len(v)] or [np.zeros(0)])
    if not len(pooled):
        ax.text(0.5, 0.5, "no reached run", ha="center", va="center", transform=ax.transAxes)
    else:
        low, high = float(pooled.min()), float(pooled.max())
        bins = np.linspace(low, high if high > low else low + 1.0, 25)
        for index, (name, data) in enumerate(values.items()):
            if len(data):
                # Settings that agree draw on top of each other: the line styles
                # keep each one visible.
                ax.hist(data, bins=bins.tolist(), histtype="step", label=name,
                        linewidth=2.2 - 0.4 * (index % 4),
                        linestyle=_LINE_STYLES[index % len(_LINE_STYLES)])  # fmt: skip
        ax.legend(fontsize=7)
    ax.set_xlabel(label)
    ax.set_ylabel("runs")
    ax.yaxis.set_major_locator(MaxNLocator(integer=True))  # counts: no 2.5 runs
    ax.grid(True, alpha=0.3)


def plot_histograms(bench: BenchRecord, path: Path) -> None:
    """Write :func:`histograms_figure` to ``path`` (PNG)."""
    histograms_figure(bench).savefig(path, dpi=110)


def histograms_figure(bench: BenchRecord) -> Figure:
    """Histograms of :data:`HISTOGRAMS`, one panel each, every setting overlaid on the
    same bins (an Agg canvas of its own). Times count reached runs only."""
    figure = Figure(figsize=(11, 7.5), layout="constrained")
    FigureCanvasAgg(figure)
    for ax, (metric, label, scale) in zip(
        figure.subplots(2, 2).flat, HISTOGRAMS, strict=True
    ):  # fmt: skip
        _histogram(ax, bench, metric, label, scale)
    figure.suptitle(f"posectl bench · {bench.suite.name}", fontsize=11)
    return figure


def write_figures(out: ResultFiles | Path, bench: BenchRecord) -> list[Path]:
    """Write ``paths-SETTING.png`` for every setting and ``histograms.png`` into ``out``
    (a folder or its :class:`ResultFiles`), each atomically; returns the figures
    written (one that fails is recorded in ``out.missing``)."""
    files = result_files(out)
    names = setting_file_names(bench.settings)
    written = []
    for setting in bench.settings:
        results = bench.of(setting.label)
        reached = sum(1 for r in results if r.metrics.reached)
        title = (
            f"posectl bench · {bench.suite.name} · setting {setting.label} · "
            f"{reached}/{len(results)} reached"
        )
        name = f"paths-{names[setting.label]}.png"
        if files.attempt(name, functools.partial(plot_paths, results, title)):
            written.append(files.folder / name)
    if files.attempt("histograms.png", lambda p: plot_histograms(bench, p)):
        written.append(files.folder / "histograms.png")
    return written


def bench_html(bench: BenchRecord) -> str:
    """A bench in a notebook: each setting's reached count, median and p90 of every
    metric side by side, and the histograms figure."""
    from ..views.notebook import figure_png, html_block, html_table
    from .report import setting_rows

    aggregates = aggregate_bench(bench)
    tables = [setting_rows(a) for a in aggregates]
    header = ["metric", *(f"{a.label}: median (p90)" for a in aggregates)]
    rows = [
        [name, *(f"{t[i][1]} ({t[i][2]})" if t[i][2] else t[i][1] for t in tables)]
        for i, (name, *_) in enumerate(tables[0])
    ] if tables else []  # fmt: skip
    reached = sum(a.reached for a in aggregates)
    headline = (
        f"posectl bench: {bench.suite.name}, {reached}/{len(bench.results)} runs reached "
        f"({len(bench.suite.cases)} cases × {len(bench.settings)} settings on "
        f"{', '.join(_backends(bench))})"
    )
    pngs = [figure_png(histograms_figure(bench))] if bench.results else []
    return html_block(headline, [html_table(rows, header)], pngs,
                      ok=reached == len(bench.results))  # fmt: skip
