"""Per-case metrics of a run, computed from its trace (docs/bench.md defines each).

Each metric of the motion and the commands is defined once, row by row, by
:func:`posectl.record.metric_row.metrics_row` (the compiled executor's too); the
functions here fold it over a trace. Motion metrics use the ground-truth pose (the
trace's ``x_true``/``y_true``/``yaw_true`` columns where a backend records them, else
``x``/``y``/``yaw``).
Command metrics use what was sent to the motors: the normalized wheel speeds
``phi_r_n``/``phi_l_n``, and the body velocity they give,
``v = R (phi_r_n + phi_l_n) / 2`` and ``omega = R (phi_r_n - phi_l_n) / (2 L)``.
Row ``k`` of a trace holds the command sent at ``t_k`` and kept until ``t_{k+1}``;
the last row is the stop (all zero).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..cases import Case
from ..compiled import trace_metrics
from ..control.guard import ControllerError
from ..geometry import Pose, end_errors
from ..loop import RunResult
from ..record.metric_row import REVERSAL_SPEED_M_S, mode_codes
from ..record.trace import Trace
from ..robot import DiffDriveRobot
from .bounds import rtr_time, tlb_time, wheel_bound_time

__all__ = [
    "MACHINE_DEPENDENT",
    "METRICS",
    "REVERSAL_SPEED_M_S",
    "CaseMetrics",
    "Metric",
    "control_effort",
    "direction_reversals",
    "measure",
    "measure_trace",
    "path_ratio",
    "regime_switches",
    "rms_jerk",
    "row_metrics",
    "total_rotation",
]

PATH_RATIO_MIN_M = 1e-3
"""Start and goal closer than this (1 mm) have no path ratio (NaN): a pure rotation's
path over its straight line means nothing."""

Array = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class Metric:
    """How one aggregated metric is named, shown and aggregated.

    Attributes
    ----------
    name : str
        Field of :class:`CaseMetrics` and column of the CSV files (SI unit in the name).
    title : str
        Short heading for the tables.
    unit : str
        Unit as shown in the tables (after ``scale``).
    scale : float
        Factor from the stored value to the shown one (m to mm: 1000).
    digits : int
        Decimals shown.
    """

    name: str
    title: str
    unit: str
    scale: float = 1.0
    digits: int = 2

    def show(self, value: float) -> str:
        """``value`` (stored unit) as the tables print it; ``-`` when not defined."""
        if not math.isfinite(value):
            return "-"
        return f"{value * self.scale:.{self.digits}f}"


METRICS: tuple[Metric, ...] = (
    Metric("time_to_goal_s", "time to goal", "s"),
    Metric("time_over_tlb", "time / T_LB", "", digits=2),
    Metric("time_over_bound", "time / wheel bound", "", digits=2),
    Metric("time_over_rtr", "time / rotate-translate-rotate", "", digits=2),
    Metric("position_error_m", "position error", "mm", scale=1000.0, digits=1),
    Metric("heading_error_deg", "heading error", "°", digits=2),
    Metric("path_length_m", "path length", "m", digits=3),
    Metric("path_ratio", "path / straight line", "", digits=2),
    Metric("total_rotation_deg", "total rotation", "°", digits=1),
    Metric("max_wheel_speed_rad_s", "max wheel speed", "rad/s"),
    Metric("direction_reversals", "direction reversals", "", digits=1),
    Metric("regime_switches", "regime switches", "", digits=1),
    Metric("control_effort_rad2_s", "control effort", "rad²/s", digits=1),
    Metric("rms_jerk_v_m_s3", "RMS jerk of v", "m/s³", digits=2),
    Metric("rms_jerk_omega_rad_s3", "RMS jerk of ω", "rad/s³", digits=1),
    Metric("compute_time_us", "compute time per step", "µs", digits=1),
)
"""The metrics aggregated per setting (median and 90th percentile), in report order."""


@dataclass(frozen=True)
class CaseMetrics:
    """What one run of one case did (docs/bench.md defines each field).

    Attributes
    ----------
    reached : bool
        The run ended with reason ``reached``.
    reason, detail : str
        The run's end reason and its sentence.
    steps : int
        Control steps executed.
    end_time_s : float
        Simulated time at the end, s.
    time_to_goal_s : float
        ``end_time_s`` when reached, else NaN.
    time_over_tlb, time_over_bound, time_over_rtr : float
        ``time_to_goal_s`` over ``tlb_time_s``, ``bound_time_s`` and ``rtr_time_s``
        (NaN when not reached or the reference is 0).
    position_error_m : float
        Euclidean distance from the final ground-truth position to the goal, m.
    heading_error_deg : float
        Absolute wrapped final heading error, degrees.
    path_length_m : float
        Length of the ground-truth path, m.
    path_ratio : float
        ``path_length_m`` over the straight-line distance from start to goal
        (:func:`path_ratio`; NaN when they are less than 1 mm apart): about 1 for
        a straight drive (a little less: it stops inside the tolerance), more for a
        curve; the spiral of unstable gains shows here.
    total_rotation_deg : float
        Sum of the absolute heading changes, degrees.
    max_wheel_speed_rad_s : float
        Largest normalized wheel speed sent, rad/s.
    direction_reversals : int
        Sign changes of the forward speed sent.
    regime_switches : int
        Changes between the translate and the rotate regime.
    control_effort_rad2_s : float
        Integral of ``phi_r_n**2 + phi_l_n**2`` over time, rad^2/s.
    rms_jerk_v_m_s3, rms_jerk_omega_rad_s3 : float
        RMS of the second time derivative of the sent v (m/s^3) and omega (rad/s^3).
    compute_time_us : float
        Mean wall-clock time per control step spent between reading the simulator
        and commanding it, microseconds (machine-dependent).
    tlb_time_s, bound_time_s, rtr_time_s : float
        The case's physical reference (:mod:`posectl.evaluate.bounds`), s.
    wall_time_s : float
        Wall-clock duration of the run, s (machine-dependent).
    """

    reached: bool
    reason: str
    detail: str
    steps: int
    end_time_s: float
    time_to_goal_s: float
    time_over_tlb: float
    time_over_bound: float
    time_over_rtr: float
    position_error_m: float
    heading_error_deg: float
    path_length_m: float
    path_ratio: float
    total_rotation_deg: float
    max_wheel_speed_rad_s: float
    direction_reversals: int
    regime_switches: int
    control_effort_rad2_s: float
    rms_jerk_v_m_s3: float
    rms_jerk_omega_rad_s3: float
    compute_time_us: float
    tlb_time_s: float
    bound_time_s: float
    rtr_time_s: float
    wall_time_s: float

    def as_dict(self) -> dict[str, float | int | str | bool]:
        """The fields by name (NaN where a metric is not defined)."""
        return asdict(self)

    @classmethod
    def columns(cls) -> tuple[str, ...]:
        """The field names, in order."""
        return tuple(f.name for f in fields(cls))


MACHINE_DEPENDENT = ("compute_time_us", "wall_time_s")
"""Fields measured on the wall clock: they differ from run to run, the rest do not."""


def row_metrics(trace: Trace, robot: DiffDriveRobot | None = None) -> dict[str, float]:
    """The metrics of :func:`~posectl.record.metric_row.metrics_row` over ``trace``'s
    rows (``robot``'s R and L for the sent velocity; those that need none may omit it),
    by :data:`~posectl.record.metric_row.METRIC_NAMES`."""
    radius, half_track = (1.0, 1.0) if robot is None else (robot.wheel_radius, robot.half_track)
    if not len(trace):
        empty = np.zeros(0)
        return trace_metrics(empty, empty, empty, empty, empty, empty, empty, radius, half_track)
    x, y, yaw = trace.true_pose()
    codes = np.asarray(mode_codes(trace.mode_names), dtype=float)[trace["mode"].astype(np.int64)]
    return trace_metrics(trace["t"], x, y, yaw, trace["phi_r_n"], trace["phi_l_n"], codes,
                         radius, half_track)  # fmt: skip


def total_rotation(trace: Trace) -> float:
    """Sum of the absolute ground-truth heading changes between rows, radians.

    Each change is wrapped to (-pi, pi] (the robot turns far less than half a turn
    per control step), so crossing the +-180 degree seam costs nothing extra.
    """
    return row_metrics(trace)["total_rotation_rad"]


def path_ratio(
    path_length_m: ArrayLike, start_xy: ArrayLike, goal_xy: ArrayLike
) -> NDArray[np.float64]:
    """Path length over the straight-line distance from start to goal, per run.

    Parameters
    ----------
    path_length_m : array (N,) or float
        Length of each run's path, m.
    start_xy, goal_xy : array (N, 2+) or (2+,)
        Start and goal positions (x, y first; a heading column is ignored), m.

    Returns
    -------
    ndarray (N,) or ()
        The ratio; NaN where start and goal are less than :data:`PATH_RATIO_MIN_M`
        apart.
    """
    start, goal = np.asarray(start_xy, dtype=float), np.asarray(goal_xy, dtype=float)
    straight = np.hypot(goal[..., 0] - start[..., 0], goal[..., 1] - start[..., 1])
    far = straight >= PATH_RATIO_MIN_M
    ratio = np.asarray(path_length_m, dtype=float) / np.where(far, straight, 1.0)
    return np.asarray(np.where(far, ratio, np.nan), dtype=np.float64)


def direction_reversals(trace: Trace, robot: DiffDriveRobot) -> int:
    """How often the sent forward speed changes sign.

    Speeds within :data:`REVERSAL_SPEED_M_S` of zero carry no sign: forward, stop,
    backward is one reversal; forward, stop, forward is none.
    """
    return int(row_metrics(trace, robot)["direction_reversals"])


def regime_switches(trace: Trace) -> int:
    """Changes between the ``translate`` and the ``rotate`` regime from row to row."""
    return int(row_metrics(trace)["regime_switches"])


def control_effort(trace: Trace) -> float:
    """The integral of ``phi_r_n**2 + phi_l_n**2`` over the run, rad^2/s.

    Each row's command is held until the next row; the last row (the stop) is not
    held. Proportional to the energy a motor with viscous losses spends.
    """
    return row_metrics(trace)["control_effort_rad2_s"]


def rms_jerk(t: Array, values: Array) -> float:
    """Root mean square of the second time derivative of a sampled velocity
    (:func:`~posectl.record.metric_row.metrics_row`'s jerk of v, given ``values``).

    The robot is at rest before the first sample (a reset leaves it standing), so a
    zero is put one period before ``t[0]``; the second derivative at each inner
    sample is the three-point difference
    ``2 ((x2 - x1)/h2 - (x1 - x0)/h1) / (h1 + h2)``, exact for parabolas and valid
    for uneven steps.

    Parameters
    ----------
    t : array
        Sample times, s, increasing.
    values : array
        The velocity at ``t`` (m/s or rad/s).

    Returns
    -------
    float
        The RMS jerk (m/s^3 or rad/s^3); 0 with fewer than one inner sample.
    """
    zero = np.zeros(len(t))
    # both wheels at ``values`` on a robot of R = 1 m: v = values, exactly
    return trace_metrics(np.asarray(t, dtype=float), zero, zero, zero, values, values, zero,
                         1.0, 1.0)["rms_jerk_v_m_s3"]  # fmt: skip


def _ratio(time_s: float, reference_s: float) -> float:
    return time_s / reference_s if reference_s > 0.0 and math.isfinite(time_s) else math.nan


def measure_trace(
    trace: Trace,
    robot: DiffDriveRobot,
    *,
    start: Pose,
    goal: Pose,
    final: Pose,
    reason: str,
    end_time_s: float,
    steps: int,
    wheel_speed_rad_s: float,
    detail: str = "",
    compute_time_us: float = math.nan,
    wall_time_s: float = math.nan,
) -> CaseMetrics:
    """The metrics of a run given by its parts.

    Parameters
    ----------
    trace : Trace
        The run's trace.
    robot : DiffDriveRobot
        R and L of the robot that ran.
    start, goal, final : Pose
        Ground-truth start, the goal, ground-truth final pose (m, rad).
    reason : str
        The end reason (``reached`` when it reached the goal).
    end_time_s : float
        Simulated time at the end, s.
    steps : int
        Control steps executed.
    wheel_speed_rad_s : float
        The wheel speed limit of the physical reference, rad/s.
    detail : str
        The end reason's sentence.
    compute_time_us, wall_time_s : float
        Wall-clock figures measured by the caller (NaN if not measured).
    """
    reached = reason == "reached"
    time_to_goal = end_time_s if reached else math.nan
    bound = wheel_bound_time(start, goal, robot, wheel_speed_rad_s)
    rtr = rtr_time(start, goal, robot, wheel_speed_rad_s)
    tlb = tlb_time(start, goal, robot, wheel_speed_rad_s)
    rows = row_metrics(trace, robot)
    # The summary's own measures of the end (one definition: geometry.end_errors).
    position_error, heading_error = (float(e[0]) for e in end_errors(final.as_row(), goal.as_row()))
    path_length = rows["path_length_m"]
    return CaseMetrics(
        reached=reached,
        reason=reason,
        detail=detail,
        steps=steps,
        end_time_s=end_time_s,
        time_to_goal_s=time_to_goal,
        time_over_tlb=_ratio(time_to_goal, tlb),
        time_over_bound=_ratio(time_to_goal, bound),
        time_over_rtr=_ratio(time_to_goal, rtr),
        position_error_m=position_error,
        heading_error_deg=math.degrees(heading_error),
        path_length_m=path_length,
        path_ratio=float(path_ratio(path_length, start.as_row(), goal.as_row())[0]),
        total_rotation_deg=math.degrees(rows["total_rotation_rad"]),
        max_wheel_speed_rad_s=rows["max_wheel_speed_rad_s"],
        direction_reversals=int(rows["direction_reversals"]),
        regime_switches=int(rows["regime_switches"]),
        control_effort_rad2_s=rows["control_effort_rad2_s"],
        rms_jerk_v_m_s3=rows["rms_jerk_v_m_s3"],
        rms_jerk_omega_rad_s3=rows["rms_jerk_omega_rad_s3"],
        compute_time_us=compute_time_us,
        tlb_time_s=tlb,
        bound_time_s=bound,
        rtr_time_s=rtr,
        wall_time_s=wall_time_s,
    )


def measure(
    result: RunResult, wheel_speed_rad_s: float, compute_time_us: float = math.nan
) -> CaseMetrics:
    """The metrics of a finished run.

    Parameters
    ----------
    result : RunResult
        What :func:`posectl.jobs.run` returned.
    wheel_speed_rad_s : float
        The wheel speed limit of the physical reference, rad/s
        (``min(phi_norm, max_wheel_speed)``).
    compute_time_us : float
        Mean controller time per step, microseconds, when measured.
    """
    return measure_trace(
        result.trace,
        result.robot,
        start=result.start,
        goal=result.goal,
        final=result.final,
        reason=result.reason,
        detail=result.detail,
        end_time_s=result.time_s,
        steps=result.steps,
        wheel_speed_rad_s=wheel_speed_rad_s,
        compute_time_us=compute_time_us,
        wall_time_s=result.wall_time_s,
    )


@dataclass(frozen=True)
class CaseResult:
    """The outcome of one case under one setting.

    Attributes
    ----------
    setting : str
        The setting's label.
    case : Case
        The case.
    metrics : CaseMetrics
        What the run did.
    path : ndarray
        The ground-truth path, N x 2, metres (for the suite plots).
    start, goal : Pose
        What the run used: the ground-truth pose after the reset, and the goal it
        drove to. They are the case's own (to the simulator's precision) unless the
        scene defines the goal (``[coppeliasim] goal_object``).
    files : tuple of Path
        The run's files written (with ``trace_dir``).
    missing : tuple of (Path, str)
        The run's files that could not be written, with the cause.
    error : ControllerError or None
        What the controller broke (reason ``controller-error``; its traceback for the
        report), else None.
    """

    setting: str
    case: Case
    metrics: CaseMetrics
    path: NDArray[np.float64]
    start: Pose
    goal: Pose
    files: tuple[Path, ...] = ()
    missing: tuple[tuple[Path, str], ...] = ()
    error: ControllerError | None = None
