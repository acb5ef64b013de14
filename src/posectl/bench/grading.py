"""Grading: controllers of one's own against reference settings, on the suite a teacher
picks, in one bench table, ranked, with a report card.

``posectl bench --law mine.py:Mine --against lecture,fastest --cases hidden.csv`` runs
every case under one setting per ``--law`` (the controllers graded) and per
``--against`` entry (the references: a law's name, or any setting spec,
``lecture+k1=0.5``), then writes the bench's files with a report card at the top of
``report.md`` and as ``report.html`` (one self-contained page, figures embedded).

The card ranks every setting by :data:`RANKING_RULE` and shows, for each, the success
rate, the mean and median time / T_LB (:mod:`posectl.evaluate.bounds`), the median path
ratio and the smoothness (median RMS jerk of v and ω, :mod:`posectl.evaluate.metrics`);
then each case a graded controller did not reach, with its reason and its figure
(:func:`posectl.bench.plots.paths_figure` of that one run).
"""

from __future__ import annotations

import base64
import html
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..config import Config
from ..errors import ConfigError
from ..evaluate.metrics import CaseResult
from ..evaluate.runs import unique_safe_names
from ..evaluate.stats import finite_median, success_rate
from ..record.outdir import ResultFiles, result_files
from .aggregate import BenchRecord, SettingAggregate
from .report import comparison_rows, write_bench
from .settings import BenchSetting, named_variants, parse_setting

__all__ = [
    "CARD_COLUMNS",
    "CARD_DIR",
    "RANKING_RULE",
    "REPORT_HTML",
    "Grade",
    "card_html",
    "grades",
    "grading_settings",
    "write_report_card",
]

REPORT_HTML = "report.html"
CARD_DIR = "card"
"""The folder of the failing cases' figures (``card/SETTING-CASE.png``)."""

RANKING_RULE = (
    "ranked by success rate (higher first), then by the mean time / T_LB over the cases "
    "reached (lower first; none reached ranks last), then by name"
)
"""How the report card orders the settings."""

CARD_COLUMNS = (
    "rank", "controller", "role", "reached", "success", "time/T_LB mean",
    "time/T_LB median", "path ratio", "jerk v [m/s³]", "jerk ω [rad/s³]",
)  # fmt: skip
"""The report card's columns, in order: time over T_LB over the cases reached, the
median path over the straight line, and the smoothness: the median RMS jerk of the sent
v and ω (:data:`posectl.evaluate.metrics.METRICS`)."""


@dataclass(frozen=True)
class Grade:
    """One setting's line of the report card.

    Attributes
    ----------
    rank : int
        1 for the best (:data:`RANKING_RULE`).
    label : str
        The setting's label (``mine.py:Mine``, ``lecture``).
    graded : bool
        A controller graded (``--law``), else a reference (``--against``).
    cases, reached : int
        Cases run and reached.
    mean_time_over_tlb, median_time_over_tlb : float
        Time to goal over T_LB over the cases reached (NaN for none).
    path_ratio : float
        Median path length over the straight line.
    jerk_v_m_s3, jerk_omega_rad_s3 : float
        Median RMS jerk of the sent v (m/s³) and ω (rad/s³): the smoothness.
    """

    rank: int
    label: str
    graded: bool
    cases: int
    reached: int
    mean_time_over_tlb: float
    median_time_over_tlb: float
    path_ratio: float
    jerk_v_m_s3: float
    jerk_omega_rad_s3: float

    @property
    def success_rate(self) -> float:
        """Share of the cases reached, 0 to 1 (NaN for no cases)."""
        return success_rate(self.reached, self.cases)

    def cells(self) -> list[str]:
        """The card's cells (:data:`CARD_COLUMNS`), as shown."""
        rate = f"{100.0 * self.success_rate:.0f} %" if self.cases else "-"
        return [
            str(self.rank), self.label, "graded" if self.graded else "reference",
            f"{self.reached}/{self.cases}", rate, _shown(self.mean_time_over_tlb, 2),
            _shown(self.median_time_over_tlb, 2), _shown(self.path_ratio, 2),
            _shown(self.jerk_v_m_s3, 2), _shown(self.jerk_omega_rad_s3, 1),
        ]  # fmt: skip


def _shown(value: float, digits: int) -> str:
    return f"{value:.{digits}f}" if math.isfinite(value) else "-"


def _against_spec(entry: str) -> str:
    """An ``--against`` entry as a setting spec: each ``+``-part that names a law
    (neither a named variant nor ``KEY=VALUE`` nor a ``.toml`` file) becomes
    ``law=PART``."""
    variants = named_variants()
    parts = []
    for part in (p.strip() for p in entry.split("+")):
        plain = "=" not in part and not part.lower().endswith(".toml") and part != "defaults"
        law_name = plain and (part not in variants or variants[part] == ("control", "law"))
        parts.append(f"law={part}" if law_name else part)
    return "+".join(parts)


def grading_settings(
    laws: Sequence[str],
    against: Sequence[str],
    base: Config,
    forced: Mapping[str, Mapping[str, Any]] | None = None,
) -> list[BenchSetting]:
    """The settings of a graded bench: one per controller of ``laws`` (``--law``
    specs, labelled by them) and one per reference of ``against`` (each ``--against``
    value, its entries separated by commas, labelled as written), layered on ``base``
    and then ``forced`` (the command-line options), as ``--setting`` layers them.

    Raises
    ------
    ConfigError
        One line: an unknown law or setting, an empty entry, a label given twice.
    """
    settings = [
        replace(parse_setting(f"law={law}", base, forced), label=law.strip(), spec=law.strip())
        for law in laws
    ]
    for value in against:
        for entry in (e.strip() for e in value.split(",")):
            if not entry:
                raise ConfigError(
                    f"--against {value!r}: an empty entry; expected laws or settings "
                    "separated by commas (lecture,fastest)"
                )
            setting = parse_setting(_against_spec(entry), base, forced)
            settings.append(replace(setting, label=entry, spec=entry))
    seen: set[str] = set()
    for setting in settings:
        if setting.label in seen:
            raise ConfigError(f"--law/--against {setting.label!r}: given twice; give it once")
        seen.add(setting.label)
    return settings


def _mean(values: Sequence[float]) -> float:
    finite = [v for v in values if math.isfinite(v)]
    return float(np.mean(finite)) if finite else math.nan


def grades(bench: BenchRecord, graded: Sequence[str]) -> list[Grade]:
    """Every setting's :class:`Grade`, best first (:data:`RANKING_RULE`); ``graded``:
    the labels of the controllers graded (the others are references)."""
    rows = []
    for setting in bench.settings:
        results = bench.of(setting.label)

        def column(name: str, results: list[CaseResult] = results) -> list[float]:
            return [float(getattr(r.metrics, name)) for r in results]

        rows.append(Grade(
            0, setting.label, setting.label in graded, len(results),
            sum(1 for r in results if r.metrics.reached), _mean(column("time_over_tlb")),
            finite_median(column("time_over_tlb")), finite_median(column("path_ratio")),
            finite_median(column("rms_jerk_v_m_s3")),
            finite_median(column("rms_jerk_omega_rad_s3")),
        ))  # fmt: skip

    def key(grade: Grade) -> tuple[float, float, str]:
        rate = grade.success_rate if grade.cases else 0.0
        time = grade.mean_time_over_tlb
        return (-rate, time if math.isfinite(time) else math.inf, grade.label)

    ranked = sorted(rows, key=key)
    return [replace(grade, rank=index + 1) for index, grade in enumerate(ranked)]


@dataclass(frozen=True)
class _Failure:
    """A case a graded controller did not reach, and its figure (or None)."""

    result: CaseResult
    figure: Path | None


def _failures(files: ResultFiles, bench: BenchRecord, graded: Sequence[str]) -> list[_Failure]:
    """Each case the graded controllers did not reach, its figure written into
    ``card/`` (one that cannot be written is recorded as missing; the case stays)."""
    import functools

    from .plots import plot_paths

    failed = [r for r in bench.results if r.setting in graded and not r.metrics.reached]
    names = unique_safe_names([f"{r.setting}-{r.case.name}" for r in failed])
    out = []
    for result, name in zip(failed, names, strict=True):
        title = f"{result.setting} · case {result.case.name} · not reached: {result.metrics.reason}"
        relative = f"{CARD_DIR}/{name}.png"
        drawn = files.attempt(relative, functools.partial(plot_paths, [result], title))
        out.append(_Failure(result, files.folder / relative if drawn else None))
    return out


def _case_line(result: CaseResult) -> str:
    """A failing case in words: its start and goal, the reason and sentence."""
    (sx, sy, syaw), (gx, gy, gyaw) = result.case.start, result.case.goal
    said = f": {result.metrics.detail}" if result.metrics.detail else ""
    return (
        f"from ({sx:g} m, {sy:g} m, {syaw:g}°) to ({gx:g} m, {gy:g} m, {gyaw:g}°), "
        f"{result.metrics.reason}{said}"
    )


def _card_markdown(
    bench: BenchRecord, ranked: Sequence[Grade], failures: Sequence[_Failure]
) -> list[str]:
    from .report import _table

    lines = ["## Report card", "", f"Suite {bench.suite.name}, {len(bench.suite.cases)} cases; "
             f"{RANKING_RULE}.", ""]  # fmt: skip
    lines += _table(list(CARD_COLUMNS), [grade.cells() for grade in ranked])
    lines += ["", "### Cases not reached", ""]
    if not failures:
        lines.append("None: every graded controller reached every case.")
    for failure in failures:
        result = failure.result
        lines += [f"- **{result.setting}**, case {result.case.name}: {_case_line(result)}"]
        if failure.figure is not None:
            relative = failure.figure.relative_to(failure.figure.parents[1]).as_posix()
            lines += ["", f"  ![{result.case.name}]({relative})", ""]
    return lines


_STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 75em; color: #222; }
h1 { font-size: 1.5em; } h2 { font-size: 1.2em; margin-top: 1.6em; }
table { border-collapse: collapse; font-size: 0.85em; margin: 0.5em 0; }
th, td { border: 1px solid #ccc; padding: 0.2em 0.5em; text-align: right; }
th { background: #eee; } td:nth-child(2), th:first-child { text-align: left; }
tr.graded td { background: #eef6ff; } figure { margin: 0.5em 0; } img { max-width: 100%; }
.note { color: #666; font-size: 0.9em; }
"""


def _html_table(
    header: Sequence[str], rows: Sequence[Sequence[str]], classes: Sequence[str] = ()
) -> str:
    head = "".join(f"<th>{html.escape(cell)}</th>" for cell in header)
    body = "".join(
        f'<tr class="{html.escape(classes[i]) if i < len(classes) else ""}">'
        + "".join(f"<td>{html.escape(cell)}</td>" for cell in row)
        + "</tr>"
        for i, row in enumerate(rows)
    )
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def _image(path: Path, caption: str) -> str:
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    return (
        f'<figure><img alt="{html.escape(caption)}" src="data:image/png;base64,{data}">'
        f"<figcaption>{html.escape(caption)}</figcaption></figure>"
    )


def card_html(
    bench: BenchRecord,
    aggregates: Sequence[SettingAggregate],
    ranked: Sequence[Grade],
    failures: Sequence[_Failure],
    figures: Sequence[Path] = (),
) -> str:
    """``report.html``: the card, the failing cases with their figures, the bench's
    comparison table (:func:`posectl.bench.report.comparison_rows`) and its figures."""
    from ..version import __version__

    title = f"posectl report card: {bench.suite.name}"
    parts = [
        "<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
        f"<title>{html.escape(title)}</title><style>{_STYLE}</style></head><body>",
        f"<h1>{html.escape(title)}</h1>",
        f'<p class="note">{len(bench.suite.cases)} cases × {len(bench.settings)} settings, '
        f"{len(bench.results)} runs (posectl {html.escape(__version__)}); "
        f"{html.escape(RANKING_RULE)}.</p>",
        '<h2 id="card">Report card</h2>',
        _html_table(CARD_COLUMNS, [g.cells() for g in ranked],
                    ["graded" if g.graded else "" for g in ranked]),
        '<h2 id="failures">Cases not reached</h2>',
    ]  # fmt: skip
    if not failures:
        parts.append("<p>None: every graded controller reached every case.</p>")
    for failure in failures:
        result = failure.result
        parts.append(
            f"<h3>{html.escape(result.setting)}, case {html.escape(result.case.name)}</h3>"
            f"<p>{html.escape(_case_line(result))}</p>"
        )
        if failure.figure is not None:
            parts.append(_image(failure.figure, f"{result.setting} · {result.case.name}"))
    header = ["metric", *(a.label for a in aggregates)]
    parts += ['<h2 id="comparison">Comparison</h2>',
              '<p class="note">Median, and the 90th percentile in parentheses.</p>',
              _html_table(header, comparison_rows(aggregates))]  # fmt: skip
    if figures:
        parts.append('<h2 id="figures">Figures</h2>')
        parts += [_image(path, path.name) for path in figures if path.exists()]
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"


def write_report_card(
    out: ResultFiles | Path,
    bench: BenchRecord,
    aggregates: list[SettingAggregate],
    graded: Sequence[str],
    *,
    figures: list[Path] | None = None,
) -> list[Grade]:
    """Write the bench's files (:func:`posectl.bench.report.write_bench`) with the report
    card at the top of ``report.md``, and ``report.html``; the failing cases' figures go
    into ``card/``. Returns the card's lines, best first.

    Parameters
    ----------
    out : ResultFiles or Path
        The results folder (a file that cannot be written is recorded as missing).
    bench, aggregates
        The bench and its aggregates (:func:`posectl.bench.aggregate_bench`).
    graded : sequence of str
        The labels of the controllers graded (``--law``); the others are references.
    figures : list of Path or None
        The bench's figures already in the folder.
    """
    files = result_files(out)
    ranked = grades(bench, graded)
    failures = _failures(files, bench, graded)
    card = _card_markdown(bench, ranked, failures)
    write_bench(files, bench, aggregates, figures=figures, preface=card)
    page = card_html(bench, aggregates, ranked, failures, figures or ())
    files.text(REPORT_HTML, page)
    return ranked
