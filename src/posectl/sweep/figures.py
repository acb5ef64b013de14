"""The sweep's figures: maps for two axes, lines with bands for one.

Two axes
    ``heatmap-success.png`` (success rate), ``heatmap-time.png`` (median time over
    the wheel bound) and ``heatmap-path.png`` (p90 of path over straight line, on a
    log scale), one cell per grid point (a scatter of the points for random axes).
    The regimes the gain check (:func:`posectl.jobs.config_warnings`) predicts are
    hatched apart (:mod:`posectl.sweep.predicted`): the literal law's straight
    approach unstable from K = 1 (the robot spirals in), orbits or runaways from
    pi/2, and any other warning (K3 dt >= 1, ...), so that the measured map can be
    read against the prediction.
One axis
    ``line-metrics.png``: per metric the median over the cases with its p10-p90 band,
    and the success rate; each predicted regime shaded in its own grey.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # files only

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.cm import ScalarMappable
from matplotlib.colors import LogNorm, Normalize
from matplotlib.layout_engine import ConstrainedLayoutEngine
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.ticker import FuncFormatter
from numpy.typing import NDArray

from ..record.outdir import ResultFiles, result_files
from .axes import Axis
from .plan import MAX_CELLS, MAX_LINE, MAX_SCATTERED, SweepPlan, figures_skipped
from .predicted import ORBIT, OTHER, REGIMES, SPIRAL
from .sink import PointAggregate

__all__ = [
    "HEATMAPS",
    "LINE_METRICS",
    "MAX_CELLS",
    "MAX_LINE",
    "MAX_SCATTERED",
    "draw_map",
    "figures_skipped",
    "plain_log_ticks",
    "point_values",
    "regime_handles",
    "regime_title",
    "write_figures",
]

HEATMAPS = (
    ("success", "success rate", "success_rate", 1, "viridis", False),
    ("time", "median time / wheel bound (reached runs)", "time_over_bound", 1, "magma_r", False),
    ("path", "p90 path / straight line (all runs)", "path_ratio", 2, "viridis_r", True),
)
"""(file suffix, title, quantity, statistic (0 p10, 1 median, 2 p90), colour map, log
colour scale) of the two-axis maps. The path map shows what the gain check's spiral
does where every run still reaches: the paths curl, the ratio grows."""

LINE_METRICS = (
    ("time_over_bound", "time / wheel bound", 1.0),
    ("position_error_m", "position error [mm]", 1000.0),
    ("heading_error_deg", "heading error [°]", 1.0),
    ("direction_reversals", "direction reversals", 1.0),
    ("path_length_m", "path length [m]", 1.0),
    ("path_ratio", "path / straight line", 1.0),
    ("total_rotation_deg", "total rotation [°]", 1.0),
)
"""(metric, axis label, scale) of the one-axis panels, after the success rate."""

REACHED_ONLY = ("time_over_bound",)
"""Map quantities defined over the reached runs only: a point where fewer than
:data:`FEW_REACH` of the runs reached is left grey (its few reached runs are the easy
cases, and would paint it fast)."""

FEW_REACH = 0.5

_GREY = "0.82"

_LOG_PANELS = ("path_ratio",)
"""Panels on a logarithmic scale (the spiral's path grows by factors)."""

SPIRAL_NOTE = (
    "Hatched and still reaching: success counts runs that reach the goal, and a spiral "
    "reaches it too, on a longer path\n(K ≥ 1 makes the straight approach unstable, not "
    "the goal): the path map (heatmap-path.png) shows where the paths curl."
)
"""What the success map says under itself where the spiral is hatched: both are true."""

_HATCHES = {SPIRAL: "///", ORBIT: "xxx", OTHER: "..."}
_MARKERS = {SPIRAL: "x", ORBIT: "+", OTHER: "1"}
"""Regime markers over the dots of random axes (unfilled markers: drawn in ink)."""
_SHADES = {SPIRAL: "0.88", ORBIT: "0.72", OTHER: "#f3e3c3"}
_INK = "0.1"


def _label(axis: Axis) -> str:
    return f"{axis.name} [{axis.unit}]" if axis.unit else axis.name


def point_values(
    aggregates: Sequence[PointAggregate], size: int, name: str, stat: int = 1
) -> NDArray[np.float64]:
    """Per point (``size`` of them), the success rate or a metric's statistic ``stat``
    (0 p10, 1 median, 2 p90); NaN for a point without runs."""
    values = np.full(size, np.nan)
    for a in aggregates:
        values[a.point] = a.success_rate if name == "success_rate" else a.stats[name][stat]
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


def plain_log_ticks(axis: Any, norm: Any) -> None:
    """Label a log colour bar's ``axis`` in plain numbers (2, 3, 5, 10), not powers of
    ten; over more than a decade only the minor ticks at 2, 3 and 5 get a label."""
    low, high = norm.vmin or 1.0, norm.vmax or 1.0
    wide = high > 10.0 * low

    def minor(value: float, _: object) -> str:
        mantissa = round(value / 10.0 ** math.floor(math.log10(value)), 6)
        return f"{value:g}" if not wide or mantissa in (2.0, 3.0, 5.0) else ""

    axis.set_major_formatter(FuncFormatter(lambda value, _: f"{value:g}"))
    axis.set_minor_formatter(FuncFormatter(minor))


def regime_handles(
    regimes: Sequence[str], *, shaded: bool = False, marked: bool = False
) -> list[Artist]:
    """Legend entries for the predicted regimes present in ``regimes``, in the order
    spiral, orbit, other: hatched as on the grid maps, shaded as on the lines, or
    ``marked`` as on the maps of random axes."""
    present = [(r, label) for r, label in REGIMES.items() if r in set(regimes)]
    if marked:
        return [Line2D([], [], ls="none", marker=_MARKERS[r], color=_INK, label=label)
                for r, label in present]  # fmt: skip
    return [
        Patch(facecolor=_SHADES[r] if shaded else "none", edgecolor=_INK,
              hatch=None if shaded else _HATCHES[r], label=label, lw=0.5)
        for r, label in present
    ]  # fmt: skip


def regime_title(regimes: Sequence[str]) -> str:
    """The legend's title: the gain check, and which K it takes where it applies."""
    if {SPIRAL, ORBIT} & set(regimes):
        return "gain check predicts (K = max(k1, k2))"
    return "gain check predicts"


def draw_map(
    ax: Axes, plan: SweepPlan, values: NDArray[np.float64], regimes: Sequence[str], *,
    cmap: str, log: bool = False, rate: bool = False, legend: bool = True,
    extra: Sequence[Patch] = (),
) -> ScalarMappable:  # fmt: skip
    """One two-axis map on ``ax``: ``values`` per point (a cell per grid point, a dot
    per random one; NaN grey), each predicted regime hatched (marked, for random axes)
    over it; ``extra`` legend entries after the regimes'; the colour mapping (for a
    colour bar)."""
    ax_x, ax_y = plan.axes[0], plan.axes[1]
    scattered = ax_x.random or ax_y.random
    kinds = np.array(list(regimes), dtype=object)
    finite = values[np.isfinite(values)]
    norm: Normalize
    if rate:
        norm = Normalize(0.0, 1.0)
    elif log and len(finite) and finite.min() > 0:
        low, high = float(finite.min()), float(finite.max())
        norm = LogNorm(low, high if high > low else low * 1.01)
    else:
        norm = Normalize()
    mappable: ScalarMappable
    if not scattered:
        ax.set_facecolor(_GREY)  # cells without a value
        xs, ys = ax_x.grid(), ax_y.grid()
        x_edges, y_edges = _edges(xs, ax_x.log), _edges(ys, ax_y.log)
        grid = values.reshape(len(xs), len(ys)).T
        mappable = ax.pcolormesh(x_edges, y_edges, np.ma.masked_invalid(grid), cmap=cmap,
                                 shading="flat", norm=norm)  # fmt: skip
        for regime, hatch in _HATCHES.items():
            mask = (kinds == regime).reshape(len(xs), len(ys)).T
            if mask.any():  # hatch the flagged cells whole
                cells = ax.pcolor(x_edges, y_edges, np.ma.masked_where(~mask, mask),
                                  shading="flat", cmap="Greys")  # fmt: skip
                cells.set_facecolor("none")
                cells.set_edgecolor(_INK)
                cells.set_linewidth(0.0)
                cells.set_hatch(hatch)
    else:
        x, y = np.asarray(plan.points)[:, 0], np.asarray(plan.points)[:, 1]
        mappable = ax.scatter(x, y, c=values, cmap=cmap, s=28, norm=norm)
        for regime, marker in _MARKERS.items():
            chosen = kinds == regime
            if chosen.any():
                ax.scatter(x[chosen], y[chosen], marker=marker, color=_INK, s=40,
                           linewidths=1.0)  # fmt: skip
    ax.set_xscale("log" if ax_x.log else "linear")
    ax.set_yscale("log" if ax_y.log else "linear")
    ax.set_xlabel(_label(ax_x))
    ax.set_ylabel(_label(ax_y))
    handles = [*regime_handles(regimes, marked=scattered), *extra]
    if legend and handles:
        ax.legend(handles=handles, title=regime_title(regimes), loc="upper right", fontsize=7,
                  title_fontsize=7, framealpha=0.85)  # fmt: skip
    return mappable


def _heatmap(
    plan: SweepPlan, values: NDArray[np.float64], regimes: Sequence[str], title: str,
    cmap: str, path: Path, *, rate: bool, log: bool, greyed: bool = False,
) -> None:  # fmt: skip
    figure, ax = plt.subplots(figsize=(7.5, 6), layout="constrained")
    try:
        label = f"fewer than {FEW_REACH:.0%} of the runs reach"
        extra = [Patch(facecolor=_GREY, edgecolor=_INK, lw=0.5, label=label)] if greyed else []
        mappable = draw_map(ax, plan, values, regimes, cmap=cmap, log=log, rate=rate,
                            extra=extra)  # fmt: skip
        bar = figure.colorbar(mappable, ax=ax, label=title)
        if log:
            plain_log_ticks(bar.ax.yaxis, mappable.norm)
        ax.set_title(f"{title}\n{plan.suite.name}, {len(plan.suite.cases)} cases per point")
        if rate and SPIRAL in regimes:  # room kept for it below the map
            engine = figure.get_layout_engine()
            assert isinstance(engine, ConstrainedLayoutEngine)
            engine.set(rect=(0.0, 0.05, 1.0, 0.95))
            figure.text(0.01, 0.008, SPIRAL_NOTE, fontsize=7, ha="left", va="bottom")
        figure.savefig(path, dpi=110)
    finally:
        plt.close(figure)


def _shade(ax: Axes, xs: NDArray[np.float64], regimes: NDArray[np.object_], log: bool) -> None:
    edges = _edges(xs, log) if len(xs) else xs
    for i, regime in enumerate(regimes):
        if regime in _SHADES:
            ax.axvspan(edges[i], edges[i + 1], color=_SHADES[regime], zorder=0, lw=0)


def _lines(
    plan: SweepPlan, aggregates: Sequence[PointAggregate], regimes: Sequence[str], path: Path
) -> None:
    axis = plan.axes[0]
    xs = np.asarray(plan.points)[:, 0]
    order = np.argsort(xs, kind="stable")
    xs = xs[order]
    kinds = np.array(list(regimes), dtype=object)[order]
    by_point = {a.point: a for a in aggregates}
    panels = len(LINE_METRICS) + 1
    figure, axes = plt.subplots(panels, 1, figsize=(7.5, 1.8 * panels), sharex=True,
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
            if name in _LOG_PANELS and np.nanmin(stats, initial=np.inf) > 0:
                ax.set_yscale("log")
                ax.yaxis.set_major_formatter(FuncFormatter(lambda value, _: f"{value:g}"))
        axes[1].legend(loc="upper left", fontsize=8)
        for ax in axes:
            _shade(ax, xs, kinds, axis.log)
            ax.set_xscale("log" if axis.log else "linear")
            ax.grid(alpha=0.3)
        handles = regime_handles(regimes, shaded=True)
        if handles:
            axes[0].legend(handles=handles, title=regime_title(regimes), loc="lower left",
                           fontsize=7, title_fontsize=7, framealpha=0.85)  # fmt: skip
        axes[-1].set_xlabel(_label(axis))
        axes[0].set_title(f"{plan.suite.name}, {len(plan.suite.cases)} cases per point")
        figure.savefig(path, dpi=100)
    finally:
        plt.close(figure)


def _to(draw: Callable[..., None], path: Path) -> None:
    draw(path=path)


def write_figures(
    out: ResultFiles | Path,
    plan: SweepPlan,
    aggregates: Sequence[PointAggregate],
    regimes: Sequence[str],
) -> list[Path]:
    """Write the figures that fit the sweep's axes into ``out`` (a folder or its
    :class:`ResultFiles`), each atomically, with the regimes the gain check predicts
    per point (:mod:`posectl.sweep.predicted`); the paths of those written (one that
    fails is counted missing in ``out``)."""
    files = result_files(out)
    written: list[Path] = []
    if len(plan.axes) == 2:
        for suffix, title, quantity, stat, cmap, log in HEATMAPS:
            name = f"heatmap-{suffix}.png"
            values = point_values(aggregates, len(plan.points), quantity, stat)
            greyed = False
            if quantity in REACHED_ONLY:
                few = point_values(aggregates, len(plan.points), "success_rate") < FEW_REACH
                greyed = bool(few.any())
                values = np.where(few, np.nan, values)
            draw = functools.partial(
                _heatmap, plan, values, regimes, title, cmap,
                rate=quantity == "success_rate", log=log, greyed=greyed,
            )  # fmt: skip
            if files.attempt(name, functools.partial(_to, draw)):
                written.append(files.folder / name)
    elif len(plan.axes) == 1:
        name = "line-metrics.png"
        if files.attempt(name, lambda temp: _lines(plan, aggregates, regimes, temp)):
            written.append(files.folder / name)
    return written
