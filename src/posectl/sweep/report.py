"""``report.html``: the whole sweep in one self-contained page.

The figures are embedded (PNG as data URLs), the tables sort by any column when its
heading is clicked (a few lines of inline script, no network), and the page names the
command line and the versions that produced it. It opens from disk in any browser.
"""

from __future__ import annotations

import base64
import html
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..evaluate.stats import success_rate
from ..record.outdir import ResultFiles, result_files
from .execute import SweepRun
from .plan import SweepPlan
from .predicted import NO_WARNING, REGIMES, Regimes, measured_against_predicted
from .sink import PointAggregate

__all__ = ["REPORT_HTML", "TABLE_LIMIT", "sweep_html", "write_report"]

REPORT_HTML = "report.html"

TABLE_LIMIT = 2000
"""Points shown in the page's table of all points (points.csv has every one)."""

_SHOWN = (
    ("time_over_bound", "time / bound", 1.0, 2),
    ("position_error_m", "position error [mm]", 1000.0, 1),
    ("heading_error_deg", "heading error [°]", 1.0, 2),
    ("direction_reversals", "reversals", 1.0, 1),
)
_P90 = (
    ("path_ratio", "p90 path / straight line", 1.0, 2),
    ("total_rotation_deg", "p90 total rotation [°]", 1.0, 0),
)
"""(metric, heading, scale, decimals) of the median and the p90 columns."""

_REGIME_TEXT = {NO_WARNING: "ok", **{r: r for r in REGIMES}}
"""(metric, heading, scale, decimals) of the metric columns in the page's tables."""

_STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 75em; color: #222; }
h1 { font-size: 1.5em; } h2 { font-size: 1.2em; margin-top: 1.6em; }
code, pre { background: #f4f4f4; padding: 0.1em 0.3em; }
pre { padding: 0.6em; white-space: pre-wrap; word-break: break-all; }
table { border-collapse: collapse; font-size: 0.85em; margin: 0.5em 0; }
th, td { border: 1px solid #ccc; padding: 0.2em 0.5em; text-align: right; }
th { background: #eee; cursor: pointer; user-select: none; }
th.sorted-asc::after { content: " \\25B2"; } th.sorted-desc::after { content: " \\25BC"; }
tr.unstable td { background: #fff1e6; }
figure { display: inline-block; margin: 0.5em; } img { max-width: 100%; }
.note { color: #666; font-size: 0.9em; }
"""

_SCRIPT = """
document.querySelectorAll("table.sortable").forEach(function (table) {
  table.querySelectorAll("th").forEach(function (th, column) {
    th.addEventListener("click", function () {
      var body = table.tBodies[0];
      var rows = Array.prototype.slice.call(body.rows);
      var ascending = !th.classList.contains("sorted-asc");
      table.querySelectorAll("th").forEach(function (h) {
        h.classList.remove("sorted-asc", "sorted-desc");
      });
      th.classList.add(ascending ? "sorted-asc" : "sorted-desc");
      rows.sort(function (a, b) {
        var x = a.cells[column].dataset.value, y = b.cells[column].dataset.value;
        var nx = parseFloat(x), ny = parseFloat(y);
        var c = (isNaN(nx) || isNaN(ny)) ? String(x).localeCompare(String(y)) : nx - ny;
        if (isNaN(nx) && !isNaN(ny)) c = 1;
        if (!isNaN(nx) && isNaN(ny)) c = -1;
        return ascending ? c : -c;
      });
      rows.forEach(function (row) { body.appendChild(row); });
    });
  });
});
"""


def _number(value: float, digits: int) -> str:
    return f"{value:.{digits}f}" if math.isfinite(value) else "-"


def _cell(text: str, value: Any) -> str:
    shown = value if isinstance(value, str) else (repr(value) if math.isfinite(value) else "NaN")
    return f'<td data-value="{html.escape(shown)}">{html.escape(text)}</td>'


def _points_table(
    plan: SweepPlan, aggregates: Sequence[PointAggregate], regimes: Sequence[str], table_id: str
) -> str:
    heads = ["point", *(a.name for a in plan.axes), "runs", "success rate"]
    heads += [f"median {title}" for _, title, _, _ in _SHOWN]
    heads += [title for _, title, _, _ in _P90] + ["gain check"]
    lines = [f'<table class="sortable" id="{table_id}"><thead><tr>']
    lines += [f"<th>{html.escape(h)}</th>" for h in heads]
    lines.append("</tr></thead><tbody>")
    for a in aggregates:
        regime = regimes[a.point]
        flagged = regime != NO_WARNING
        cells = [_cell(str(a.point), float(a.point))]
        cells += [_cell(f"{v:.4g}", v) for v in a.values]
        cells.append(_cell(str(a.runs), float(a.runs)))
        cells.append(_cell(_number(100.0 * a.success_rate, 1) + " %", a.success_rate))
        for name, _, scale, digits in _SHOWN:
            median = a.stats[name][1] * scale
            cells.append(_cell(_number(median, digits), median))
        for name, _, scale, digits in _P90:
            p90 = a.stats[name][2] * scale
            cells.append(_cell(_number(p90, digits), p90))
        text = _REGIME_TEXT.get(regime, regime)
        cells.append(_cell(text, text))
        row_class = ' class="unstable"' if flagged else ""
        lines.append(f"<tr{row_class}>" + "".join(cells) + "</tr>")
    lines.append("</tbody></table>")
    return "\n".join(lines)


def _figure(path: Path) -> str:
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    name = html.escape(path.name)
    return (
        f'<figure><img alt="{name}" src="data:image/png;base64,{data}">'
        f"<figcaption>{name}</figcaption></figure>"
    )


def write_report(
    out: ResultFiles | Path,
    plan: SweepPlan,
    aggregates: Sequence[PointAggregate],
    best: Sequence[PointAggregate],
    regimes: Sequence[str],
    info: dict[str, Any],
    figures: Sequence[Path],
) -> Path:
    """Write ``report.html`` into ``out`` (a folder or its :class:`ResultFiles`)
    atomically, with the regime the gain check predicts per point (``regimes``,
    :mod:`posectl.sweep.predicted`); its path (counted missing in ``out`` when it
    could not be written)."""
    axes = ", ".join(f"{a.name} ({html.escape(a.spec)})" for a in plan.axes)
    done, runs = info["runs_done"], info["runs"]
    rate = info.get("runs_per_s") or 0.0
    state = "interrupted: " if info["interrupted"] else ""
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        f"<title>posectl sweep: {html.escape(axes)}</title>",
        f"<style>{_STYLE}</style></head><body>",
        f"<h1>posectl sweep: {axes}</h1>",
        f"<p>{state}{done} of {runs} runs: {len(plan.points)} points &times; "
        f"{len(plan.suite.cases)} cases of {html.escape(plan.suite.name)}, backend "
        f"{html.escape(info['backend'])}, {html.escape(plan.engine)} engine, on "
        f"{html.escape(info['where'])}, {info['wall_time_s']:.1f} s ({rate:,.0f} runs/s).</p>",
        "<h2>Command line</h2>",
        f'<pre id="command">{html.escape(info["command"] or "(library call)")}</pre>',
        "<h2>Figures</h2>",
        '<div id="figures">' + "".join(_figure(p) for p in figures) + "</div>"
        if figures
        else '<p class="note">No figures (one or two axes draw maps or lines).</p>',
        "<h2>Best settings</h2>",
        '<p class="note">Highest success rate, then lowest median time over the wheel '
        "bound, then lowest p90 position error. Click a heading to sort.</p>",
        _points_table(plan, best, regimes, "best"),
        "<h2>What the gain check predicts, and what was measured</h2>",
    ]
    warnings = info.get("gain_check") or []
    flagged = (
        regimes.flagged() if isinstance(regimes, Regimes) else sum(r != NO_WARNING for r in regimes)
    )
    if warnings:
        parts.append("<ul>" + "".join(f"<li>{html.escape(w)}</li>" for w in warnings) + "</ul>")
        parts.append(f"<p>{flagged} of {len(regimes)} points are flagged.</p>")
    else:
        parts.append("<p>No point is outside the law's safe range.</p>")
    measured = measured_against_predicted(aggregates, regimes)
    if measured:
        parts.append('<p id="measured">' + html.escape(" ".join(measured)) + "</p>")
    shown = aggregates[:TABLE_LIMIT]
    parts.append(f"<h2>All points ({len(shown)} of {len(aggregates)} shown)</h2>")
    parts.append(_points_table(plan, shown, regimes, "points"))
    parts.append('<h2>Versions</h2><table id="versions"><tbody>')
    parts += [
        f"<tr><td>{html.escape(k)}</td><td>{html.escape(v)}</td></tr>"
        for k, v in info["versions"].items()
    ]
    parts.append("</tbody></table>")
    parts.append(f"<script>{_SCRIPT}</script></body></html>")
    files = result_files(out)
    files.text(REPORT_HTML, "\n".join(parts) + "\n")
    return files.folder / REPORT_HTML


def sweep_html(
    plan: SweepPlan,
    aggregates: Sequence[PointAggregate],
    best: Sequence[PointAggregate],
    regimes: Sequence[str],
    ran: SweepRun,
    done: int,
    files: Sequence[Path],
) -> str:
    """A sweep in a notebook (:class:`~posectl.sweep.run.SweepResult` hands itself
    over): runs, reached and success rate, the ``best`` settings, the prediction
    against the measurement, and the maps (or lines) among ``files``, read from disk
    (a figure no longer there is left out)."""
    from ..views.notebook import html_block, html_table

    reached = sum(a.reached for a in aggregates)
    rate = success_rate(reached, done)
    state = "interrupted: " if ran.interrupted else ""
    axes = ", ".join(f"{a.name} {a.spec}" for a in plan.axes)
    headline = (
        f"posectl sweep: {state}{done} of {plan.runs} runs, {reached} reached "
        f"({_number(100.0 * rate, 1)} %), {len(plan.points)} points × {len(plan.suite.cases)} "
        f"cases of {plan.suite.name}, {plan.engine} engine, {ran.wall_time_s:.1f} s"
    )
    summary = [
        ("axes", axes),
        ("runs", f"{done} of {plan.runs}"),
        ("reached", str(reached)),
        ("success rate", _number(100.0 * rate, 1) + " %"),
        ("where", ran.where),
    ]
    regimes = regimes or Regimes(len(plan.points))
    header = ["point", *(a.name for a in plan.axes), "success rate"]
    header += ["median time / bound", "p90 path / straight line", "gain check"]
    rows = [
        [
            str(a.point),
            *(f"{v:.4g}" for v in a.values),
            _number(100.0 * a.success_rate, 1) + " %",
            _number(a.stats["time_over_bound"][1], 2),
            _number(a.stats["path_ratio"][2], 2),
            _REGIME_TEXT.get(regimes[a.point], regimes[a.point]),
        ]
        for a in best
    ]
    measured = " ".join(measured_against_predicted(aggregates, regimes))
    tables = [html_table(summary), "<p><b>Best settings</b></p>", html_table(rows, header)]
    if measured:
        tables.append(f"<p>{html.escape(measured)}</p>")
    pngs = [
        path.read_bytes()
        for path in files
        if path.suffix == ".png" and path.name.startswith(("heatmap-", "line-")) and path.exists()
    ]
    ok = bool(aggregates) and reached == done and not ran.interrupted
    return html_block(headline, tables, pngs, ok=ok)
