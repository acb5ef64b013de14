"""posectl sweep: axes and their one-line errors, the files, runs equal single runs,
results independent of where they ran (local processes, a real Dask LocalCluster),
Ctrl-C keeps what finished."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from posectl import load_config
from posectl.bench import resolve_suite
from posectl.cli import main
from posectl.errors import ConfigError
from posectl.evaluate.metrics import MACHINE_DEPENDENT
from posectl.evaluate.runs import CaseTask, capped_jobs, case_config, run_case
from posectl.sweep import axis_points, parse_axes, plan_sweep, run_sweep
from posectl.sweep.axes import parse_axis, point_config
from posectl.sweep.plan import TYPICAL_RUN_S, format_duration

POSECTL = [sys.executable, "-m", "posectl.cli"]
KINEMATIC = load_config(overrides={"run": {"backend": "kinematic"}})


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as file:
        return list(csv.DictReader(file))


def _stable(rows: list[dict[str, str]]) -> list[dict[str, str]]:
    """The rows without the wall-clock columns."""
    return [{k: v for k, v in row.items() if k not in MACHINE_DEPENDENT} for row in rows]


def test_grid_and_random_axes_cross_in_order() -> None:
    axes = parse_axes(["k1=0.1:0.3:3", "phi_norm=1:100:3:log"], ["k3=0.5:5"], samples=4)
    points = axis_points(axes, 4, seed=1)
    assert points.shape == (3 * 3 * 4, 3)
    assert np.allclose(points[::12, 0], [0.1, 0.2, 0.3])  # the first grid axis varies slowest
    assert np.allclose(points[:12:4, 1], [1.0, 10.0, 100.0])
    draws = points[:4, 2]
    assert np.all((draws >= 0.5) & (draws <= 5.0)) and len(set(draws)) == 4
    assert np.array_equal(points[4:8, 2], draws)  # the same draws at every grid point
    assert np.array_equal(axis_points(axes, 4, seed=1), points)  # seeded


def test_random_axes_alone_are_the_draws(tmp_path: Path) -> None:
    axes = parse_axes([], ["k1=0.1:1.5", "k3=0.5:5"], samples=5)
    points = axis_points(axes, 5, seed=1)
    assert points.shape == (5, 2)
    assert np.all((points[:, 0] >= 0.1) & (points[:, 0] <= 1.5))
    # README's example, on the kinematic backend and a small suite
    out = tmp_path / "random"
    code = main(["sweep", "--backend", "kinematic", "--random", "k1=0.1:1.5", "--random",
                 "k3=0.5:5", "--samples", "5", "--seed", "1", "--suite", "random:3:0",
                 "--no-plots", "--out", str(out)])  # fmt: skip
    assert code == 0
    rows = _rows(out / "runs.csv")
    assert len(rows) == 15 and len({row["k1"] for row in rows}) == 5


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--grid", "kk=0:1:3"], "--grid 'kk=0:1:3': unknown setting 'kk'; see `posectl config`"),
        (["--grid", "k1=1.5:0.1:3"], "--grid 'k1=1.5:0.1:3': FIRST = 1.5 > LAST = 0.1"),
        (["--grid", "k1=0.1:1.5:0"], "COUNT = '0'; expected an integer >= 1"),
        (["--grid", "k1=0:1.5:3"], "FIRST = 0 is outside k1's bounds; expected a finite"),
        (["--grid", "yaw_tol=1:200:3"], "LAST = 200 is outside yaw_tol's bounds"),
        (["--grid", "k1=0.1:x:3"], "--grid 'k1=0.1:x:3': LAST = 'x' is not a number"),
        (["--grid", "k1=0.1:1.5"], "--grid 'k1=0.1:1.5': expected KEY=FIRST:LAST:COUNT[:log]"),
        (["--grid", "formulation=1:2:2"], "formulation is not a number"),
        (["--grid", "dt=0.01:0.1:2"], "'dt' is in several sections (kinematic, mujoco)"),
        (["--grid", "k1=-1:1:3:log"], "log spacing needs FIRST > 0"),
        (["--grid", "seed=0:1:3"], "3 points from 0 to 1 round to 2 distinct values"),
        (["--grid", "max_steps=1:10:3"], "the sweep's point max_steps = 1: time limit 120 s"),
        (["--grid", "kinematic.dt=0.000001:0.00001:2"], "is 120,000,000 control steps, more"),
        (["--grid", "seed=1:100:60:log"], "expected COUNT <= "),
        (["--random", "k3=0.5:5"], "--random needs --samples N"),
        (["--grid", "k1=0.1:1:2", "--grid", "control.k1=0.2:1:2"], "already swept"),
        (["--grid", "k1=0.1:1:2", "--grid", "k2,k1=0.2:1:2"], "[control] k1 is already swept"),
        (["--grid", "k1,formulation=0.1:1:2"], "formulation is not a number"),
        ([], "no axis"),
        (["--grid", "k1=0.1:1:2", "--backend", "coppeliasim"], "runs on kinematic or mujoco"),
        (["--grid", "k1=0.1:1:2", "--suite", "random:0:1"], "--suite 'random:0:1'"),
        (["--grid", "k1=0.1:1:2", "--traces", "5"], "--traces 5: no such point; expected 0 to 1"),
    ],
)
def test_bad_axes_get_one_line_and_exit_2_before_anything_runs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str], message: str
) -> None:
    out = tmp_path / "out"
    status = main(["sweep", "--backend", "kinematic", *args, "--out", str(out)])
    err = capsys.readouterr().err
    assert status == 2
    assert err.startswith("posectl: error: ") and message in err, err
    assert len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_one_axis_may_set_several_settings() -> None:
    plan = plan_sweep(KINEMATIC, resolve_suite(), grid=["k1,k2=0.2:1.2:3"])
    configs = [point_config(KINEMATIC, plan.axes, v) for v in plan.points]
    assert [(c.control.k1, c.control.k2) for c in configs] == [(0.2, 0.2), (0.7, 0.7), (1.2, 1.2)]


def test_a_sweep_writes_its_files_and_every_run_equals_a_single_run(tmp_path: Path) -> None:
    suite = resolve_suite("random:3:4")
    plan = plan_sweep(KINEMATIC, suite, grid=["k1=0.3:1.2:2", "k3=1:4:2"], engine="runs")
    result = run_sweep(plan, tmp_path, jobs=1)
    names = {p.name for p in result.files}
    for name in ("runs.csv", "points.csv", "best.csv", "sweep.json", "report.html"):
        assert name in names
    assert {"heatmap-success.png", "heatmap-time.png"} <= names
    rows = _rows(tmp_path / "runs.csv")
    assert len(rows) == plan.runs == 12 and len(result.aggregates) == 4
    for row in rows:
        point, case = int(row["point"]), suite.cases[int(row["run"]) % 3]
        config = point_config(KINEMATIC, plan.axes, plan.points[point])
        assert float(row["k1"]) == config.control.k1 and row["case"] == case.name
        single = run_case(CaseTask(0, "single", case, case_config(config, case))).metrics
        assert row["reason"] == single.reason and int(row["steps"]) == single.steps
        assert float(row["position_error_m"]) == single.position_error_m
        assert float(row["path_length_m"]) == single.path_length_m
        assert float(row["path_ratio"]) == pytest.approx(single.path_ratio, rel=1e-12)
    points = _rows(tmp_path / "points.csv")
    unstable = {row["k1"]: row["predicted_unstable"] for row in points}
    assert unstable == {"0.3": "false", "1.2": "true"}  # max(k1, k2) >= 1, the bearing law
    assert {row["k1"]: row["predicted_regime"] for row in points} == {"0.3": "", "1.2": "spiral"}
    assert all(float(row["path_ratio_p90"]) >= float(row["path_ratio_median"]) for row in points)
    info = json.loads((tmp_path / "sweep.json").read_text())
    assert info["runs_done"] == 12 and info["versions"]["numpy"]


def test_one_axis_draws_lines_and_parquet_has_the_csv_rows(tmp_path: Path) -> None:
    pytest.importorskip("pyarrow")
    import pyarrow.parquet as pq

    plan = plan_sweep(KINEMATIC, resolve_suite("random:2:0"), grid=["k3=0.5:4:3:log"])
    result = run_sweep(plan, tmp_path, jobs=1)
    assert "line-metrics.png" in {p.name for p in result.files}
    table = pq.read_table(tmp_path / "runs.parquet")
    rows = _rows(tmp_path / "runs.csv")
    assert table.num_rows == len(rows) == 6
    assert table.column("case").to_pylist() == [row["case"] for row in rows]


def test_results_do_not_depend_on_where_they_ran(tmp_path: Path) -> None:
    distributed = pytest.importorskip("distributed")
    suite = resolve_suite("random:4:2")
    plan = plan_sweep(KINEMATIC, suite, grid=["k1=0.3:1.1:3"], chunk_runs=2)
    run_sweep(plan, tmp_path / "here", jobs=1)
    run_sweep(plan, tmp_path / "local", jobs=2)
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        status = main(["sweep", "-q", "--backend", "kinematic", "--grid", "k1=0.3:1.1:3",
                       "--suite", "random:4:2", "--chunk-runs", "2", "--scheduler",
                       cluster.scheduler_address, "--out", str(tmp_path / "dask")])  # fmt: skip
        assert status in (0, 1)
        bench = ["bench", "-q", "--backend", "kinematic", "--suite", "random:4:2", "--setting",
                 "k1=0.3", "--setting", "ik", "--no-plots"]  # fmt: skip
        assert main([*bench, "--scheduler", cluster.scheduler_address,
                     "--out", str(tmp_path / "bench-dask")]) in (0, 1)  # fmt: skip
    assert main([*bench, "--jobs", "1", "--out", str(tmp_path / "bench-here")]) in (0, 1)
    bench_here = _stable(_rows(tmp_path / "bench-here" / "cases.csv"))
    assert len(bench_here) == 8
    assert _stable(_rows(tmp_path / "bench-dask" / "cases.csv")) == bench_here
    here = _stable(_rows(tmp_path / "here" / "runs.csv"))
    assert len(here) == 12
    assert _stable(_rows(tmp_path / "local" / "runs.csv")) == here
    assert _stable(_rows(tmp_path / "dask" / "runs.csv")) == here
    info = json.loads((tmp_path / "dask" / "sweep.json").read_text())
    assert info["where"].startswith("Dask cluster tcp://")
    assert len(info["workers"]) == 2  # both workers ran chunks
    for name in ("points.csv", "best.csv"):
        assert (tmp_path / "dask" / name).read_text() == (tmp_path / "here" / name).read_text()


def test_a_scheduler_that_does_not_answer_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    pytest.importorskip("distributed")
    status = main(["sweep", "--backend", "kinematic", "--grid", "k1=0.3:1:2", "--scheduler",
                   "tcp://127.0.0.1:9", "--out", str(tmp_path / "o")])  # fmt: skip
    err = capsys.readouterr().err
    assert status == 2 and err.startswith("posectl: error: --scheduler 'tcp://127.0.0.1:9'")
    assert len(err.strip().splitlines()) == 1


def _group_members(group: int) -> list[int]:
    """The processes still alive in process group ``group`` (from /proc)."""
    alive = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:  # ended meanwhile
            continue
        if fields[0] != "Z" and int(fields[2]) == group:
            alive.append(int(stat.parent.name))
    return alive


@pytest.mark.parametrize(
    ("stop", "said"), [(signal.SIGINT, "interrupted"), (signal.SIGTERM, "terminated (SIGTERM)")]
)
def test_ctrl_c_keeps_and_reports_what_finished(
    tmp_path: Path, stop: signal.Signals, said: str
) -> None:
    """Ctrl-C to the terminal's process group, or SIGTERM to the sweep alone: what finished
    is written, and no worker, forkserver or tracker is left behind."""
    out = tmp_path / "D"
    process = subprocess.Popen(
        [*POSECTL, "sweep", "--backend", "mujoco", "--engine", "runs", "--grid",
         "k1=0.2:0.9:40", "--suite", "reference", "--jobs", "2", "--chunk-runs", "2",
         "--out", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
    )  # fmt: skip
    runs = out / "runs.csv"
    streamed = out / f".runs.posectl-tmp-{process.pid}.csv"  # renamed when the sweep ends
    deadline = time.monotonic() + 120.0
    while time.monotonic() < deadline:  # wait for finished runs on disk, not a fixed time
        if streamed.exists() and len(streamed.read_text().splitlines()) > 3:
            break
        time.sleep(0.1)
    if stop == signal.SIGINT:
        os.killpg(process.pid, stop)  # as a terminal's Ctrl-C: the whole group
    else:
        process.send_signal(stop)  # as `kill PID`: the sweep alone
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 130, stderr
    assert "Traceback" not in stderr and f"posectl: {said}: " in stderr
    rows = _rows(runs)
    assert 3 <= len(rows) < 40 * 14
    assert f"posectl: {said}: {len(rows)} of 560 runs finished" in stderr
    deadline = time.monotonic() + 30.0
    while _group_members(process.pid) and time.monotonic() < deadline:
        time.sleep(0.1)  # the workers end at once; the forkserver when it sees the end
    assert _group_members(process.pid) == []
    info = json.loads((out / "sweep.json").read_text())
    assert info["interrupted"] is True and info["runs_done"] == len(rows)
    assert (out / "report.html").exists() and (out / "points.csv").exists()
    assert not streamed.exists()
    assert "runs.csv" in json.loads((out / ".posectl-manifest.json").read_text())["files"]


def test_the_library_refuses_a_point_outside_the_bounds() -> None:
    with pytest.raises(ConfigError, match="outside phi_norm's bounds"):
        plan_sweep(KINEMATIC, resolve_suite(), grid=["phi_norm=0:5:3"])


def test_sweep_json_counts_the_runs_that_went_one_by_one(tmp_path: Path) -> None:
    """The vector engine takes no run with localization noise: those go one by one, and
    sweep.json and the summary line say how many."""
    noisy = tmp_path / "noisy.toml"
    noisy.write_text("[kinematic]\nnoise_xy = 0.001\n")
    for name, extra, expected in (("plain", [], 0), ("noisy", ["--config", str(noisy)], 4)):
        out = tmp_path / name
        code = main(["sweep", "--backend", "kinematic", "--grid", "k1=0.2:0.8:2", "--suite",
                     "random:2:0", "--no-plots", "--quiet", "--out", str(out), *extra])  # fmt: skip
        assert code == 0
        info = json.loads((out / "sweep.json").read_text())
        assert info["engine"] == "vector" and info["runs_one_by_one"] == expected


def test_a_log_on_stderr_ends_with_the_summary_not_a_stale_progress_line(
    tmp_path: Path,
) -> None:
    out = tmp_path / "out"
    log = tmp_path / "stderr.log"
    with log.open("w") as stderr:
        done = subprocess.run(
            [sys.executable, "-m", "posectl.cli", "sweep", "--backend", "kinematic",
             "--grid", "k1=0.2:0.6:2", "--suite", "random:2:0", "--no-plots", "--jobs", "1",
             "--out", str(out)],
            stdout=subprocess.PIPE, stderr=stderr, text=True, timeout=600, check=False,
        )  # fmt: skip
    assert done.returncode == 0
    summary = done.stdout.strip().splitlines()[-1]
    assert summary.startswith("posectl sweep: 4 of 4 runs")
    lines = log.read_text().strip().splitlines()
    assert lines[-1] == summary
    # what is being written is said, step by step, before the summary
    said = [line for line in lines if line.endswith(" …")]
    assert said[:3] == ["posectl sweep: writing runs.csv and runs.parquet …",
                        "posectl sweep: gain check of 2 points …",
                        "posectl sweep: writing points.csv …"], said  # fmt: skip
    # stdout and stderr into one file: the summary once
    both = tmp_path / "both.log"
    with both.open("w") as stream:
        subprocess.run(
            [sys.executable, "-m", "posectl.cli", "sweep", "--backend", "kinematic",
             "--grid", "k1=0.2:0.6:2", "--suite", "random:2:0", "--no-plots", "--jobs", "1",
             "--out", str(tmp_path / "again")],
            stdout=stream, stderr=stream, text=True, timeout=600, check=True,
        )  # fmt: skip
    assert both.read_text().count("posectl sweep: 4 of 4 runs") == 1


def test_a_cases_file_out_of_range_is_refused_as_bench_and_run_refuse_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cases = tmp_path / "cases.csv"
    cases.write_text(
        "name,start_x,start_y,start_yaw_deg,goal_x,goal_y,goal_yaw_deg\nfar,0,0,0,1e300,0,0\n"
    )
    messages = []
    for command in ("sweep", "bench"):
        axis = ["--grid", "k1=0.2:0.5:2"] if command == "sweep" else []
        status = main([command, "--backend", "kinematic", *axis, "--cases", str(cases),
                       "--out", str(tmp_path / command)])  # fmt: skip
        err = capsys.readouterr().err.strip()
        assert status == 2 and len(err.splitlines()) == 1, err
        assert not (tmp_path / command).exists()
        messages.append(err)
    assert messages[0] == messages[1]
    assert "x = 1e+300 is out of range" in messages[0]


def test_a_huge_sweep_is_refused_with_its_size_before_anything_is_planned(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "huge"
    status = main(["sweep", "--backend", "kinematic", "--suite", "random:1000:0", "--grid",
                   "k1=0.1:1.5:1000", "--grid", "k3=0.5:5:1000", "--out", str(out)])  # fmt: skip
    err = capsys.readouterr().err.strip()
    assert status == 2 and len(err.splitlines()) == 1 and not out.exists(), err
    assert "the sweep is 1,000,000,000 runs (1,000,000 points x 1,000 cases), about 600 GB" in err
    assert "more than --max-runs 10,000,000" in err
    # and the time at a typical run's cost: 10⁹ runs x 0.1 ms over the processes
    workers = capped_jobs(None)[0]
    hours = f"{1e9 * TYPICAL_RUN_S['vector', 'kinematic'] / workers / 3600:.3g} h"
    process = "process" if workers == 1 else "processes"
    assert f"about {hours} on {workers} {process} (0.1 ms a run, typical)" in err
    # the same under a lower cap, and a random axis of a billion draws
    assert main(["sweep", "--backend", "kinematic", "--random", "k1=0.1:1", "--samples",
                 "1000000000", "--out", str(out)]) == 2  # fmt: skip
    assert "1,000,000,000 points x 14 cases" in capsys.readouterr().err
    assert main(["sweep", "--backend", "kinematic", "--grid", "k1=0.1:1:3", "--suite",
                 "random:4:0", "--max-runs", "11", "--out", str(out)]) == 2  # fmt: skip
    assert "the sweep is 12 runs (3 points x 4 cases)" in capsys.readouterr().err
    assert not out.exists()


def test_a_dry_run_prints_the_plan_and_runs_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "dry"
    status = main(["sweep", "--backend", "kinematic", "--grid", "k1=0.2:0.6:3", "--suite",
                   "random:5:0", "--dry-run", "--out", str(out)])  # fmt: skip
    printed = capsys.readouterr().out.strip()
    assert status == 0 and not out.exists()
    assert printed.startswith("posectl sweep plan: 15 runs (3 points x 5 cases), about 9 kB")
    assert "vector engine" in printed and "s on " in printed and "runs timed here" in printed


def test_a_sweep_larger_than_the_free_disk_is_refused(tmp_path: Path) -> None:
    from posectl.sweep.plan import PlanSize
    from posectl.sweep.run import check_disk

    check_disk(tmp_path / "new" / "folder", PlanSize(10, 10))  # fits
    with pytest.raises(ConfigError, match=r"about 6 PB of runs.csv .* free on"):
        check_disk(tmp_path / "new" / "folder", PlanSize(10**9, 10**4))


@pytest.mark.parametrize("log", [False, True])
def test_a_grid_value_is_worked_out_from_its_index_as_linspace_makes_it(log: bool) -> None:
    rng = np.random.default_rng(3)
    for _ in range(200):
        first, last = sorted(float(x) for x in rng.uniform(0.001, 50.0, 2))
        count = int(rng.integers(1, 3000))
        axis = parse_axis(f"k1={first!r}:{last!r}:{count}" + (":log" if log else ""),
                          "--grid", random=False)  # fmt: skip
        made = np.geomspace(first, last, count) if log else np.linspace(first, last, count)
        assert np.array_equal(axis.grid(), np.clip(made, first, last))  # bit for bit
        some = rng.integers(0, count, 7)
        assert np.array_equal(axis.grid_at(some), axis.grid()[some])


def test_planning_holds_no_axis_and_no_point_whole() -> None:
    import tracemalloc

    from posectl.sweep.run import measured_regimes

    tracemalloc.start()
    plan = plan_sweep(KINEMATIC, resolve_suite("random:2:0"), grid=["k1=0.1:1:1000000000"],
                      max_runs=3 * 10**9)  # fmt: skip
    rows = plan.points.rows(10**9 - 3, 10**9)
    regimes = measured_regimes(plan, [0, 1]).regimes
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 20 * 2**20, peak  # an axis of 10⁹ floats would be 8 GB
    assert rows[-1, 0] == 1.0 and rows[0, 0] == np.linspace(0.1, 1.0, 10**9)[-3]
    assert len(regimes) == 10**9 and regimes[5] == "" and regimes.flagged() == 0


def test_the_regimes_are_held_where_measured() -> None:
    from posectl.sweep.predicted import Regimes

    regimes = Regimes(5, {1: "spiral", 3: "other"})
    assert list(regimes) == ["", "spiral", "", "other", ""] and regimes[-2] == "other"
    assert regimes[1:4] == ["spiral", "", "other"] and regimes.flagged() == 2
    assert "spiral" in regimes and "" in regimes and "orbit" not in regimes
    assert "" not in Regimes(1, {0: "spiral"})
    with pytest.raises(IndexError):
        regimes[5]


def test_durations_are_said_in_three_figures() -> None:
    said = [format_duration(s) for s in (1e-4, 0.3, 5.5, 150, 50_000, 1e5, 1e7)]
    assert said == ["0.1 ms", "300 ms", "5.5 s", "2.5 min", "13.9 h", "1.16 days", "116 days"]


@pytest.mark.parametrize(
    ("grid", "random", "samples", "skipped"),
    [
        (["k1=0.1:1.5:201", "k3=0.5:5:2"], [], None, "no heatmap: k1 has 201 values, more"),
        (["k1=0.1:1.5:200", "k3=0.5:5:200"], [], None, ""),
        ([], ["k1=0.1:1.5", "k3=0.5:5"], 40_001, "no map: 40,001 points, more than the 40,000"),
        ([], ["k1=0.1:1.5", "k3=0.5:5"], 40_000, ""),
        (["k1=0.1:1.5:10001"], [], None, "no line plot: 10,001 points, more than the 10,000"),
        (["k1=0.1:1.5:10000"], [], None, ""),
    ],
)
def test_figures_of_more_points_than_they_show_are_skipped_before_planning_draws_them(
    grid: list[str], random: list[str], samples: int | None, skipped: str
) -> None:
    from posectl.sweep.plan import figures_skipped

    plan = plan_sweep(KINEMATIC, resolve_suite("random:1:0"), grid=grid, random=random,
                      samples=samples)  # fmt: skip
    said = figures_skipped(plan)
    assert said.startswith(skipped) if skipped else said == ""


def test_a_skipped_figure_is_a_note_and_named_in_sweep_json(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "wide"
    status = main(["sweep", "--backend", "kinematic", "--grid", "k1=0.1:1.5:201", "--grid",
                   "k3=0.5:0.5:1", "--suite", "random:1:0", "--jobs", "1",
                   "--out", str(out)])  # fmt: skip
    err = capsys.readouterr().err
    assert status in (0, 1)
    assert "no heatmap: k1 has 201 values, more than the 200 a heatmap shows per axis" in err
    info = json.loads((out / "sweep.json").read_text())
    assert info["figures_skipped"].startswith("no heatmap: k1 has 201 values")
    assert not list(out.glob("heatmap-*.png")) and (out / "report.html").is_file()


def test_a_refused_sweep_imports_neither_matplotlib_nor_numba_nor_the_bench() -> None:
    code = (
        "import sys\nfrom posectl.cli import main\n"
        "status = main(['sweep', '--backend', 'kinematic', '--grid', 'k1=0.1:1:1000000000'])\n"
        "heavy = ('matplotlib', 'numba', 'posectl.bench.command', 'rich.progress', 'pyarrow')\n"
        "print(status, [name for name in heavy if name in sys.modules])\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=300, check=True)  # fmt: skip
    assert done.stdout.split("\n")[0] == "2 []", done.stdout + done.stderr
    assert "more than --max-runs" in done.stderr and len(done.stderr.splitlines()) == 1
