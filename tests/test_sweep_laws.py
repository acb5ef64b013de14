"""The laws beyond the lecture's in the vectorized engine: every run's metrics equal a
single ``posectl run``'s of the same case and settings (the runs engine is that path),
over the reference suite and a seeded random one, with gains that reach and gains that
fail; the final poses equal single runs'; ``posectl sweep --law`` runs them all in the
engine."""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from _sweep_compare import assert_same_runs
from _sweep_compare import rows as rows_of

from posectl import load_config
from posectl.bench import resolve_suite
from posectl.cases import case_poses
from posectl.cli import main
from posectl.compiled import OUTPUTS, REASONS, executor_ready, loop_settings, run_robots
from posectl.config import Config
from posectl.evaluate.runs import case_config
from posectl.jobs import kernel_params, run
from posectl.sweep import plan_sweep, run_sweep
from posectl.sweep.groups import Batch

GRIDS = {  # one value of the last axis fails (runs time out or diverge)
    "polar": ["k_rho=1:3:2", "k_alpha=1:8:2"],
    "graceful": ["k_phi=1:3:2", "v_angular_min_in_place=0.25:1.5:2"],
    "rtr": ["k_heading=2:40:2", "wheel_accel_rad_s2=0.05:10:2"],
    "fastest": ["e_tol=0.005:0.02:2", "phi_norm=0.2:10:2"],
}
"""Axes per law, named by the law's own settings."""


def _base(law: str) -> Config:
    return load_config(overrides={"run": {"backend": "kinematic", "time_limit": 20.0},
                                  "control": {"law": law}})  # fmt: skip


@pytest.mark.parametrize("suite", ["reference", "random:12:4"])
@pytest.mark.parametrize("law", list(GRIDS))
def test_every_run_of_a_law_equals_a_single_run(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, law: str, suite: str
) -> None:
    base = _base(law)
    results = {}
    for engine in ("runs", "vector"):
        if engine == "vector":  # every run goes through the compiled loop, none one by one

            def one_by_one(*args: object) -> None:
                raise AssertionError(f"a {law} run went one by one")

            monkeypatch.setattr("posectl.sweep.columns.run_single", one_by_one)
        plan = plan_sweep(base, resolve_suite(suite), grid=GRIDS[law], engine=engine, jobs=1)
        run_sweep(plan, tmp_path / engine, jobs=1, plots=False)
        results[engine] = rows_of(tmp_path / engine / "runs.csv")
    single, vector = results["runs"], results["vector"]
    assert len(single) == len(resolve_suite(suite).cases) * 4
    for a, b in zip(single, vector, strict=True):  # reason and steps exact
        assert (a["reason"], a["steps"]) == (b["reason"], b["steps"]), (a["case"], a["point"])
    assert_same_runs(single, vector)
    reasons = Counter(row["reason"] for row in single)
    assert reasons["reached"] > 0 and reasons["reached"] < len(single), reasons  # some fail


@pytest.mark.parametrize("law", list(GRIDS))
def test_the_final_poses_equal_single_runs(law: str) -> None:
    config = _base(law)
    cases = list(resolve_suite("random:6:9").cases)
    configs = [config] * len(cases)
    assert executor_ready(config)
    batch = Batch(np.arange(len(cases)), configs, cases)
    form, params, constants = kernel_params(batch.configs)
    starts, goals = case_poses(cases)
    settings = loop_settings(batch.configs)  # the time limit is _base's 20 s
    out = run_robots(form, starts, goals, params, settings, constants)
    for i, case in enumerate(cases):
        single = run(case_config(config, case))
        assert REASONS[int(out[i, OUTPUTS.index("reason")])] == single.reason
        assert out[i, OUTPUTS.index("steps")] == single.steps
        final = out[i, [OUTPUTS.index("x"), OUTPUTS.index("y"), OUTPUTS.index("yaw")]]
        assert np.allclose(final, single.final.as_row().ravel(), rtol=0.0, atol=1e-9)


def test_a_law_sweep_on_the_command_line_runs_in_the_engine(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "polar"
    status = main(["sweep", "--backend", "kinematic", "--law", "polar", "--grid",
                   "k_rho=1:3:2", "--suite", "random:4:0", "--jobs", "1", "--chunk-runs", "8",
                   "--out", str(out)])  # fmt: skip
    assert status == 0
    said = capsys.readouterr()
    assert "vector engine" in said.out + said.err
    assert json.loads((out / "sweep.json").read_text())["engine"] == "vector"
    rows = rows_of(out / "runs.csv")
    assert len(rows) == 8 and {row["reason"] for row in rows} == {"reached"}
    # one chunk, one batch in the compiled loop: one compute time per step for all its
    # runs (one by one, each run would measure its own)
    assert len({row["compute_time_us"] for row in rows}) == 1


@pytest.mark.parametrize(
    ("law", "grid"),
    [("lecture", ["k1=0.3:0.9:2"]), ("rtr", ["k_heading=2:40:2"]),
     ("fastest", ["phi_norm=0.2:10:2"])],
)  # fmt: skip
def test_a_plant_with_an_acceleration_limit_runs_in_the_engine_as_single_runs(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, law: str, grid: list[str]
) -> None:
    """The kinematic plant's wheel acceleration limit (backends.kinematic.plant_step, the
    backend's step) is simulated in the loop: no run goes one by one, each equals its
    single run, and the limit shows (the runs take longer than without it)."""
    limited = _base(law).updated({"kinematic": {"wheel_accel_limit": 5.0}})
    assert executor_ready(limited)
    assert not executor_ready(limited.updated({"kinematic": {"noise_xy": 0.001}}))
    results = {}
    for engine in ("runs", "vector"):
        if engine == "vector":

            def one_by_one(*args: object) -> None:
                raise AssertionError(f"a {law} run went one by one")

            monkeypatch.setattr("posectl.sweep.columns.run_single", one_by_one)
        plan = plan_sweep(limited, resolve_suite("random:8:2"), grid=grid, engine=engine,
                          jobs=1)  # fmt: skip
        run_sweep(plan, tmp_path / engine, jobs=1, plots=False)
        results[engine] = rows_of(tmp_path / engine / "runs.csv")
    single, vector = results["runs"], results["vector"]
    for a, b in zip(single, vector, strict=True):
        assert (a["reason"], a["steps"]) == (b["reason"], b["steps"]), (a["case"], a["point"])
    assert_same_runs(single, vector)
    free = plan_sweep(_base(law), resolve_suite("random:8:2"), grid=grid, engine="vector", jobs=1)
    run_sweep(free, tmp_path / "free", jobs=1, plots=False)
    steps_free = sum(int(row["steps"]) for row in rows_of(tmp_path / "free" / "runs.csv"))
    assert sum(int(row["steps"]) for row in vector) > steps_free
