"""``posectl bench``: run suites of start/goal cases under several settings and compare.

The library works without the command line::

    from posectl import load_config
    from posectl.bench import aggregate_bench, parse_settings, resolve_suite, run_bench

    settings = parse_settings(["pinv", "ik"], load_config())
    bench = run_bench(resolve_suite("random:50:0"), settings, jobs=2)
    for aggregate in aggregate_bench(bench):
        print(aggregate.label, aggregate.success_rate, aggregate.stats["time_to_goal_s"].median)

docs/bench.md defines the suites, the settings' names, every metric and the files. The
cases, suites, metrics, bounds and the worker pool live in :mod:`posectl.evaluate`, the
floor that the bench and the sweep share; the names above stay importable from here.
"""

from ..evaluate.bounds import rtr_time, wheel_bound_time
from ..evaluate.metrics import METRICS, CaseMetrics, CaseResult, Metric, measure, measure_trace
from ..evaluate.runs import default_jobs, run_case
from ..evaluate.suites import CASE_COLUMNS, Suite, parse_cases, read_cases_file, resolve_suite
from .aggregate import SettingAggregate, Stat, aggregate, aggregate_bench
from .job import BenchFolder, BenchResult, bench_to_folder, run_bench
from .settings import BASE_LABEL, BenchSetting, named_variants, parse_setting, parse_settings

__all__ = [
    "BASE_LABEL",
    "CASE_COLUMNS",
    "METRICS",
    "BenchFolder",
    "BenchResult",
    "BenchSetting",
    "CaseMetrics",
    "CaseResult",
    "Metric",
    "SettingAggregate",
    "Stat",
    "Suite",
    "aggregate",
    "aggregate_bench",
    "bench_to_folder",
    "default_jobs",
    "measure",
    "measure_trace",
    "named_variants",
    "parse_cases",
    "parse_setting",
    "parse_settings",
    "read_cases_file",
    "resolve_suite",
    "rtr_time",
    "run_bench",
    "run_case",
    "wheel_bound_time",
]
