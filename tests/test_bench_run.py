"""Whole benches on the kinematic backend: outcomes, job-count independence, the files."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from posectl import Config, load_config
from posectl.bench import (
    BenchResult,
    CaseMetrics,
    aggregate_bench,
    parse_settings,
    resolve_suite,
    run_bench,
)
from posectl.cases import REFERENCE_CASES
from posectl.cli import main
from posectl.evaluate.metrics import MACHINE_DEPENDENT, METRICS
from posectl.record.files import load_run

KINEMATIC = Config().updated({"run": {"backend": "kinematic"}})
"""The defaults, on the kinematic backend (fast and exact)."""


@pytest.fixture(scope="module")
def reference_bench() -> BenchResult:
    """The reference suite with the defaults, in this process."""
    return run_bench(resolve_suite("reference"), parse_settings([], KINEMATIC), jobs=1)


def deterministic(bench: BenchResult) -> list[tuple[object, ...]]:
    """Everything a bench measured but the wall-clock figures, in result order."""
    rows: list[tuple[object, ...]] = []
    for result in bench.results:
        values = result.metrics.as_dict()
        kept = [values[name] for name in CaseMetrics.columns() if name not in MACHINE_DEPENDENT]
        rows.append((result.setting, result.case.name, result.path.tobytes(), *kept))
    return rows


def test_every_reference_case_is_reached_with_the_defaults(reference_bench: BenchResult) -> None:
    assert [r.case for r in reference_bench.results] == list(REFERENCE_CASES)
    config = KINEMATIC
    for result in reference_bench.results:
        m = result.metrics
        assert m.reason == "reached", result.case.name
        # The goal check: inside the square (the Euclidean error up to sqrt(2) e_tol)
        # and within the heading tolerance.
        assert m.position_error_m <= math.sqrt(2) * config.control.e_tol
        assert m.heading_error_deg <= config.control.yaw_tol
        assert m.time_to_goal_s == pytest.approx(m.steps * config.kinematic.dt)
        # No run beats the physical bound (up to the tolerance left at the goal).
        assert m.time_over_bound >= 0.97, result.case.name
        assert m.max_wheel_speed_rad_s <= config.control.phi_norm
        # The literal (bearing) law never drives backwards.
        assert m.direction_reversals == 0
        assert m.compute_time_us > 0.0
    [aggregate] = aggregate_bench(reference_bench)
    assert aggregate.success_rate == 1.0
    assert aggregate.reasons == {"reached": len(REFERENCE_CASES)}


def test_rotation_only_cases_turn_in_place(reference_bench: BenchResult) -> None:
    by_name = {r.case.name: r.metrics for r in reference_bench.results}
    for name, degrees in (("rotate-90", 90.0), ("rotate-180", 180.0), ("across-seam", 20.0)):
        m = by_name[name]
        assert m.path_length_m == pytest.approx(0.0, abs=1e-9)
        # Turned the whole way, short of the heading tolerance, and no further.
        assert degrees - 1.0 <= m.total_rotation_deg <= degrees + 1e-9
        assert m.regime_switches == 0  # in the rotate regime from the start
        assert math.isnan(m.path_ratio)  # no straight line to compare with
    forward = by_name["forward"]  # (0, 0, 0) to (2, 0, 0): straight ahead
    assert forward.path_ratio == pytest.approx(forward.path_length_m / 2.0, rel=1e-12)
    assert 0.98 < forward.path_ratio <= 1.0  # it stops inside e_tol, short of the goal


def test_aggregates_are_the_median_and_p90_of_the_cases(reference_bench: BenchResult) -> None:
    [aggregate] = aggregate_bench(reference_bench)
    for metric in METRICS:
        values = [getattr(r.metrics, metric.name) for r in reference_bench.results]
        defined = [v for v in values if math.isfinite(v)]  # path_ratio: not for rotations
        stat = aggregate.stats[metric.name]
        assert stat.median == pytest.approx(np.median(defined))
        assert stat.p90 == pytest.approx(np.percentile(defined, 90))
        expected = len(REFERENCE_CASES) - (3 if metric.name == "path_ratio" else 0)
        assert stat.count == len(defined) == expected


def test_results_do_not_depend_on_the_number_of_jobs() -> None:
    suite = resolve_suite("random:12:5")
    settings = parse_settings(["defaults", "heading+square"], KINEMATIC)
    alone = run_bench(suite, settings, jobs=1)
    pooled = run_bench(suite, settings, jobs=3)
    assert alone.jobs == 1 and pooled.jobs == 3
    assert deterministic(alone) == deterministic(pooled)
    # and the two settings did differ, so the comparison above means something
    paths = {r.setting: r.path for r in pooled.results if r.case == suite.cases[1]}
    assert not np.array_equal(paths["defaults"], paths["heading+square"])


def test_pinv_and_ik_agree_on_every_reference_case() -> None:
    bench = run_bench(resolve_suite("reference"), parse_settings(["pinv", "ik"], KINEMATIC), jobs=1)
    for pinv, ik in zip(bench.of("pinv"), bench.of("ik"), strict=True):
        assert pinv.metrics.steps == ik.metrics.steps
        assert np.allclose(pinv.path, ik.path, rtol=0.0, atol=1e-9)


def read_csv(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as stream:
        return list(csv.DictReader(stream))


def test_the_command_writes_what_it_claims(tmp_path: Path) -> None:
    cases = tmp_path / "cases.csv"
    cases.write_text(
        "name,start_x,start_y,start_yaw_deg,goal_x,goal_y,goal_yaw_deg\n"
        "ahead,0,0,0,1.5,0.5,0\n"
        "behind,10,10,0,8,10,180\n"
        "turn,0,0,170,0,0,-170\n"
    )
    variant = tmp_path / "gentle.toml"
    variant.write_text("[control]\nk1 = 0.3\nk2 = 0.3\n")
    out = tmp_path / "out"
    status = main(["bench", "--backend", "kinematic", "--cases", str(cases), "--setting", "ik",
                   "--setting", str(variant), "--setting", "heading+k3=1.0", "--jobs", "2",
                   "--out", str(out), "--traces", "-q"])  # fmt: skip
    assert status == 0
    labels = ["ik", "gentle", "heading+k3=1.0"]
    for name in ("cases.csv", "cases.json", "aggregates.csv", "aggregates.json", "report.md",
                 "histograms.png", "paths-ik.png", "paths-gentle.png",
                 "paths-heading+k3=1.0.png"):  # fmt: skip
        assert (out / name).is_file(), name
    for name in ("histograms.png", "paths-ik.png"):
        assert (out / name).read_bytes().startswith(b"\x89PNG")

    rows = read_csv(out / "cases.csv")
    assert [(r["setting"], r["case"]) for r in rows] == [
        (label, case) for label in labels for case in ("ahead", "behind", "turn")
    ]
    assert all(r["reached"] == "True" and r["reason"] == "reached" for r in rows)
    assert [float(r["goal_x"]) for r in rows[:3]] == [1.5, 8.0, 0.0]
    for row in rows:
        assert float(row["time_to_goal_s"]) == pytest.approx(int(row["steps"]) * 0.05)
        assert float(row["time_over_bound"]) == pytest.approx(
            float(row["time_to_goal_s"]) / float(row["bound_time_s"])
        )
    per_case = json.loads((out / "cases.json").read_text())
    assert [r["case"] for r in per_case["results"]] == [r["case"] for r in rows]
    assert per_case["results"][4]["path_length_m"] == pytest.approx(float(rows[4]["path_length_m"]))

    aggregates = read_csv(out / "aggregates.csv")
    assert [a["setting"] for a in aggregates] == labels
    for aggregate in aggregates:
        mine = [float(r["path_length_m"]) for r in rows if r["setting"] == aggregate["setting"]]
        assert float(aggregate["success_rate"]) == 1.0
        assert float(aggregate["path_length_m_median"]) == pytest.approx(np.median(mine))
        assert float(aggregate["path_length_m_p90"]) == pytest.approx(np.percentile(mine, 90))

    summary = json.loads((out / "aggregates.json").read_text())
    described = {s["label"]: s for s in summary["settings"]}
    # --backend kinematic is a difference too where the default backend is another one.
    kinematic = {} if Config().run.backend == "kinematic" else {"run.backend": "kinematic"}
    assert described["ik"]["differences"] == {"control.formulation": "ik", **kinematic}
    assert described["gentle"]["differences"] == {"control.k1": 0.3, "control.k2": 0.3, **kinematic}
    assert described["heading+k3=1.0"]["config"]["control"]["k3"] == 1.0
    # Each setting's TOML file reads back as its configuration.
    saved = load_config(out / described["gentle"]["config_file"])
    assert (saved.control.k1, saved.control.k2, saved.control.formulation) == (0.3, 0.3, "pinv")

    report = (out / "report.md").read_text()
    assert "| metric | ik | gentle | heading+k3=1.0 |" in report
    assert report.count("3/3 (100%)") == 3 + 3  # comparison row and each setting's table
    assert "![histograms](histograms.png)" in report

    # --traces keeps every run's folder, readable by posectl plot.
    run = load_run(out / "runs" / "gentle" / "behind")
    assert run.summary.reached and len(run.trace) == int(rows[4]["steps"]) + 1


def test_runs_that_do_not_reach_are_reported_and_exit_1(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    status = main(["bench", "--backend", "kinematic", "--suite", "random:3:0", "--time-limit", "1",
                   "--jobs", "1",
                   "--out", str(out), "--no-plots"])  # fmt: skip
    assert status == 1
    rows = read_csv(out / "cases.csv")
    assert {r["reason"] for r in rows} == {"timeout"}
    assert all(r["time_to_goal_s"] == "" for r in rows)  # not defined, not zero
    printed = capsys.readouterr().out
    assert "0/3 reached" in printed and "not reached: random-0-0 (timeout)" in printed
    assert not list(out.glob("*.png"))
    summary = json.loads((out / "aggregates.json").read_text())
    assert summary["settings"][0]["metrics"]["time_to_goal_s"] == {
        "median": None,
        "p90": None,
        "runs": 0,
    }


def test_a_bench_never_paces_to_the_wall_clock() -> None:
    from posectl.evaluate.runs import case_config

    watched = KINEMATIC.updated({"run": {"realtime": True}})
    config = case_config(watched, REFERENCE_CASES[2])
    assert not config.run.realtime
    assert (config.run.start, config.run.goal) == (
        REFERENCE_CASES[2].start,
        REFERENCE_CASES[2].goal,
    )
