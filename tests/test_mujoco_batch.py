"""MuJoCo in batches: robots stepped together by mujoco.batch, closed by the one loop,
end as they end alone: on the reference cases the same reasons and steps, the same
final poses (1e-6 m asked; equal bit for bit), the same traces."""

from __future__ import annotations

import numpy as np
import pytest

from posectl import load_config
from posectl.backends.mujoco import from_config
from posectl.backends.mujoco.batch import MujocoBatchBackend
from posectl.bench import resolve_suite
from posectl.bench.execute import case_config
from posectl.errors import BackendError
from posectl.jobs import make_controller, make_progress, run
from posectl.loop import drive_batch


@pytest.mark.parametrize("threads", [1, 2])
def test_a_batch_ends_every_reference_case_as_a_single_run_does(threads: int) -> None:
    base = load_config(overrides={"run": {"backend": "mujoco", "time_limit": 40.0}})
    configs = [case_config(base, case) for case in resolve_suite("reference").cases]
    singles = [run(config) for config in configs]
    # The poses a single run drives between (the configuration's, headings wrapped).
    starts = np.vstack([config.start.as_row() for config in configs])
    goals = np.vstack([config.goal.as_row() for config in configs])
    backend = MujocoBatchBackend(len(configs), from_config(base), threads=threads)
    try:
        batch = drive_batch(backend, make_controller(base, backend.robot), goals, starts=starts,
                            time_limit=base.run.time_limit, progress=make_progress(base),
                            record=True)  # fmt: skip
    finally:
        backend.close()
    for i, single in enumerate(singles):
        name = configs[i].run.start, configs[i].run.goal
        assert batch.reason[i] == single.reason, name
        assert batch.steps[i] == single.steps, name
        final = single.final.as_row().reshape(3)
        assert np.hypot(*(batch.final[i, :2] - final[:2])) < 1e-6, name
        assert abs(batch.final[i, 2] - final[2]) < 1e-6, name
        assert np.array_equal(batch.final[i], final), name  # and in fact bit for bit
        trace = batch.run(i).trace
        assert len(trace) == len(single.trace) == single.steps + 1, name
        for column in trace.columns:  # the single run's own columns; it has more extras
            assert np.array_equal(trace[column], single.trace[column]), (name, column)
    assert batch.reached.sum() >= len(configs) - 2


def test_retired_robots_stand_still_while_the_others_go_on() -> None:
    base = load_config(overrides={"run": {"backend": "mujoco"}})
    backend = MujocoBatchBackend(3, from_config(base), threads=2)
    try:
        backend.reset(np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]]))
        backend.command(np.full((3, 2), 5.0))
        backend.step()
        moved = backend.localize().copy()
        backend.retire(np.array([False, True, False]))
        backend.step()
        after = backend.localize()
        assert np.array_equal(after[1], moved[1])  # not simulated any more
        assert np.all(after[[0, 2], 0] > moved[[0, 2], 0])  # still driving
        assert backend.time == pytest.approx(2 * backend.dt)
        backend.retire(np.ones(3, dtype=bool))
        backend.step()  # nobody left: nothing to simulate
        assert np.array_equal(backend.localize(), after)
    finally:
        backend.close()
    backend.stop()  # after the close: nothing to command, no error
    with pytest.raises(BackendError, match="closed"):
        backend.step()


def test_the_sweeps_batches_give_every_run_a_single_runs_metrics() -> None:
    from posectl.bench.metrics import MACHINE_DEPENDENT
    from posectl.sweep import plan_sweep
    from posectl.sweep.chunks import run_chunk

    base = load_config(overrides={"run": {"backend": "mujoco", "time_limit": 20.0}})
    columns = {}
    for engine in ("runs", "mujoco-batch"):
        plan = plan_sweep(base, resolve_suite("random:4:5"), grid=["k1=0.3:1.2:2", "k3=1:3:2"],
                          engine=engine, chunk_runs=16)  # fmt: skip
        (chunk,) = plan.chunks()
        columns[engine] = run_chunk(chunk).columns
    single, batch = columns["runs"], columns["mujoco-batch"]
    for name in single:
        if name not in MACHINE_DEPENDENT and name != "wall_time_s":
            floats = single[name].dtype.kind == "f"
            assert np.array_equal(single[name], batch[name], equal_nan=floats), name
