"""Rotate-translate-rotate, closed on the measured pose in every phase.

Turn on the spot to face the goal position (or to face away from it, when driving
backwards is quicker), drive straight to it, turn on the spot to the goal heading.
Each phase is a feedback law on the pose measured at every step, so the plan survives
a plant that does not follow the commands exactly (MuJoCo's inertia and caster,
CoppeliaSim); open loop, the same plan ends wherever the plant's errors put it.

Speeds follow trapezoidal profiles in wheel space: with u the wheels' common
(forward) part and s their differential (turning) part, phi_r = u + s and
phi_l = u - s, each is

    min(phi_max, brake_speed(remaining wheel angle - lag * speed, a, dt))

and each wheel changes by at most a * dt per step, the turning part served first
(a the wheel acceleration, :func:`~posectl.control.common.brake_speed` the fastest
speed that still stops within the remaining angle, lag the plant's response lag, in
which the wheels still turn at the old speed). While translating, the heading is
held on the goal's bearing by s = min(.., k_heading * L * error / R), and u gets what
the wheel limit leaves, |u| <= phi_max - |s|.

The direction of travel is chosen once, at the first step, as the one whose profiled
three-segment time is shorter. A position that drifts out of e_tol (+ a latch band)
during the final turn (or out of e_tol once the heading is met) sends the robot back
to the first phase.

:func:`rtr_step` is also the kernel of :mod:`posectl.control.fastest`, which runs it at
the plant's own limits, starts driving as soon as the rest of the turn fits in one
step, and steers deadbeat.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..geometry import distance_m
from ..kernels import jitable, maximum, minimum, select
from .checks import goal_reached
from .common import (
    PI,
    ControlSetup,
    brake_speed,
    clamp,
    command,
    drifted,
    gain,
    rate_limit,
    validate_gains,
    wrap,
)
from .contract import Command, ControllerBase, FloatArray, KernelForm, floats_of, step_kernel

__all__ = [
    "MODES",
    "RTR_FORM",
    "RTR_PARAMS",
    "RTR_START",
    "RtrController",
    "RtrGains",
    "plan_time",
    "plant_params",
    "rtr_params",
    "rtr_step",
    "rtr_warnings",
    "segment_time",
]

MODES = ("rotate", "translate", "final-rotate", "reached", "stop")
PIVOT_TRACKS = 4.0
"""The first turn pivots about a wheel only for goals farther than this many L (half
tracks) away: the pivot moves the robot by up to 2 L."""
STEER_RADIUS_M = 0.1
"""Closer than this to the goal the translation stops steering at the bearing, which
is ill-posed at the goal itself, metres."""


@dataclass(frozen=True)
class RtrGains:
    """Gains of rotate-translate-rotate ([control.rtr])."""

    wheel_accel_rad_s2: float = gain(
        10.0,
        "rad/s^2",
        "wheel acceleration of the trapezoidal profiles",
        minimum=0.0,
        exclusive=True,
    )
    k_heading: float = gain(
        4.0,
        "1/s",
        "heading hold while translating: omega = k_heading * bearing error",
        minimum=0.0,
    )

    def __post_init__(self) -> None:
        validate_gains(self)


def rtr_warnings(gains: RtrGains, setup: ControlSetup) -> list[str]:
    """Why ``gains`` may not work as meant on ``setup``, one sentence each."""
    out = []
    if gains.wheel_accel_rad_s2 > setup.wheel_accel_max_rad_s2:
        out.append(
            f"wheel_accel_rad_s2 = {gains.wheel_accel_rad_s2:g} is above the plant's wheel "
            f"acceleration {setup.wheel_accel_max_rad_s2:g} rad/s^2: the robot cannot follow "
            "the profile and overshoots each stop"
        )
    if gains.k_heading * setup.dt_s >= 1.0:
        out.append(
            f"k_heading * dt = {gains.k_heading * setup.dt_s:g} >= 1: the heading hold "
            "overshoots the bearing at every step"
        )
    return out


@jitable
def segment_time(wheel_angle: Any, wheel_max: Any, accel: Any) -> Any:
    """Time (s) to turn a wheel by ``wheel_angle`` rad from rest to rest at speeds up to
    ``wheel_max`` rad/s and accelerations up to ``accel`` rad/s^2 (a trapezoid; a
    triangle when the angle is too short to reach full speed)."""
    full = wheel_max * wheel_max / accel  # 0 when accel is inf
    trapezoid = wheel_angle / wheel_max + wheel_max / accel
    triangle = 2.0 * np.sqrt(wheel_angle / accel)
    return select(wheel_angle >= full, trapezoid, triangle)


@jitable
def plan_time(
    rho: Any, first: Any, last: Any, accel: Any, wheel_max: Any, ratio: Any, wheel_radius: Any
) -> Any:
    """Time (s) of turning by ``first`` rad, driving ``rho`` m, turning by ``last`` rad,
    each a profiled segment (``ratio`` = L / R turns body angles into wheel angles)."""
    return (
        segment_time(np.abs(wrap(first)) * ratio, wheel_max, accel)
        + segment_time(rho / wheel_radius, wheel_max, accel)
        + segment_time(np.abs(wrap(last)) * ratio, wheel_max, accel)
    )


@jitable(inline=True)
def rtr_step(
    x: Any, y: Any, yaw: Any, gx: Any, gy: Any, gyaw: Any,
    phase: Any, direction: Any, prev_r: Any, prev_l: Any,
    accel: Any, k_steer: Any, align: Any, blend: Any, pivot: Any, lag: Any,
    wheel_radius: Any, half_track: Any, wheel_max: Any, dt: Any, e_tol: Any, yaw_tol: Any,
) -> tuple[Any, ...]:  # fmt: skip
    """One step of rotate-translate-rotate for robots at (x, y, yaw) driving to (gx, gy, gyaw).

    State: ``phase`` 0 (first step) / 1 rotate / 2 translate / 3 final rotate;
    ``direction`` +1 forwards / -1 backwards (chosen at the first step); ``prev_r``,
    ``prev_l`` the wheel speeds commanded last step (rad/s). Parameters: ``accel``
    the wheel acceleration planned with (rad/s^2, may be inf), ``k_steer`` the
    heading hold (1/s, may be inf: deadbeat), ``align`` the bearing error (rad) at
    which translation starts, ``blend`` 1 to start translating while the turn still
    runs out (else 0: the turn must have stopped), ``pivot`` 1 to make the first turn
    about the inner wheel where the acceleration is limited (see :data:`PIVOT_TRACKS`),
    ``lag`` the plant's response lag
    (s: how long the wheels take to follow a command, on average). Returns (phi_r, phi_l
    rad/s (zero once done), mode, done, time scale (1), the new state (phase, direction,
    prev_r, prev_l), rho m, heading error rad, and phi_r, phi_l before the acceleration
    limit).
    """
    dx, dy = gx - x, gy - y
    rho = distance_m(dx, dy)
    bearing = np.arctan2(dy, dx)
    e_yaw = wrap(gyaw - yaw)
    stop_change = accel * dt
    ratio = half_track / wheel_radius

    # The direction of travel, once: the shorter of the two profiled plans.
    forwards = plan_time(rho, bearing - yaw, gyaw - bearing, accel, wheel_max, ratio, wheel_radius)
    backwards = plan_time(
        rho, bearing + PI - yaw, gyaw - bearing - PI, accel, wheel_max, ratio, wheel_radius
    )
    first_step = phase == 0.0
    direction = select(first_step, select(backwards < forwards, -1.0, 1.0), direction)
    phase = select(first_step, select(rho <= e_tol, 3.0, 1.0), phase)

    heading = yaw + select(direction < 0.0, PI, 0.0)
    e_bearing = wrap(bearing - heading)
    along = (dx * np.cos(heading) + dy * np.sin(heading)) / wheel_radius  # wheel rad
    spin_prev = 0.5 * (prev_r - prev_l)
    drive_prev = 0.5 * (prev_r + prev_l)
    can_stop_spin = np.abs(spin_prev) <= stop_change * (1.0 + 1e-9)
    can_stop = maximum(np.abs(prev_r), np.abs(prev_l)) <= stop_change * (1.0 + 1e-9)

    # Phase changes; several may happen in one step, so no step idles.
    aligned = (np.abs(e_bearing) <= align) & ((blend > 0.5) | can_stop_spin)
    phase = select((phase == 1.0) & aligned, 2.0, phase)
    arrived = (np.abs(along) * wheel_radius <= 0.25 * e_tol) & (
        np.abs(drive_prev) <= stop_change * (1.0 + 1e-9)
    )
    phase = select((phase == 2.0) & arrived, select(rho <= e_tol, 3.0, 1.0), phase)
    phase = select((phase == 3.0) & drifted(rho, e_yaw, e_tol, yaw_tol), 1.0, phase)

    # With a limited acceleration the first turn pivots about the inner wheel (Balkcom &
    # Mason's turn about a wheel): the inner wheel never reverses, the outer one is
    # already at speed when the turn ends. The turning part then plans with half the
    # acceleration and leaves the other half to the driving part.
    # (a comparison rather than np.isfinite, which numba's fast-math nnan folds to true
    # for inf; stop_change is never NaN)
    limited = stop_change < np.inf
    pivot_on = (pivot > 0.5) & limited & (rho > PIVOT_TRACKS * half_track)
    pivoting = pivot_on & (phase == 1.0)
    share = select(pivot_on & (phase <= 2.0), 0.5, 1.0)
    # Turning part s of the wheels: towards the bearing (rotate, translate) or the goal
    # heading (final rotate), within the wheel limit and the stopping profile.
    turn_error = select(phase == 3.0, e_yaw, e_bearing)
    steer = select((phase == 2.0) & (rho < STEER_RADIUS_M), 0.0, 1.0)
    turn_angle = np.abs(turn_error) * ratio * steer
    # The plant still covers lag * (speed now) of each remaining angle before it follows.
    spin = minimum(
        wheel_max * select(pivoting, 0.5, 1.0),
        brake_speed(turn_angle - lag * np.abs(spin_prev), accel * share, dt),
    )
    spin = select(phase == 2.0, minimum(spin, k_steer * turn_angle), spin)
    spin = select(turn_error < 0.0, -spin, spin)
    # Driving part u: along the heading, with what the wheel limit leaves; in the final
    # turn it holds the position along the heading (against creep and drift).
    drive = minimum(
        wheel_max - np.abs(spin), brake_speed(np.abs(along) - lag * np.abs(drive_prev), accel, dt)
    )
    drive = select(phase >= 2.0, select(along < 0.0, -drive, drive), 0.0) * direction
    drive = select(pivoting, np.abs(spin) * direction, drive)  # inner wheel at rest

    # Each wheel changes by at most a * dt, |du| + |ds| <= a dt: while translating (or
    # pivoting) the turning part first (the heading must not overshoot), else the
    # driving part first
    # (the position must not creep while turning on the spot).
    want_r, want_l = drive + spin, drive - spin
    translating = (phase == 2.0) | pivoting
    spin_first = rate_limit(spin, spin_prev, stop_change * share)
    drive_then = rate_limit(drive, drive_prev, stop_change - np.abs(spin_first - spin_prev))
    drive_first = rate_limit(drive, drive_prev, stop_change)
    spin_then = rate_limit(spin, spin_prev, stop_change - np.abs(drive_first - drive_prev))
    spin = select(translating, spin_first, spin_then)
    drive = select(translating, drive_then, drive_first)
    # The wheel limit is hard: the driving part yields where the two parts add up past it.
    room = maximum(wheel_max - np.abs(spin), 0.0)
    drive = clamp(drive, -room, room)
    phi_r, phi_l = drive + spin, drive - spin
    done = goal_reached(e_yaw, rho <= e_tol, yaw_tol) & can_stop
    mode = select(done, 3, select(phase < 1.5, 0, select(phase < 2.5, 1, 2)))  # phase - 1
    phi_r, phi_l = select(done, 0.0, phi_r), select(done, 0.0, phi_l)
    return (
        phi_r, phi_l, mode, done, 1.0, phase, direction, phi_r, phi_l, rho, turn_error,
        want_r, want_l,
    )  # fmt: skip


RTR_START = (0.0, 0.0, 0.0, 0.0)
""":func:`rtr_step`'s state at the start of a run: first step, no direction, wheels at rest."""

RTR_PARAMS = (
    "accel", "k_steer", "align", "blend", "pivot", "lag",
    "wheel_radius", "half_track", "wheel_max", "dt", "e_tol", "yaw_tol",
)  # fmt: skip
""":func:`rtr_step`'s parameters after its state, in order (:func:`rtr_params`, and
:func:`posectl.control.fastest.fastest_params`)."""


def plant_params(setup: ControlSetup) -> tuple[float, ...]:
    """The last seven of :data:`RTR_PARAMS` (lag ... yaw_tol) for ``setup``."""
    return (
        setup.response_lag_s, setup.robot.wheel_radius, setup.robot.half_track,
        setup.wheel_speed_max_rad_s, setup.dt_s, setup.e_tol_m, setup.yaw_tol_rad,
    )  # fmt: skip


def rtr_params(setup: ControlSetup, gains: RtrGains) -> tuple[float, ...]:
    """The values of :data:`RTR_PARAMS` for ``setup`` and ``gains``: the profiles at the
    gains' acceleration, the heading hold ``k_heading``, translation from a bearing
    error of yaw_tol once the turn has stopped, no pivot (the controller's and the
    sweep engine's one source)."""
    return (gains.wheel_accel_rad_s2, gains.k_heading, setup.yaw_tol_rad, 0.0, 0.0,
            *plant_params(setup))  # fmt: skip


RTR_FORM = KernelForm(
    rtr_step, state=RTR_START, params=RTR_PARAMS, extra=4, modes=MODES,
    paused_modes=("rotate", "final-rotate"),
)  # fmt: skip
""":func:`rtr_step` as an executor calls it (rtr's and fastest's: fastest differs in
its parameters only)."""


class RtrController(ControllerBase):
    """Rotate-translate-rotate for N robots with trapezoidal wheel profiles (module doc)."""

    name: str = "rtr"
    modes: tuple[str, ...] = MODES
    paused_modes: tuple[str, ...] = RTR_FORM.paused_modes
    columns: tuple[str, ...] = ("phi_r", "phi_l", "rho", "turn_error", "direction")

    def __init__(self, setup: ControlSetup, gains: RtrGains | None = None) -> None:
        self.setup = setup
        self.gains = gains or RtrGains()
        self._params: tuple[float, ...] = rtr_params(setup, self.gains)
        self._floats = floats_of(self._params)  # a single run's (step_kernel)
        self._state = np.zeros((4, 0))

    def reset(self, goals: FloatArray) -> None:
        self._state = np.tile(np.array(RTR_START)[:, None], (1, goals.shape[0]))

    def step(self, poses: FloatArray, goals: FloatArray) -> Command:
        if self._state.shape[1] != poses.shape[0]:
            self.reset(goals)
        out = step_kernel(rtr_step, poses, goals, tuple(self._state), self._params,
                          self._floats)  # fmt: skip
        phi_r, phi_l, mode, done, scale = out[:5]
        self._state = np.stack(out[5:9])
        rho, turn_error, want_r, want_l = out[9:]
        columns = {"phi_r": want_r, "phi_l": want_l, "rho": rho, "turn_error": turn_error}
        columns["direction"] = self._state[1]
        return command(phi_r, phi_l, self.setup.robot, mode, done, scale, columns)
