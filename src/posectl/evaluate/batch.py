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

__all__ = ["compiled_columns", "compiled_results", "compiled_runs_ready", "distinct"]


def compiled_runs_ready(config: Config) -> bool:
    """True when the cases of ``config`` (a setting's or a point's) can run in the compiled
    executor (:func:`posectl.compiled.executor_ready`; never paced to the wall clock)."""
    return executor_ready(config) and not config.run.realtime


def distinct(items: Sequence[Any]) -> tuple[list[Any], NDArray[np.intp]]:
    """The distinct objects of ``items`` (by identity, in order of first appearance) and
    each item's index among them: a sweep's batch repeats its points' configurations
    and its cases, so what follows from one is computed once."""
    ids = np.fromiter(map(id, items), dtype=np.uintp, count=len(items))
    _, first, inverse = np.unique(ids, return_index=True, return_inverse=True)
    order = np.argsort(first)
    rank = np.empty(len(first), dtype=np.intp)
    rank[order] = np.arange(len(first))
    return [items[i] for i in first[order].tolist()], rank[inverse.reshape(-1)]


def _bounds(
    cases: Sequence[Case], configs: Sequence[Config], case_of: NDArray[np.intp],
    config_of: NDArray[np.intp],
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:  # fmt: skip
    """Each run's physical references (s), run ``i`` of ``cases[case_of[i]]`` under
    ``configs[config_of[i]]``: T_LB, the wheel bound and rotate-translate-rotate
    (:mod:`.bounds`), once per distinct case, robot and wheel limit."""
    robots: dict[tuple[Any, float], int] = {}  # the configurations' (robot, wheel limit)
    robot_of = np.array([
        robots.setdefault(
            (c.robot, min(c.control.phi_norm, c.robot.max_wheel_speed)), len(robots)
        )
        for c in configs
    ], dtype=np.intp)[config_of]  # fmt: skip
    each = list(robots)
    pairs, which = np.unique(case_of * len(each) + robot_of, return_inverse=True)
    table = np.empty((len(pairs), 3))
    for row, pair in enumerate(pairs.tolist()):
        (robot_settings, limit), case = each[pair % len(each)], cases[pair // len(each)]
        robot = robot_settings.description()
        start, goal = case.start_pose, case.goal_pose
        table[row] = (tlb_time(start, goal, robot, limit),
                      wheel_bound_time(start, goal, robot, limit),
                      rtr_time(start, goal, robot, limit))  # fmt: skip
    per_run = table[which.reshape(-1)]
    return per_run[:, 0], per_run[:, 1], per_run[:, 2]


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

    each, config_of = distinct(configs)
    kinds, case_of = distinct(cases)
    form, params, constants = kernel_params(each)
    params = params[config_of]
    n = len(cases)
    settings = loop_settings(each)[config_of]
    starts, goals = (poses[case_of] for poses in case_poses(kinds))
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
    tlb, bound, rtr = _bounds(kinds, each, case_of, config_of)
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
