"""N robots at once: ``run_batch`` gives each robot the run it gets alone (a single run is
N = 1 of the same code), each robot ends on its own, and bad batches are refused."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from posectl import load_config, run_batch
from posectl.backends.kinematic import KinematicBackend
from posectl.errors import ConfigError
from posectl.geometry import Pose
from posectl.jobs import make_controller, make_progress
from posectl.loop import drive

N = 1000


def _pairs(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    starts = np.column_stack(
        [rng.uniform(-3, 3, n), rng.uniform(-3, 3, n), rng.uniform(-3.1, 3.1, n)]
    )
    goals = np.column_stack(
        [rng.uniform(-3, 3, n), rng.uniform(-3, 3, n), rng.uniform(-3.1, 3.1, n)]
    )
    return starts, goals


@pytest.mark.parametrize("formulation", ["pinv", "ik"])
@pytest.mark.parametrize("tolerance", ["latched", "square"])
def test_a_batch_of_1000_is_1000_single_runs(formulation: str, tolerance: str) -> None:
    # Gains past 1 make some robots spiral, orbit or run away: every end reason shows up.
    config = load_config(overrides={
        "run": {"backend": "kinematic", "time_limit": 15.0},
        "control": {"formulation": formulation, "tolerance": tolerance, "k1": 2.2, "k2": 0.5},
    })  # fmt: skip
    starts, goals = _pairs(N, seed=2026)
    batch = run_batch(config, starts, goals)
    assert set(batch.reason) == {"reached", "timeout", "diverged"}
    backend = KinematicBackend(config.robot.description(), dt=config.kinematic.dt)
    controller = make_controller(config, backend.robot)
    for index in range(N):
        alone = drive(
            backend,
            controller,
            Pose.from_row(goals[index]),
            start=Pose.from_row(starts[index]),
            time_limit=config.run.time_limit,
            progress=make_progress(config),
        )
        assert batch.reason[index] == alone.reason, index
        assert batch.steps[index] == alone.steps, index
        assert batch.time_s[index] == alone.time_s, index
        final = np.array([alone.final.x, alone.final.y, alone.final.yaw])
        np.testing.assert_allclose(batch.final[index], final, rtol=0.0, atol=1e-9)


def test_each_robot_ends_on_its_own_and_keeps_its_trace() -> None:
    config = load_config(overrides={"run": {"backend": "kinematic", "time_limit": 12.0}})
    starts = np.zeros((3, 3))
    goals = np.array([[0.2, 0.0, 0.0], [1.0, 1.0, 1.5], [40.0, 0.0, 0.0]])
    batch = run_batch(config, starts, goals, traces=True)
    assert list(batch.reason) == ["reached", "reached", "timeout"]
    assert batch.time_s[0] < batch.time_s[1] < batch.time_s[2] == pytest.approx(12.0)
    assert batch.reached.tolist() == [True, True, False]
    assert np.all(batch.position_error_m[:2] <= np.sqrt(2) * config.control.e_tol)
    for index in range(3):
        trace = batch.run(index).trace
        assert len(trace) == batch.steps[index] + 1  # the last row is the end
        assert trace.modes()[-1] == ("reached" if index < 2 else "stop")
        assert trace["phi_r_n"][-1] == 0.0
        assert trace["x"][-1] == pytest.approx(batch.final[index, 0])


def test_bad_batches_are_refused_in_one_line() -> None:
    config = load_config(overrides={"run": {"backend": "kinematic"}})
    with pytest.raises(ConfigError, match=r"2 starts but 3 goals"):
        run_batch(config, np.zeros((2, 3)), np.zeros((3, 3)))
    with pytest.raises(ConfigError, match=r"shape \(4, 2\); expected \(N, 3\)"):
        run_batch(config, np.zeros((4, 2)), np.zeros((4, 2)))
    with pytest.raises(ConfigError, match="finite"):
        run_batch(config, np.full((1, 3), np.nan), np.zeros((1, 3)))


@pytest.mark.parametrize(
    ("goals", "message"),
    [
        (
            np.array([[0.0, 0.0, 0.0], [1e300, 0.0, 0.0]]),
            r"goals\[1\]: x = 1e\+300 is out of range",
        ),
        (np.array([[0.0, 0.0, 1e5]]), r"goals\[0\]: yaw = 100000 is out of range"),
        (np.array([[1 + 1j, 0.0, 0.0]]), "goals: values of type complex; expected real"),
        (np.array([["1", "2", "3"]]), "goals: values of type <U1 \\(not numbers\\)"),
        ([[1.0, None, 0.0]], "goals: values of type object"),
    ],
)
def test_a_batch_checks_its_arrays_as_a_run_checks_its_poses(goals: object, message: str) -> None:
    config = load_config(overrides={"run": {"backend": "kinematic"}})
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no numpy warning either (overflow, complex)
        with pytest.raises(ConfigError, match=message) as refused:
            run_batch(config, np.zeros((len(np.asarray(goals, dtype=object)), 3)), goals)
    assert "\n" not in str(refused.value)


def test_a_mujoco_batch_runs_its_robots_together_as_single_runs_go() -> None:
    from posectl import run
    from posectl.backends.mujoco import from_config

    config = load_config(overrides={"run": {"backend": "mujoco", "time_limit": 15.0}})
    pairs = [((0.0, 0.0, 0.0), (1.0, 0.5, 30.0)), ((0.5, -0.5, 60.0), (-0.5, 0.5, -120.0))]
    starts = np.vstack([Pose.from_deg(*start).as_row() for start, _ in pairs])
    goals = np.vstack([Pose.from_deg(*goal).as_row() for _, goal in pairs])
    batch = run_batch(config, starts, goals)
    assert batch.reached.all()
    for i, (start, goal) in enumerate(pairs):
        alone = config.updated({"run": {"start": list(start), "goal": list(goal)}})
        single = run(alone)
        assert batch.reason[i] == single.reason and batch.steps[i] == single.steps
        assert np.abs(batch.final[i] - single.final.as_row()[0]).max() < 1e-9
    plant = from_config(config)  # the backend of a single run drives the batch too
    try:
        given = run_batch(config, starts, goals, backend=plant)
    finally:
        plant.close()
    assert np.array_equal(given.steps, batch.steps) and np.array_equal(given.final, batch.final)


@pytest.mark.parametrize("law", ["lecture", "polar", "rtr"])
def test_run_batch_is_one_composition_on_both_executors(
    law: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The compiled executor (numba) and drive_batch (NumPy) give one result: the same
    reasons, sentences, steps and times, poses to 1e-9, under an acceleration limit."""
    config = load_config(overrides={
        "run": {"backend": "kinematic", "time_limit": 12.0},
        "control": {"law": law, "k1": 2.2, "k2": 0.5},
        "kinematic": {"wheel_accel_limit": 8.0},
    })  # fmt: skip
    starts, goals = _pairs(120, seed=7)
    compiled = run_batch(config, starts, goals)
    monkeypatch.setattr("posectl.compiled.numba_ready", lambda: False)
    numpy = run_batch(config, starts, goals)
    assert compiled.n == numpy.n == 120
    assert list(compiled.reason) == list(numpy.reason)
    assert compiled.detail == numpy.detail
    assert np.array_equal(compiled.steps, numpy.steps)
    assert np.array_equal(compiled.time_s, numpy.time_s)
    np.testing.assert_allclose(compiled.final, numpy.final, rtol=0.0, atol=1e-9)
    assert (compiled.backend, compiled.backend_info) == (numpy.backend, numpy.backend_info)
    assert compiled.robot == numpy.robot
