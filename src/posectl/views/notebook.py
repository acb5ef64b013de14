"""Results that show themselves in a notebook: the figure and the key numbers as HTML.

Jupyter calls an object's ``_repr_html_`` to display it; the run result (and the bench's,
the sweep's, a batch's) hand themselves to the functions here, which draw with the same
figures as the files (``plot.png``, ``histograms.png``) and the same words as the
command line. A batch of N robots (:func:`posectl.jobs.run_batch`) shows its end reasons
and time statistics (:func:`batch_html`); a sweep its table and maps
(:func:`posectl.sweep.report.sweep_html`, with the helpers here).
"""

from __future__ import annotations

import base64
import html
import io
from collections.abc import Sequence

import numpy as np
from matplotlib.figure import Figure
from numpy.typing import ArrayLike, NDArray

from ..geometry import Pose
from ..loop import BatchResult, RunResult
from ..record.summary import RunSummary, summarize
from ..record.trace import Trace
from .outcome import GoalCheck
from .scene import pose_label

__all__ = [
    "NOTEBOOK_DPI",
    "batch_html",
    "batch_result_html",
    "figure_png",
    "html_block",
    "html_table",
    "run_html",
    "run_result_html",
    "run_rows",
]

NOTEBOOK_DPI = 72
"""The figures' resolution in a notebook: plot.png's 14 x 8.5 in at 1008 x 612 px."""


def figure_png(figure: Figure, dpi: float = NOTEBOOK_DPI) -> bytes:
    """``figure`` as PNG bytes."""
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=dpi)
    return buffer.getvalue()


def html_table(rows: Sequence[Sequence[str]], header: Sequence[str] = ()) -> str:
    """An HTML table of text cells (escaped); the first column as row headings."""
    left = "text-align:left;padding-right:1em"
    head = "".join(f'<th style="{left}">{html.escape(cell)}</th>' for cell in header)
    body = "".join(
        f'<tr><th style="{left}">{html.escape(row[0])}</th>'
        + "".join(f'<td style="{left}">{html.escape(cell)}</td>' for cell in row[1:])
        + "</tr>"
        for row in rows
    )
    return f"<table>{f'<tr>{head}</tr>' if head else ''}{body}</table>"


def html_block(
    headline: str, tables: Sequence[str], pngs: Sequence[bytes] = (), *, ok: bool
) -> str:
    """A headline (green when ``ok``, red otherwise), tables (:func:`html_table`) and
    images, as one HTML block."""
    color = "#2ca02c" if ok else "#d62728"
    images = "".join(
        f'<img src="data:image/png;base64,{base64.b64encode(png).decode("ascii")}" '
        'style="max-width:100%"/>'
        for png in pngs
    )
    return (
        f'<div class="posectl"><p style="font-weight:bold;color:{color}">{html.escape(headline)}'
        f"</p>{''.join(tables)}{images}</div>"
    )


def run_rows(summary: RunSummary) -> tuple[str, list[tuple[str, str]]]:
    """The headline and the key numbers of a run, in the command line's words."""
    where = f"on {summary.backend}, formulation {summary.formulation}"
    if summary.reached:
        headline = f"reached the goal in {summary.time_s:.2f} s ({summary.steps} steps) {where}"
    else:
        headline = f"not reached: {summary.reason} at {summary.time_s:.2f} s {where}"
    check = GoalCheck.of(summary)

    def pose(p: Pose) -> str:
        return pose_label(p.x, p.y, p.yaw_deg)

    rows = [
        ("start → goal", f"{pose(summary.start)} → {pose(summary.goal)}"),
        ("goal check", check.rule()),
        ("position error", check.position_text(summary.position_error_m, summary.reached)),
        ("heading error", check.heading_text(summary.heading_error_deg)),
        ("path length", f"{summary.path_length_m:.3f} m"),
        ("max wheel speed", f"{summary.max_wheel_speed_rad_s:.2f} rad/s"),
    ]
    if summary.detail and not summary.reached:
        rows.insert(0, ("detail", summary.detail))
    return headline, rows


def run_html(trace: Trace, summary: RunSummary) -> str:
    """A run in a notebook: the headline, the key numbers and its figure (plot.png's)."""
    from .plot import make_figure

    headline, rows = run_rows(summary)
    pngs = [figure_png(make_figure(trace, summary))] if len(trace) else []
    return html_block(headline, [html_table(rows)], pngs, ok=summary.reached)


def run_result_html(result: RunResult) -> str:
    """A :class:`~posectl.loop.RunResult` in a notebook: its summary (as ``posectl run``
    would write it from the result) and :func:`run_html`."""
    control = result.config.get("control") or {}
    summary = summarize(result, formulation=str(control.get("formulation", "?")),
                        config=result.config, version="")  # fmt: skip
    return run_html(result.trace, summary)


def batch_result_html(result: BatchResult) -> str:
    """A :class:`~posectl.loop.BatchResult` in a notebook (:func:`batch_html`)."""
    return batch_html(result.reason, result.time_s, result.steps, detail=result.detail,
                      backend=result.backend, wall_time_s=result.wall_time_s)  # fmt: skip


def _spread(values: NDArray[np.float64], digits: int) -> str:
    """Median / p90 / min–max of ``values``; "-" for none."""
    if not len(values):
        return "-"
    low, median, p90, high = np.percentile(values, [0.0, 50.0, 90.0, 100.0])
    return f"{median:.{digits}f} / {p90:.{digits}f} / {low:.{digits}f}–{high:.{digits}f}"


def batch_html(
    reason: ArrayLike,
    time_s: ArrayLike,
    steps: ArrayLike,
    *,
    detail: Sequence[str],
    backend: str,
    wall_time_s: float,
) -> str:
    """N robots' runs in a notebook (what :func:`posectl.jobs.run_batch` returns hands
    itself over): how many reached, a row per end reason (robots, share, one robot's
    end sentence), and the simulated time at the end (median / p90 / range) over the
    robots that reached and over all."""
    reasons = np.asarray(reason).astype(str)
    times = np.asarray(time_s, dtype=float)
    counts = np.asarray(steps, dtype=np.int64)
    n = len(reasons)
    reached = reasons == "reached"
    share = f"{100.0 * np.count_nonzero(reached) / n:.1f} %" if n else "-"
    headline = (
        f"posectl batch: {np.count_nonzero(reached)} of {n} robots reached ({share}) on "
        f"{backend}, {int(counts.sum())} robot-steps in {wall_time_s:.2f} s"
    )
    names, tally = np.unique(reasons, return_counts=True)
    order = np.argsort(-tally, kind="stable")
    rows = []
    for i in order:
        name = str(names[i])
        first = next((d for d, r in zip(detail, reasons, strict=False) if r == name and d), "")
        rows.append([name, str(int(tally[i])), f"{100.0 * tally[i] / n:.1f} %", first])
    by_reason = html_table(rows, ["end reason", "robots", "share", "for example"])
    timing = html_table(
        [
            ("time at the end, reached [s]", _spread(times[reached], 2)),
            ("time at the end, all [s]", _spread(times, 2)),
            ("steps per robot", _spread(counts.astype(float), 0)),
        ],
        ["", "median / p90 / min–max"],
    )
    return html_block(headline, [by_reason, timing], ok=bool(n) and bool(reached.all()))
