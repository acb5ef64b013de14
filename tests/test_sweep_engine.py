"""The vectorized engine: every run's metrics equal those of a single ``posectl run``
of the same case and settings (the runs engine is that path), in either formulation,
projection and tolerance, stable gains or not; the lecture kernel equals the
controller's step."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from _sweep_compare import assert_same_runs
from _sweep_compare import rows as rows_of

from posectl import load_config
from posectl.bench import resolve_suite
from posectl.control.lecture import LectureController, lecture_step
from posectl.evaluate.metrics import MACHINE_DEPENDENT
from posectl.robot import P3DX
from posectl.sweep import plan_sweep, run_sweep


@pytest.mark.parametrize(
    "overrides",
    [
        {},  # the defaults: pinv, bearing, latched
        {"control": {"formulation": "ik", "tolerance": "square"}},
        {"control": {"projection": "heading", "phi_norm": 3.0}, "run": {"stall_time": 5.0}},
    ],
)
def test_every_run_equals_a_single_run(
    tmp_path: Path, overrides: dict[str, dict[str, object]]
) -> None:
    base = load_config(overrides={**overrides, "run": {"backend": "kinematic", "time_limit": 40.0,
                                                       **overrides.get("run", {})}})  # fmt: skip
    suite = resolve_suite("random:12:5")
    grid = ["k1=0.3:1.8:3", "k3=1:25:2"]  # stable, unstable, orbiting; k3 dt >= 1
    results = {}
    for engine in ("runs", "vector"):
        plan = plan_sweep(base, suite, grid=grid, engine=engine, jobs=1)
        run_sweep(plan, tmp_path / engine, jobs=1, plots=False)
        results[engine] = rows_of(tmp_path / engine / "runs.csv")
    single, vector = results["runs"], results["vector"]
    assert len(single) == 72
    assert_same_runs(single, vector)
    assert {row["reason"] for row in single} >= {"reached"}


def test_the_lecture_kernel_is_the_controllers_step() -> None:
    rng = np.random.default_rng(2)
    n = 400
    poses = np.column_stack([rng.uniform(-0.05, 0.05, (n, 2)), rng.uniform(-4, 4, n)])
    poses[: n // 2, :2] *= 100.0  # half of them far from the goal
    goals = np.column_stack([np.zeros((n, 2)), rng.uniform(-3, 3, n)])
    for formulation in ("pinv", "ik"):
        for projection in ("bearing", "heading"):
            controller = LectureController.from_settings(
                P3DX, k1=0.7, k2=0.4, k3=2.0, e_tol=0.02, yaw_tol=0.01, phi_norm=6.0,
                formulation=formulation, projection=projection, tolerance="latched",
                hysteresis=0.01,
            )  # fmt: skip
            controller.reset(goals)
            inside = np.zeros(n)
            for _ in range(2):  # the second step sees the latched state
                command = controller.step(poses, goals)
                out = lecture_step(*poses.T, *goals.T, inside, 0.7, 0.4, 2.0, 0.02, 0.01, 0.01,
                                   6.0, P3DX.wheel_radius, P3DX.half_track,
                                   float(formulation == "pinv"), float(projection == "heading"),
                                   1.0)  # fmt: skip
                phi_rn, phi_ln, mode, done, factor, inside = out[:6]
                assert np.array_equal(phi_rn, command.wheels[:, 0])
                assert np.array_equal(phi_ln, command.wheels[:, 1])
                assert np.array_equal(mode, command.mode) and np.array_equal(done, command.done)
                assert np.array_equal(factor, command.time_scale)
                poses[:, 2] += 0.01


def test_runs_the_loop_cannot_take_go_one_by_one(tmp_path: Path) -> None:
    base = load_config(overrides={"run": {"backend": "kinematic", "time_limit": 20.0},
                                  "kinematic": {"noise_xy": 0.002}})  # fmt: skip
    suite = resolve_suite("random:3:1")
    rows = {}
    for engine in ("runs", "vector"):
        plan = plan_sweep(base, suite, grid=["k1=0.3:0.6:2"], engine=engine, jobs=1)
        run_sweep(plan, tmp_path / engine, jobs=1, plots=False)
        rows[engine] = rows_of(tmp_path / engine / "runs.csv")
    for a, b in zip(rows["runs"], rows["vector"], strict=True):
        assert {k: v for k, v in a.items() if k not in MACHINE_DEPENDENT} == {
            k: v for k, v in b.items() if k not in MACHINE_DEPENDENT
        }


def test_other_laws_sweep_their_own_gains_as_single_runs(tmp_path: Path) -> None:
    base = load_config(overrides={"run": {"backend": "kinematic", "time_limit": 30.0},
                                  "control": {"law": "polar"}})  # fmt: skip
    suite = resolve_suite("random:3:2")
    rows = {}
    for engine in ("runs", "vector"):
        plan = plan_sweep(base, suite, grid=["k_rho=0.5:3:2"], engine=engine, jobs=1)
        assert plan.axes[0].section == "control.polar"
        run_sweep(plan, tmp_path / engine, jobs=1, plots=False)
        rows[engine] = rows_of(tmp_path / engine / "runs.csv")
    assert len(rows["runs"]) == 6
    assert_same_runs(rows["runs"], rows["vector"])  # polar runs in the engine
