"""The bench on the kinematic backend without paths runs each setting's cases at once in
the compiled executor: every result equals the one run of each case (to 1e-9, the
wall-clock figures left out), end sentences included, and the files are the same."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from _sweep_compare import assert_same_runs, rows

from posectl import load_config
from posectl.bench import bench_to_folder, parse_settings, resolve_suite, run_bench
from posectl.cli import main
from posectl.evaluate.metrics import MACHINE_DEPENDENT, CaseMetrics

pytest.importorskip("numba")  # the compiled executor (the `fast` extra)

SPECS = ["defaults", "ik+tolerance=square", "k1=3+k2=0.1", "run.stall_time=1"]
"""Settings that reach, grow past the distance limit, time out and stall."""


def _same(a: object, b: object) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        return (math.isnan(a) and math.isnan(b)) or math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-9)
    return a == b


def test_every_compiled_result_equals_its_single_run() -> None:
    base = load_config(overrides={"run": {"backend": "kinematic", "time_limit": 20.0}})
    suite = resolve_suite("random:4:3")
    settings = parse_settings(SPECS, base)
    single = run_bench(suite, settings, jobs=1)
    compiled = run_bench(suite, settings, jobs=1, paths=False)
    assert single.jobs == compiled.jobs == 1
    reasons = set()
    for one, many in zip(single.results, compiled.results, strict=True):
        assert (one.setting, one.case) == (many.setting, many.case)
        assert len(one.path) > 0 and many.path.shape == (0, 2)  # the executor keeps none
        assert one.start.as_row() == pytest.approx(many.start.as_row(), abs=1e-12)
        assert one.goal.as_row() == pytest.approx(many.goal.as_row(), abs=1e-12)
        for name in CaseMetrics.columns():
            if name not in MACHINE_DEPENDENT:
                a, b = getattr(one.metrics, name), getattr(many.metrics, name)
                assert type(a) is type(b) and _same(a, b), (one.setting, one.case.name, name)
        reasons.add(one.metrics.reason)
    assert reasons == {"reached", "diverged", "timeout"}


def test_the_command_writes_the_same_cases_without_plots(tmp_path: Path) -> None:
    args = ["bench", "--backend", "kinematic", "--suite", "random:3:3", "--setting", "k1=3+k2=0.1",
            "--setting", "defaults", "--jobs", "1", "-q"]  # fmt: skip
    assert main([*args, "--out", str(tmp_path / "runs")]) == 1  # k1=3+k2=0.1 does not reach
    assert main([*args, "--no-plots", "--out", str(tmp_path / "compiled")]) == 1
    single, compiled = (
        rows(tmp_path / "runs" / "cases.csv"),
        rows(tmp_path / "compiled" / "cases.csv"),
    )
    for row in (*single, *compiled):
        row["point"] = row["setting"]  # what assert_same_runs names a row by
    assert_same_runs(single, compiled)


def test_the_library_job_writes_the_bench_files(tmp_path: Path) -> None:
    settings = parse_settings(
        ["defaults"], load_config(overrides={"run": {"backend": "kinematic"}})
    )
    job = bench_to_folder(resolve_suite("random:3:0"), settings, tmp_path / "lib", plots=False)
    assert job.exit_status == 0 and job.folder == tmp_path / "lib"
    written = {path.relative_to(job.folder).as_posix() for path in job.files.written}
    assert {"cases.csv", "aggregates.json", "report.md", "settings/defaults.toml"} <= written
    assert [a.reached for a in job.aggregates] == [3]
    assert len(rows(job.folder / "cases.csv")) == 3
