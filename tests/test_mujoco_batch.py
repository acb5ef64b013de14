"""MuJoCo in batches: robots stepped together by mujoco.rollout, closed by the one loop,
end as they end alone (final pose to 1e-6 m on the reference cases)."""

from __future__ import annotations

import math

import numpy as np

from posectl import load_config
from posectl.backends.mujoco import from_config
from posectl.backends.mujoco.batch import MujocoBatchBackend
from posectl.bench import resolve_suite
from posectl.bench.execute import case_config
from posectl.jobs import make_controller, make_progress, run
from posectl.loop import drive_batch


def test_a_batch_ends_every_reference_case_as_a_single_run_does() -> None:
    base = load_config(overrides={"run": {"backend": "mujoco", "time_limit": 40.0}})
    cases = resolve_suite("reference").cases
    singles = [run(case_config(base, case)) for case in cases]
    starts = np.array([[c.start[0], c.start[1], math.radians(c.start[2])] for c in cases])
    goals = np.array([[c.goal[0], c.goal[1], math.radians(c.goal[2])] for c in cases])
    backend = MujocoBatchBackend(len(cases), from_config(base), threads=2)
    try:
        batch = drive_batch(backend, make_controller(base, backend.robot), goals, starts=starts,
                            time_limit=base.run.time_limit, progress=make_progress(base),
                            record=False)  # fmt: skip
    finally:
        backend.close()
    for i, single in enumerate(singles):
        assert batch.reason[i] == single.reason, cases[i].name
        assert batch.steps[i] == single.steps, cases[i].name
        final = single.final.as_row().reshape(3)
        assert np.hypot(*(batch.final[i, :2] - final[:2])) < 1e-6, cases[i].name
        assert abs(batch.final[i, 2] - final[2]) < 1e-6, cases[i].name
    assert batch.reached.sum() >= len(cases) - 2
