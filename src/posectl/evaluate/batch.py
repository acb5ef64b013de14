"""Many cases at once in the compiled executor (:mod:`posectl.compiled`), measured as one
run of each is (:func:`posectl.evaluate.metrics.measure_trace`).

The executor runs the kinematic plant without recording a trace: it folds the metric row
(:mod:`posectl.record.metric_row`) as it steps, so what is measured on a trace is
measured here on the same rows. The end metrics (reason, times, errors against the goal,
the time ratios) follow from the executor's outputs by the same functions
(:func:`posectl.geometry.end_errors`, :mod:`.bounds`, :func:`.metrics.path_ratio`).
The sweep's vectorized engine takes the columns (:func:`compiled_columns`), the bench
one :class:`~.metrics.CaseResult` per case (:func:`compiled_results`); tests check both
against single runs.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import fields
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..cases import Case, case_poses
from ..compiled import OUTPUTS, REASONS, end_details, executor_ready, loop_settings, run_robots
from ..config import Config
from ..geometry import Pose, end_errors
from .bounds import rtr_time, tlb_time, wheel_bound_time
from .metrics import CaseMetrics, CaseResult, path_ratio

__all__ = ["compiled_columns", "compiled_results", "compiled_runs_ready"]


def compiled_runs_ready(config: Config) -> bool:
    """True when the cases of ``config`` (a setting's or a point's) can run in the compiled
    executor (:func:`posectl.compiled.executor_ready`; never paced to the wall clock)."""
    return executor_ready(config) and not config.run.realtime


def _bounds(
    cases: Sequence[Case], configs: Sequence[Config]
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Each run's physical references (s): T_LB, the wheel bound and
    rotate-translate-rotate (:mod:`.bounds`), once per distinct case, robot and wheel
    limit."""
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
    NaN (the ratios of :func:`.metrics.measure_trace`)."""
    fine = (reference > 0.0) & np.isfinite(time_s)
    return np.where(fine, time_s / np.where(fine, reference, 1.0), np.nan)


def compiled_columns(
    cases: Sequence[Case], configs: Sequence[Config], *, details: bool = False
) -> dict[str, Any]:
    """Run ``cases[i]`` under ``configs[i]`` in the compiled executor; every field of
    :class:`~.metrics.CaseMetrics` as a column of N values (``detail``: the end
    sentences, a list, with ``details``; else left out).

    The configurations must differ only in what the executor takes per robot (the
    controller's gains and tolerances, :data:`posectl.compiled.SETTINGS`): the sweep's
    batches (:mod:`posectl.sweep.groups`), or one setting's cases. Each must be
    :func:`compiled_runs_ready`. ``compute_time_us`` is the executor's mean time per
    step, ``wall_time_s`` its time shared out by steps.
    """
    from ..jobs import kernel_params

    form, params, constants = kernel_params(configs)
    n = len(cases)
    settings = loop_settings(configs)
    starts, goals = case_poses(cases)
    began = time.perf_counter()
    table = run_robots(form, starts, goals, params, settings, constants)
    elapsed = time.perf_counter() - began
    out = {name: table[:, k] for k, name in enumerate(OUTPUTS)}
    steps = out["steps"]
    total = max(1.0, float(steps.sum()))
    reasons = np.array(REASONS, dtype=object)[out["reason"].astype(np.int64)]
    reached = reasons == "reached"
    end_time = out["end_time_s"]
    to_goal = np.where(reached, end_time, np.nan)
    tlb, bound, rtr = _bounds(cases, configs)
    final = np.column_stack([out["x"], out["y"], out["yaw"]])
    position_error, heading_error = end_errors(final, goals)
    columns: dict[str, Any] = {
        "reached": reached, "reason": reasons, "steps": steps.astype(np.int64),
        "end_time_s": end_time, "time_to_goal_s": to_goal,
        "time_over_tlb": _ratio(to_goal, tlb), "time_over_bound": _ratio(to_goal, bound),
        "time_over_rtr": _ratio(to_goal, rtr),
        "position_error_m": position_error, "heading_error_deg": np.degrees(heading_error),
        "path_length_m": out["path_length_m"],
        "path_ratio": path_ratio(out["path_length_m"], starts[:, :2], goals[:, :2]),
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
    if details:
        columns["detail"] = end_details(table, starts, goals, configs)
    return columns


_KINDS = {f.name: {"bool": bool, "int": int, "str": str}.get(str(f.type), float)
          for f in fields(CaseMetrics)}  # fmt: skip
"""Each field's Python type (the files write Python values, not NumPy scalars)."""


def compiled_results(label: str, cases: Sequence[Case], config: Config) -> list[CaseResult]:
    """The cases run under the setting ``config`` (``label``) in the compiled executor,
    one :class:`~.metrics.CaseResult` each, as :func:`posectl.evaluate.runs.run_case`
    makes it but without a path (shape (0, 2): the executor records none). The executor
    must run ``config`` (:func:`posectl.compiled.executor_ready`); it never paces to the
    wall clock, as the bench never does."""
    columns = compiled_columns(cases, [config] * len(cases), details=True)
    starts, goals = case_poses(cases)
    results = []
    for i, case in enumerate(cases):
        values = {name: kind(columns[name][i]) for name, kind in _KINDS.items()}
        start, goal = Pose(*map(float, starts[i])), Pose(*map(float, goals[i]))
        metrics = CaseMetrics(**values)
        results.append(CaseResult(label, case, metrics, np.empty((0, 2)), start, goal))
    return results
