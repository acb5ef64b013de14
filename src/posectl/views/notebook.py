"""Results that show themselves in a notebook: the figure and the key numbers as HTML.

Jupyter calls an object's ``_repr_html_`` to display it; the run result (and the bench's)
hand themselves to the functions here, which draw with the same figures as the files
(``plot.png``, ``histograms.png``) and the same words as the command line.
"""

from __future__ import annotations

import base64
import html
import io
import math
from collections.abc import Mapping, Sequence
from typing import Any

from matplotlib.figure import Figure

from ..record.outcome import GoalCheck
from ..record.trace import Trace
from .scene import pose_label

__all__ = ["NOTEBOOK_DPI", "figure_png", "html_block", "html_table", "run_html", "run_rows"]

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


def _pose(summary: Mapping[str, Any], key: str) -> str:
    pose = summary.get(key) or {}
    try:
        return pose_label(float(pose["x"]), float(pose["y"]), float(pose["yaw_deg"]))
    except (KeyError, TypeError, ValueError):
        return "?"


def run_rows(summary: Mapping[str, Any]) -> tuple[str, list[tuple[str, str]]]:
    """The headline and the key numbers of a run, in the command line's words."""
    reached = bool(summary.get("reached"))
    time_s = float(summary.get("time_s") or 0.0)
    where = f"on {summary.get('backend', '?')}, formulation {summary.get('formulation', '?')}"
    if reached:
        headline = f"reached the goal in {time_s:.2f} s ({summary.get('steps', '?')} steps) {where}"
    else:
        headline = f"not reached: {summary.get('reason', '?')} at {time_s:.2f} s {where}"
    check = GoalCheck.of(summary)
    position = float(summary.get("position_error_m") or math.nan)
    rows = [
        ("start → goal", f"{_pose(summary, 'start')} → {_pose(summary, 'goal')}"),
        ("goal check", check.rule()),
        ("position error", check.position_text(position, reached)),
        ("heading error", check.heading_text(float(summary.get("heading_error_deg") or 0.0))),
        ("path length", f"{float(summary.get('path_length_m') or 0.0):.3f} m"),
        ("max wheel speed", f"{float(summary.get('max_wheel_speed_rad_s') or 0.0):.2f} rad/s"),
    ]
    if summary.get("detail") and not reached:
        rows.insert(0, ("detail", str(summary["detail"])))
    return headline, rows


def run_html(trace: Trace, summary: Mapping[str, Any]) -> str:
    """A run in a notebook: the headline, the key numbers and its figure (plot.png's)."""
    from .plot import make_figure

    headline, rows = run_rows(summary)
    pngs = [figure_png(make_figure(trace, dict(summary)))] if len(trace) else []
    return html_block(headline, [html_table(rows)], pngs, ok=bool(summary.get("reached")))
