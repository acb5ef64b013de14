"""The suite's figures: every path of a setting on one figure, and histograms of time
and errors with the settings overlaid."""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import LineCollection

from ..record.outdir import ResultFiles, result_files
from .execute import BenchResult, CaseResult
from .report import setting_file_names

__all__ = ["HISTOGRAMS", "LABELLED_CASES", "plot_histograms", "plot_paths", "write_figures"]

HISTOGRAMS = (
    ("time_to_goal_s", "time to goal [s]", 1.0),
    ("time_over_bound", "time / wheel bound", 1.0),
    ("position_error_m", "position error [mm]", 1000.0),
    ("heading_error_deg", "heading error [°]", 1.0),
)
"""(metric, axis label, scale) of the histogram panels, in order."""

_LINE_STYLES = ("-", "--", ":", "-.")

LABELLED_CASES = 20
"""Suites of at most this many cases get their case names written at the starts."""


def plot_paths(results: Sequence[CaseResult], title: str, path: Path) -> None:
    """Draw every path of ``results`` on one figure and write it to ``path`` (PNG).

    Each path is shifted so that its goal is at (0, 0): suites whose goals lie far
    apart (``random``, goals up to 1 km from the origin) still share one readable
    frame. Runs that did not reach their goal are drawn in red.
    """
    figure, ax = plt.subplots(figsize=(9, 8), layout="constrained")
    try:
        palette = plt.get_cmap("tab20")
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
                  angles="xy", scale_units="inches", scale=4.0, width=0.003, zorder=3)  # fmt: skip
        if len(results) <= LABELLED_CASES:
            names: dict[tuple[float, float], list[str]] = {}
            for result, (x, y, _) in zip(results, starts, strict=True):
                names.setdefault((round(x, 2), round(y, 2)), []).append(result.case.name)
            for (x, y), at_start in names.items():
                # Cases that start at the same point share one label.
                ax.annotate(", ".join(at_start), (x, y), fontsize=7, xytext=(3, 3),
                            textcoords="offset points")  # fmt: skip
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
        figure.savefig(path, dpi=110)
    finally:
        plt.close(figure)


def _histogram(ax: Axes, bench: BenchResult, metric: str, label: str, scale: float) -> None:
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
    ax.grid(True, alpha=0.3)


def plot_histograms(bench: BenchResult, path: Path) -> None:
    """Histograms of :data:`HISTOGRAMS`, one panel each, every setting overlaid on the
    same bins; written to ``path`` (PNG). Times count reached runs only."""
    figure, axes = plt.subplots(2, 2, figsize=(11, 7.5), layout="constrained")
    try:
        for ax, (metric, label, scale) in zip(axes.flat, HISTOGRAMS, strict=True):
            _histogram(ax, bench, metric, label, scale)
        figure.suptitle(f"posectl bench · {bench.suite.name}", fontsize=11)
        figure.savefig(path, dpi=110)
    finally:
        plt.close(figure)


def write_figures(out: ResultFiles | Path, bench: BenchResult) -> list[Path]:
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
