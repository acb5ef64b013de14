"""A run's motion and command metrics, one trace row at a time: their one definition.

Each row of a trace (the command sent at ``t`` and held until the next row, the last
row the stop) goes into :func:`metrics_row`; :func:`metrics_result` reads the metrics
out at the end (docs/bench.md defines each): path length and total rotation from the
ground-truth poses, the largest normalized wheel speed, direction reversals of the
sent forward speed (ignoring |v| <= :data:`REVERSAL_SPEED_M_S`), translate/rotate
switches, control effort (each row's command held until the next row) and the RMS
jerk of v and omega (the robot at rest one period before the first row).

Both are elementwise kernels (:mod:`posectl.kernels`): the compiled executor
(:mod:`posectl.compiled`) calls them on floats at each step and keeps no trace; the
bench's metrics of a recorded trace (:func:`posectl.compiled.trace_metrics`) fold them over
its rows.

The state is a tuple of :data:`STATE_SIZE` values per run, starting at
:func:`metrics_start`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..geometry import distance_m, wrap_angles
from ..kernels import jitable, maximum, select
from ..robot import wheels_to_twist

__all__ = [
    "METRIC_NAMES",
    "MODE_OTHER",
    "MODE_ROTATE",
    "MODE_TRANSLATE",
    "REVERSAL_SPEED_M_S",
    "STATE_SIZE",
    "largest_wheel_speed_rad_s",
    "metrics_result",
    "metrics_row",
    "metrics_start",
    "mode_codes",
    "path_length_m",
]

REVERSAL_SPEED_M_S = 1e-3
"""Forward speeds within +-1 mm/s count as standing still (no sign), so that turning
in place (v = 0 up to rounding) is not read as a reversal."""

MODE_OTHER, MODE_TRANSLATE, MODE_ROTATE = 0.0, 1.0, 2.0
"""How a row's regime is passed: translate, rotate, or anything else (reached, stop)."""

STATE_SIZE = 21

METRIC_NAMES = (
    "path_length_m", "total_rotation_rad", "max_wheel_speed_rad_s", "direction_reversals",
    "regime_switches", "control_effort_rad2_s", "rms_jerk_v_m_s3", "rms_jerk_omega_rad_s3",
)  # fmt: skip
"""What :func:`metrics_result` returns, in order."""


def mode_codes(modes: tuple[str, ...]) -> tuple[float, ...]:
    """Each mode's code for :func:`metrics_row` (:data:`MODE_TRANSLATE`,
    :data:`MODE_ROTATE`, else :data:`MODE_OTHER`), by the mode's index."""
    return tuple({"translate": MODE_TRANSLATE, "rotate": MODE_ROTATE}.get(m, MODE_OTHER)
                 for m in modes)  # fmt: skip


@jitable
def metrics_start(zero: Any) -> tuple[Any, ...]:
    """The state before the first row; ``zero`` is 0.0 or an array of zeros (N,)."""
    return (
        zero,  # 0 rows seen
        zero, zero, zero,  # 1-3 previous true x, y (m), yaw (rad)
        zero, zero,  # 4 path length (m), 5 total rotation (rad)
        zero,  # 6 largest |wheel speed| sent (rad/s)
        zero, zero,  # 7 sign of the last forward speed beyond the threshold, 8 reversals
        zero, zero,  # 9 last regime (translate/rotate), 10 switches
        zero, zero,  # 11 previous row's phi_r_n^2 + phi_l_n^2, 12 control effort
        zero, zero, zero,  # 13 previous t, 14 previous v, 15 previous omega
        zero, zero,  # 16 and 17: sums of squared second differences of v and omega
        zero, zero, zero,  # 18 t, 19 v, 20 omega of the row before the previous one
    )  # fmt: skip


@jitable
def _second(before: Any, now: Any, after: Any, h1: Any, h2: Any, weight: Any) -> Any:
    """The three-point second difference of :func:`posectl.evaluate.metrics.rms_jerk`,
    2 ((after - now)/h2 - (now - before)/h1) / (h1 + h2), over one common denominator:
    ((after - now) h1 - (now - before) h2) * weight with weight = 2 / (h1 h2 (h1 + h2))
    (one division for v and omega instead of six; equal to rounding)."""
    return ((after - now) * h1 - (now - before) * h2) * weight


@jitable(inline=True)
def metrics_row(
    state: tuple[Any, ...],
    t: Any, x: Any, y: Any, yaw: Any, phi_r_n: Any, phi_l_n: Any, mode: Any,
    wheel_radius: Any, half_track: Any,
) -> tuple[Any, ...]:  # fmt: skip
    """The state after one more trace row: time ``t`` (s), ground-truth pose (m, m,
    rad), the normalized wheel speeds sent (rad/s), the regime (:data:`MODE_TRANSLATE`,
    :data:`MODE_ROTATE` or :data:`MODE_OTHER`), for a robot of ``wheel_radius`` and
    ``half_track`` (m)."""
    rows = state[0]
    later = rows > 0.0
    # each heading change wrapped (the robot turns far less than half a turn per step)
    wrapped = wrap_angles(yaw - state[3])
    path = state[4] + select(later, distance_m(x - state[1], y - state[2]), 0.0)
    rotation = state[5] + select(later, np.abs(wrapped), 0.0)
    largest = maximum(state[6], maximum(np.abs(phi_r_n), np.abs(phi_l_n)))
    v, omega = wheels_to_twist(phi_r_n, phi_l_n, wheel_radius, half_track)
    moving = np.abs(v) > REVERSAL_SPEED_M_S
    sign = select(moving, np.sign(v), state[7])
    reversals = state[8] + select(moving & (state[7] != 0.0) & (sign != state[7]), 1.0, 0.0)
    regime = (mode == MODE_TRANSLATE) | (mode == MODE_ROTATE)
    switched = regime & (state[9] != 0.0) & (mode != state[9])
    switches = state[10] + select(switched, 1.0, 0.0)
    last_regime = select(regime, mode, state[9])
    squares = phi_r_n * phi_r_n + phi_l_n * phi_l_n
    effort = state[12] + select(later, state[11] * (t - state[13]), 0.0)
    # The second difference centred on the previous row, once this row is known; the
    # row before the first is the robot at rest one period earlier.
    # select evaluates both branches: the periods are 1 before there are two rows.
    h2 = select(later & (t > state[13]), t - state[13], 1.0)
    first_inner = rows <= 1.0
    h1 = select(first_inner | (state[13] <= state[18]), h2, state[13] - state[18])
    v_before = select(first_inner, 0.0, state[19])
    omega_before = select(first_inner, 0.0, state[20])
    weight = 2.0 / (h1 * h2 * (h1 + h2))
    jerk_v = state[16] + select(later, _second(v_before, state[14], v, h1, h2, weight) ** 2, 0.0)
    jerk_omega = state[17] + select(
        later, _second(omega_before, state[15], omega, h1, h2, weight) ** 2, 0.0
    )
    return (
        rows + 1.0, x, y, yaw, path, rotation, largest, sign, reversals, last_regime,
        switches, squares, effort, t, v, omega, jerk_v, jerk_omega, state[13], state[14],
        state[15],
    )  # fmt: skip


@jitable
def metrics_result(state: tuple[Any, ...]) -> tuple[Any, ...]:
    """(path length m, total rotation rad, largest wheel speed rad/s, direction
    reversals, regime switches, control effort rad^2/s, RMS jerk of v m/s^3, RMS jerk of
    omega rad/s^3) of the rows seen."""
    inner = maximum(state[0] - 1.0, 1.0)
    some = state[0] >= 2.0
    return (
        state[4],
        state[5],
        state[6],
        state[8],
        state[10],
        state[12],
        select(some, np.sqrt(state[16] / inner), 0.0),
        select(some, np.sqrt(state[17] / inner), 0.0),
    )


def path_length_m(x: Any, y: Any) -> float:
    """The path length of :func:`metrics_row` over whole columns of ground-truth x and y
    (m) at once: the sum of the steps' :func:`~posectl.geometry.distance_m`, metres (the
    run summary's, of a trace in memory or streamed)."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    return float(np.sum(distance_m(np.diff(x), np.diff(y)))) if len(x) > 1 else 0.0


def largest_wheel_speed_rad_s(phi_r_n: Any, phi_l_n: Any) -> float:
    """The largest wheel speed sent of :func:`metrics_row` over whole columns of the
    normalized wheel speeds (rad/s) at once (0 for none)."""
    speeds = (np.abs(np.asarray(phi_r_n, dtype=float)), np.abs(np.asarray(phi_l_n, dtype=float)))
    return float(max(np.max(s, initial=0.0) for s in speeds))
