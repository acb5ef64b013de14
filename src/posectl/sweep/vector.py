"""The vectorized kinematic engine: every run of a chunk in the compiled executor.

A controller offers its step as an elementwise kernel (:mod:`posectl.kernels`) through
a :class:`KernelForm`; the compiled executor (:mod:`posectl.compiled`) runs each robot
from its start to its end (goal, diverged, time limit) with its own gains, calling the
controller's kernel, the end decision, the metric row and the kinematic plant's step,
each from its one source. This module builds the executor's per-robot columns from the
runs' configurations, for ``posectl sweep`` (:func:`vector_engine`) and
:func:`posectl.run_batch` (:func:`posectl.jobs.run_batch`).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ..cases import case_poses
from ..compiled import OUTPUTS, REASONS, executor_ready, loop_settings, run_robots
from ..config import Config
from ..control.contract import KernelForm
from .plan import Chunk

if TYPE_CHECKING:
    pass

__all__ = ["KernelForm", "vector_engine"]


def columns_of(names: Sequence[str], table: NDArray[np.float64]) -> dict[str, NDArray[np.float64]]:
    """``{name: column}`` of a ``run_robots`` result."""
    return {name: table[:, k] for k, name in enumerate(names)}


# --- the engine of `posectl sweep --engine vector` ------------------------------------

LOOP_ARRAYS = (
    ("run", "time_limit"), ("run", "diverge_factor"), ("run", "stall_time"),
    ("kinematic", "dt"), ("robot", "wheel_radius"), ("robot", "half_track"),
    ("kinematic", "wheel_accel_limit"),
)  # fmt: skip
"""Settings the engine's loop takes per robot (beside the controller's)."""


def _bounds(
    cases: Sequence[Any], configs: Sequence[Config]
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Each run's physical references (s): T_LB, the wheel bound and
    rotate-translate-rotate (:mod:`posectl.bench.bounds`), once per distinct case, robot
    and wheel limit."""
    from ..bench.bounds import rtr_time, tlb_time, wheel_bound_time

    known: dict[tuple[Any, ...], tuple[float, float, float]] = {}
    tlb, bound, rtr = np.empty(len(cases)), np.empty(len(cases)), np.empty(len(cases))
    for i, (case, config) in enumerate(zip(cases, configs, strict=True)):
        limit = min(config.control.phi_norm, config.robot.max_wheel_speed)
        key = (case.start, case.goal, config.robot, limit)
        if key not in known:
            robot = config.robot.description()
            start, goal = case.start_pose, case.goal_pose
            known[key] = (tlb_time(start, goal, robot, limit),
                          wheel_bound_time(start, goal, robot, limit),
                          rtr_time(start, goal, robot, limit))  # fmt: skip
        tlb[i], bound[i], rtr[i] = known[key]
    return tlb, bound, rtr


def _ratio(time_s: NDArray[np.float64], reference: NDArray[np.float64]) -> NDArray[np.float64]:
    """``time_s / reference`` where the reference is positive and the time finite, else
    NaN (the bench's ratios)."""
    fine = (reference > 0.0) & np.isfinite(time_s)
    return np.where(fine, time_s / np.where(fine, reference, 1.0), np.nan)


def vector_engine(chunk: Chunk) -> dict[str, NDArray[np.generic]]:
    """Run a chunk's runs in the compiled loop; the metric columns.

    The end metrics (reason, times, errors against the goal, the time ratios) are the
    bench's (:func:`posectl.bench.metrics.measure_trace`) taken on arrays: the same
    functions (:func:`posectl.geometry.end_errors`, :mod:`posectl.bench.bounds`) and
    formulas; tests/test_sweep_engine.py checks every column against single runs.
    """
    from ..geometry import end_errors
    from ..jobs import kernel_params
    from .columns import METRIC_COLUMNS, empty_columns, run_single
    from .groups import CONTROLLER_ARRAYS, batches

    columns = empty_columns(chunk.runs)
    for batch in batches(chunk, (*CONTROLLER_ARRAYS, *LOOP_ARRAYS)):
        config = batch.config
        if not executor_ready(config):
            for i, offset in enumerate(batch.offsets):  # one by one, as posectl run
                run_single(columns, int(offset), batch.cases[i], batch.configs[i])
            continue
        form, params, constants = kernel_params(batch.configs)
        n = len(batch.cases)
        settings = loop_settings(batch.configs)
        starts, goals = case_poses(batch.cases)
        began = time.perf_counter()
        out = columns_of(OUTPUTS, run_robots(form, starts, goals, params, settings, constants))
        elapsed = time.perf_counter() - began
        steps = out["steps"]
        total = max(1.0, float(steps.sum()))
        reasons = np.array(REASONS, dtype=object)[out["reason"].astype(np.int64)]
        reached = reasons == "reached"
        end_time = out["end_time_s"]
        to_goal = np.where(reached, end_time, np.nan)
        tlb, bound, rtr = _bounds(batch.cases, batch.configs)
        final = np.column_stack([out["x"], out["y"], out["yaw"]])
        position_error, heading_error = end_errors(final, goals)
        values: dict[str, NDArray[np.generic]] = {
            "reached": reached, "reason": reasons, "steps": steps.astype(np.int64),
            "end_time_s": end_time, "time_to_goal_s": to_goal,
            "time_over_tlb": _ratio(to_goal, tlb), "time_over_bound": _ratio(to_goal, bound),
            "time_over_rtr": _ratio(to_goal, rtr),
            "position_error_m": position_error, "heading_error_deg": np.degrees(heading_error),
            "path_length_m": out["path_length_m"],
            "total_rotation_deg": np.degrees(out["total_rotation_rad"]),
            "max_wheel_speed_rad_s": out["max_wheel_speed_rad_s"],
            "direction_reversals": out["direction_reversals"].astype(np.int64),
            "regime_switches": out["regime_switches"].astype(np.int64),
            "control_effort_rad2_s": out["control_effort_rad2_s"],
            "rms_jerk_v_m_s3": out["rms_jerk_v_m_s3"],
            "rms_jerk_omega_rad_s3": out["rms_jerk_omega_rad_s3"],
            "compute_time_us": np.full(n, 1e6 * elapsed / total),
            "tlb_time_s": tlb, "bound_time_s": bound, "rtr_time_s": rtr,
            "wall_time_s": elapsed * steps / total,
        }  # fmt: skip
        missing = [name for name, _ in METRIC_COLUMNS if name not in values]
        if missing:
            raise RuntimeError(f"the vectorized engine does not compute {missing}")
        for name, _ in METRIC_COLUMNS:
            columns[name][batch.offsets] = values[name]
    return columns
