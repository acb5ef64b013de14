"""The sweep's figures: maps for two axes, lines with bands for one.

Two axes
    ``heatmap-success.png`` (success rate) and ``heatmap-time.png`` (median time over
    the wheel bound), one cell per grid point (a scatter of the points for random
    axes); the points where the gain check (:func:`posectl.run.config_warnings`)
    predicts trouble (the literal law's straight approach unstable from K = 1,
    orbits from pi/2, K3 dt >= 1 overshooting) are hatched and outlined, so that the
    measured map can be read against the prediction.
One axis
    ``line-metrics.png``: per metric the median over the cases with its p10-p90 band,
    and the success rate; the predicted region shaded.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.patches import Patch
from numpy.typing import NDArray

from .axes import Axis
from .plan import SweepPlan
from .sink import PointAggregate

__all__ = ["HEATMAPS", "LINE_METRICS", "write_figures"]

HEATMAPS = (
    ("success", "success rate", "success_rate", "viridis"),
    ("time", "median time / wheel bound (reached runs)", "time_over_bound", "magma_r"),
)
"""(file suffix, title, quantity, colour map) of the two-axis maps."""

LINE_METRICS = (
    ("time_over_bound", "time / wheel bound", 1.0),
    ("position_error_m", "position error [mm]", 1000.0),
    ("heading_error_deg", "heading error [°]", 1.0),
    ("direction_reversals", "direction reversals", 1.0),
    ("path_length_m", "path length [m]", 1.0),
)
"""(metric, axis label, scale) of the one-axis panels, after the success rate."""

_HATCH = "////"


def _label(axis: Axis) -> str:
    return f"{axis.name} [{axis.unit}]" if axis.unit else axis.name


def _quantity(aggregates: Sequence[PointAggregate], size: int, name: str) -> NDArray[np.float64]:
    values = np.full(size, np.nan)
    for a in aggregates:
        values[a.point] = a.success_rate if name == "success_rate" else a.stats[name][1]
    return values


def _edges(centres: NDArray[np.float64], log: bool) -> NDArray[np.float64]:
    """Cell edges around grid values (midpoints; in the logarithm for log axes)."""
    if len(centres) == 1:
        factors = np.array([0.9, 1.1]) if log else np.array([-0.5, 0.5])
        edges: NDArray[np.float64] = centres[0] * factors if log else centres[0] + factors
        return edges
    c = np.log(centres) if log else centres
    inner = (c[1:] + c[:-1]) / 2.0
    edges = np.concatenate([[2 * c[0] - inner[0]], inner, [2 * c[-1] - inner[-1]]])
    return np.exp(edges) if log else edges


def _heatmap(
    plan: SweepPlan, values: NDArray[np.float64], unstable: NDArray[np.bool_], title: str,
    cmap: str, path: Path, *, rate: bool,
) -> None:  # fmt: skip
    ax_x, ax_y = plan.axes[0], plan.axes[1]
    figure, ax = plt.subplots(figsize=(7.5, 6), layout="constrained")
    try:
        low, high = (0.0, 1.0) if rate else (None, None)
        if not ax_x.random and not ax_y.random:
            xs, ys = ax_x.grid(), ax_y.grid()
            grid = values.reshape(len(xs), len(ys)).T
            mesh = ax.pcolormesh(
                _edges(xs, ax_x.log), _edges(ys, ax_y.log), np.ma.masked_invalid(grid),
                cmap=cmap, shading="flat", vmin=low, vmax=high,
            )  # fmt: skip
            mask = unstable.reshape(len(xs), len(ys)).T
            if mask.any():  # hatch the flagged cells whole
                cells = ax.pcolor(
                    _edges(xs, ax_x.log), _edges(ys, ax_y.log), np.ma.masked_where(~mask, mask),
                    shading="flat", cmap="Greys",
                )  # fmt: skip
                cells.set_facecolor("none")
                cells.set_edgecolor("0.15")
                cells.set_linewidth(0.0)
                cells.set_hatch(_HATCH)
        else:
            x, y = plan.points[:, 0], plan.points[:, 1]
            mesh = ax.scatter(x, y, c=values, cmap=cmap, s=28, vmin=low, vmax=high)  # type: ignore[assignment]
            ax.scatter(x[unstable], y[unstable], marker="x", color="black", s=14, linewidths=0.8)
        figure.colorbar(mesh, ax=ax, label=title)
        ax.set_xscale("log" if ax_x.log else "linear")
        ax.set_yscale("log" if ax_y.log else "linear")
        ax.set_xlabel(_label(ax_x))
        ax.set_ylabel(_label(ax_y))
        ax.set_title(f"{title}\n{plan.suite.name}, {len(plan.suite.cases)} cases per point")
        ax.legend(
            handles=[Patch(facecolor="none", edgecolor="black", hatch=_HATCH,
                           label="gain check predicts trouble")],
            loc="upper right", fontsize=8, framealpha=0.8,
        )  # fmt: skip
        figure.savefig(path, dpi=110)
    finally:
        plt.close(figure)


def _shade(ax: Axes, xs: NDArray[np.float64], unstable: NDArray[np.bool_]) -> None:
    edges = _edges(xs, False) if len(xs) else xs
    for i in np.nonzero(unstable)[0]:
        ax.axvspan(edges[i], edges[i + 1], color="0.85", zorder=0, lw=0)


def _lines(
    plan: SweepPlan, aggregates: Sequence[PointAggregate], unstable: NDArray[np.bool_], path: Path
) -> None:
    axis = plan.axes[0]
    order = np.argsort(plan.points[:, 0], kind="stable")
    xs = plan.points[order, 0]
    by_point = {a.point: a for a in aggregates}
    panels = len(LINE_METRICS) + 1
    figure, axes = plt.subplots(panels, 1, figsize=(7.5, 2.0 * panels), sharex=True,
                                layout="constrained")  # fmt: skip
    try:
        rate = np.array([by_point[p].success_rate if p in by_point else math.nan for p in order])
        axes[0].plot(xs, rate, marker=".", color="C0")
        axes[0].set_ylabel("success rate")
        axes[0].set_ylim(-0.05, 1.05)
        for ax, (name, label, scale) in zip(axes[1:], LINE_METRICS, strict=True):
            stats = (
                np.array(
                    [by_point[p].stats[name] if p in by_point else (math.nan,) * 3 for p in order]
                ).reshape(-1, 3)
                * scale
            )
            ax.fill_between(xs, stats[:, 0], stats[:, 2], color="C1", alpha=0.3,
                            label="p10-p90", lw=0)  # fmt: skip
            ax.plot(xs, stats[:, 1], color="C1", marker=".", label="median")
            ax.set_ylabel(label)
        axes[1].legend(loc="upper left", fontsize=8)
        for ax in axes:
            _shade(ax, xs, unstable[order])
            ax.set_xscale("log" if axis.log else "linear")
            ax.grid(alpha=0.3)
        axes[-1].set_xlabel(_label(axis))
        axes[0].set_title(
            f"{plan.suite.name}, {len(plan.suite.cases)} cases per point; grey: the gain check "
            "predicts trouble"
        )
        figure.savefig(path, dpi=100)
    finally:
        plt.close(figure)


def write_figures(
    out: Path, plan: SweepPlan, aggregates: Sequence[PointAggregate], unstable: Sequence[bool]
) -> list[Path]:
    """Write the figures that fit the sweep's axes into ``out``; their paths."""
    flags = np.array(unstable, dtype=bool)
    written: list[Path] = []
    if len(plan.axes) == 2:
        for suffix, title, quantity, cmap in HEATMAPS:
            path = out / f"heatmap-{suffix}.png"
            values = _quantity(aggregates, len(plan.points), quantity)
            _heatmap(plan, values, flags, title, cmap, path, rate=quantity == "success_rate")
            written.append(path)
    elif len(plan.axes) == 1:
        path = out / "line-metrics.png"
        _lines(plan, aggregates, flags, path)
        written.append(path)
    return written
