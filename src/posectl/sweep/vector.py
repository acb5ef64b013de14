"""The vectorized kinematic engine: every run of a chunk in the compiled executor.

A controller offers its step as an elementwise kernel (:mod:`posectl.kernels`) through
a :class:`KernelForm`; the compiled executor (:mod:`posectl.compiled`) runs each robot
from its start to its end (goal, diverged, time limit) with its own gains, calling the
controller's kernel, the end decision, the metric row and the kinematic plant's step,
each from its one source. This module hands it a chunk's runs, batch by batch
(:func:`posectl.evaluate.batch.compiled_columns`, as the bench does).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..compiled import executor_ready
from ..control.contract import KernelForm
from .plan import Chunk

__all__ = ["KernelForm", "vector_engine"]


# --- the engine of `posectl sweep --engine vector` ------------------------------------

LOOP_ARRAYS = (
    ("run", "time_limit"), ("run", "diverge_factor"), ("run", "stall_time"),
    ("kinematic", "dt"), ("robot", "wheel_radius"), ("robot", "half_track"),
    ("kinematic", "wheel_accel_limit"),
)  # fmt: skip
"""Settings the engine's loop takes per robot (beside the controller's)."""


def vector_engine(chunk: Chunk) -> dict[str, NDArray[np.generic]]:
    """Run a chunk's runs in the compiled loop; the metric columns.

    Each batch's metrics are :func:`posectl.evaluate.batch.compiled_columns`, the
    bench's (:func:`posectl.evaluate.metrics.measure_trace`) taken on arrays;
    tests/test_sweep_engine.py checks every column against single runs.
    """
    from ..evaluate.batch import compiled_columns
    from .columns import METRIC_COLUMNS, empty_columns, run_single
    from .groups import CONTROLLER_ARRAYS, batches

    columns = empty_columns(chunk.runs)
    for batch in batches(chunk, (*CONTROLLER_ARRAYS, *LOOP_ARRAYS)):
        if not executor_ready(batch.config):
            for i, offset in enumerate(batch.offsets):  # one by one, as posectl run
                run_single(columns, int(offset), batch.cases[i], batch.configs[i])
            continue
        values = compiled_columns(batch.cases, batch.configs)
        missing = [name for name, _ in METRIC_COLUMNS if name not in values]
        if missing:
            raise RuntimeError(f"the vectorized engine does not compute {missing}")
        for name, _ in METRIC_COLUMNS:
            columns[name][batch.offsets] = values[name]
    return columns
