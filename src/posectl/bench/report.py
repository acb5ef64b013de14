"""The bench's files: per-case and aggregate results as CSV and JSON, a Markdown
report, and each setting's configuration as TOML.

``cases.csv`` / ``cases.json``
    One record per (setting, case): the case's start and goal, the start and goal
    the run had (``run_...``: the ground truth after the reset, the goal it drove
    to), then every field of :class:`~posectl.evaluate.metrics.CaseMetrics`. An empty
    CSV cell (JSON null) is a metric not defined for that run (time to goal of a run
    that did not reach).
``aggregates.csv`` / ``aggregates.json``
    One record per setting: cases, reached, success rate, and the median and 90th
    percentile of every metric of :data:`~posectl.evaluate.metrics.METRICS`; the JSON
    adds the suite, the settings' specs and configurations, and the end reasons.
``report.md``
    The comparison table (settings as columns), one table per setting, figures.
``settings/LABEL.toml``
    The effective configuration of each setting (start and goal come from each
    case), for ``posectl run --config``.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..evaluate.metrics import METRICS, CaseMetrics, Metric
from ..evaluate.runs import unique_safe_names
from ..geometry import Pose
from ..record.outdir import ResultFiles, result_files
from ..record.summary import _json_safe
from ..version import __version__
from .aggregate import BenchRecord, SettingAggregate
from .settings import BenchSetting, differences

__all__ = [
    "AGGREGATES_CSV",
    "AGGREGATES_JSON",
    "CASES_CSV",
    "CASES_JSON",
    "REPORT_MD",
    "aggregate_records",
    "case_records",
    "comparison_rows",
    "external_notes",
    "markdown_report",
    "setting_file_names",
    "setting_rows",
    "write_bench",
]

CASES_CSV, CASES_JSON = "cases.csv", "cases.json"
AGGREGATES_CSV, AGGREGATES_JSON = "aggregates.csv", "aggregates.json"
REPORT_MD = "report.md"
SETTINGS_DIR = "settings"

_POSE_COLUMNS = ("start_x", "start_y", "start_yaw_deg", "goal_x", "goal_y", "goal_yaw_deg")
_RUN_POSE_COLUMNS = tuple(f"run_{name}" for name in _POSE_COLUMNS)


def setting_file_names(settings: tuple[BenchSetting, ...]) -> dict[str, str]:
    """``{label: name}``: a file-safe name per setting, unique even when two labels
    differ only in characters a file name cannot hold."""
    labels = [setting.label for setting in settings]
    return dict(zip(labels, unique_safe_names(labels), strict=True))


def case_records(bench: BenchRecord) -> list[dict[str, Any]]:
    """One flat record per (setting, case), in result order (NaN where undefined)."""
    records = []
    for result in bench.results:
        record: dict[str, Any] = {"setting": result.setting, "case": result.case.name}
        record.update(zip(_POSE_COLUMNS, (*result.case.start, *result.case.goal), strict=True))
        used = (*_pose_deg(result.start), *_pose_deg(result.goal))
        record.update(zip(_RUN_POSE_COLUMNS, used, strict=True))
        record.update(result.metrics.as_dict())
        records.append(record)
    return records


def _pose_deg(pose: Pose) -> tuple[float, float, float]:
    return pose.x, pose.y, pose.yaw_deg


def aggregate_records(aggregates: list[SettingAggregate]) -> list[dict[str, Any]]:
    """One flat record per setting: counts, success rate, ``METRIC_median``/``_p90``."""
    records = []
    for aggregate in aggregates:
        record: dict[str, Any] = {
            "setting": aggregate.label,
            "cases": aggregate.cases,
            "reached": aggregate.reached,
            "success_rate": aggregate.success_rate,
        }
        for metric in METRICS:
            stat = aggregate.stats[metric.name]
            record[f"{metric.name}_median"] = stat.median
            record[f"{metric.name}_p90"] = stat.p90
        records.append(record)
    return records


def _csv_cell(value: Any) -> Any:
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else ""
    return value


def _write_csv(path: Path, records: list[dict[str, Any]], columns: list[str]) -> None:
    with path.open("w", newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow(columns)
        for record in records:
            writer.writerow([_csv_cell(record[column]) for column in columns])


def _write_json(path: Path, content: Any) -> None:
    path.write_text(json.dumps(_json_safe(content), indent=2, ensure_ascii=False) + "\n")


def _backends(bench: BenchRecord) -> list[str]:
    return sorted({setting.config.run.backend for setting in bench.settings})


def _unit(metric: Metric) -> str:
    return f" [{metric.unit}]" if metric.unit else ""


def setting_rows(aggregate: SettingAggregate) -> list[tuple[str, str, str, str]]:
    """Rows (metric with unit, median, p90, runs defining it) of one setting's table."""
    rate = f" ({aggregate.success_rate:.0%})" if aggregate.cases else ""
    rows = [("reached", f"{aggregate.reached}/{aggregate.cases}{rate}", "", str(aggregate.cases))]
    for metric in METRICS:
        stat = aggregate.stats[metric.name]
        rows.append(
            (metric.title + _unit(metric), metric.show(stat.median), metric.show(stat.p90),
             str(stat.count))
        )  # fmt: skip
    return rows


def _md(text: str) -> str:
    """Text safe inside a Markdown table cell."""
    return text.replace("|", "\\|").replace("\n", " ")


def _table(header: list[str], rows: list[list[str]]) -> list[str]:
    lines = ["| " + " | ".join(_md(cell) for cell in header) + " |"]
    lines.append("|" + "|".join("---" for _ in header) + "|")
    lines.extend("| " + " | ".join(_md(cell) for cell in row) + " |" for row in rows)
    return lines


def _differences_text(setting: BenchSetting) -> str:
    changed = differences(setting.config)
    if not changed:
        return "(none)"
    return ", ".join(f"{key} = {json.dumps(value)}" for key, value in changed.items())


def external_notes(bench: BenchRecord) -> list[str]:
    """A sentence per setting whose simulator lives outside this process (its cases
    ran one at a time, whatever the number of jobs)."""
    return [
        f"Setting {label!r} drives a simulator outside this process: its cases ran one at "
        "a time on its one scene, each with the robot placed at the case's start and put "
        "back where it stood after the run."
        for label in bench.external
    ]


def comparison_rows(aggregates: Sequence[SettingAggregate]) -> list[list[str]]:
    """The side-by-side comparison: a row per metric (reached first), a cell per
    setting, ``median (p90)``."""
    rows = [["reached"] + [f"{a.reached}/{a.cases} ({a.success_rate:.0%})" for a in aggregates]]
    for metric in METRICS:
        row = [metric.title + _unit(metric)]
        for aggregate in aggregates:
            stat = aggregate.stats[metric.name]
            row.append(f"{metric.show(stat.median)} ({metric.show(stat.p90)})")
        rows.append(row)
    return rows


def markdown_report(
    bench: BenchRecord,
    aggregates: list[SettingAggregate],
    figures: list[Path] | None = None,
    preface: Sequence[str] = (),
) -> str:
    """The Markdown report: ``preface`` (lines: a report card,
    :mod:`posectl.bench.grading`), settings, the side-by-side comparison, one table per
    setting with the cases not reached, and the figures (paths relative to the
    report)."""
    names = setting_file_names(bench.settings)
    runs = len(bench.results)
    lines = [
        f"# posectl bench: {bench.suite.name}",
        "",
        f"{len(bench.suite.cases)} cases × {len(bench.settings)} settings on "
        f"{', '.join(_backends(bench))}: {runs} runs in {bench.wall_time_s:.1f} s with "
        f"{bench.jobs} job{'s' if bench.jobs > 1 else ''} (posectl {__version__}).",
        "",
        *preface,
        *([""] if preface else []),
        "## Settings",
        "",
    ]
    lines += _table(
        ["setting", "spec", "differs from the defaults", "configuration"],
        [
            [s.label, s.spec, _differences_text(s), f"{SETTINGS_DIR}/{names[s.label]}.toml"]
            for s in bench.settings
        ],
    )
    for note in external_notes(bench):
        lines += ["", note]
    lines += ["", "## Comparison", "", "Median, and the 90th percentile in parentheses.", ""]
    lines += _table(["metric", *(a.label for a in aggregates)], comparison_rows(aggregates))
    for aggregate in aggregates:
        lines += ["", f"## {_md(aggregate.label)}", ""]
        lines += _table(
            ["metric", "median", "p90", "runs"], [list(row) for row in setting_rows(aggregate)]
        )
        reasons = ", ".join(f"{reason} {count}" for reason, count in aggregate.reasons.items())
        lines += ["", f"End reasons: {reasons}."]
        if aggregate.not_reached:
            lines += [
                "",
                "Not reached: "
                + ", ".join(f"{name} ({reason})" for name, reason in aggregate.not_reached)
                + ".",
            ]
    if figures:
        lines += ["", "## Figures", ""]
        lines += [f"![{figure.stem}]({figure.name})" for figure in figures]
    return "\n".join(lines) + "\n"


def write_bench(
    out: ResultFiles | Path,
    bench: BenchRecord,
    aggregates: list[SettingAggregate],
    *,
    figures: list[Path] | None = None,
    preface: Sequence[str] = (),
) -> list[Path]:
    """Write the bench's files into ``out`` (a folder, or the :class:`ResultFiles` of
    one); returns the files written. Each file is written atomically; one that cannot
    be written is recorded in ``out.missing`` and the others are still written.

    ``figures`` are image files already in the folder for the report to show;
    ``preface``, lines that open ``report.md`` (:func:`markdown_report`).
    """
    files = result_files(out)
    names = setting_file_names(bench.settings)
    cases = case_records(bench)
    columns = ["setting", "case", *_POSE_COLUMNS, *_RUN_POSE_COLUMNS, *CaseMetrics.columns()]
    files.attempt(CASES_CSV, lambda p: _write_csv(p, cases, columns))
    files.attempt(CASES_JSON, lambda p: _write_json(p, {"suite": bench.suite.name,
                                                         "results": cases}))  # fmt: skip
    summaries = aggregate_records(aggregates)
    files.attempt(AGGREGATES_CSV, lambda p: _write_csv(p, summaries, list(summaries[0])
                                                       if summaries else []))  # fmt: skip
    described = []
    for setting, aggregate in zip(bench.settings, aggregates, strict=True):
        toml_name = f"{names[setting.label]}.toml"
        files.text(
            f"{SETTINGS_DIR}/{toml_name}",
            f"# posectl bench setting {setting.label!r} (--setting {setting.spec!r}); "
            "[run] start and goal come from each case\n" + setting.config.to_toml(),
        )
        described.append(
            {
                "label": setting.label,
                "spec": setting.spec,
                "differences": differences(setting.config),
                "config_file": f"{SETTINGS_DIR}/{toml_name}",
                "cases": aggregate.cases,
                "reached": aggregate.reached,
                "success_rate": aggregate.success_rate,
                "reasons": aggregate.reasons,
                "not_reached": [
                    {"case": name, "reason": reason} for name, reason in aggregate.not_reached
                ],
                "metrics": {
                    name: {"median": s.median, "p90": s.p90, "runs": s.count}
                    for name, s in aggregate.stats.items()
                },
                "config": setting.config.to_dict(),
            }
        )
    aggregates_content = {
        "suite": bench.suite.name,
        "cases": [
            {"name": c.name, "start": list(c.start), "goal": list(c.goal)}
            for c in bench.suite.cases
        ],
        "backends": _backends(bench),
        "jobs": bench.jobs,
        "external": list(bench.external),
        "wall_time_s": bench.wall_time_s,
        "version": __version__,
        "settings": described,
    }
    files.attempt(AGGREGATES_JSON, lambda p: _write_json(p, aggregates_content))
    files.text(REPORT_MD, markdown_report(bench, aggregates, figures, preface))
    return list(files.written)
