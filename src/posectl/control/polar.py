"""The polar pose law of Astolfi (1995) and Aicardi et al. (1995), in the form of
Siegwart, Nourbakhsh & Scaramuzza, *Introduction to Autonomous Mobile Robots*, sec. 3.6.2.

In polar coordinates of the goal (rho the distance, alpha the bearing of the goal
from the robot's heading, beta the angle that still remains to the goal heading)::

    rho   = |goal - position|
    alpha = wrap(atan2(dy, dx) - yaw)
    beta  = wrap(yaw_goal - yaw - alpha)
    v     = k_rho * rho
    omega = k_alpha * alpha + k_beta * beta

The closed loop is locally exponentially stable for k_rho > 0, k_beta < 0,
k_alpha - k_rho > 0; under the "strong" condition
k_alpha + 5/3 k_beta - 2/pi k_rho > 0 alpha stays in (-pi/2, pi/2] all the way, so
the robot never has to reverse (Siegwart et al., sec. 3.6.2).

Three decisions the textbook leaves to the implementer, made here:

* the direction of travel is chosen once, at the first step: backwards when the goal
  lies behind (|alpha| > pi/2), with alpha and beta taken for the reversed heading
  (alpha' = wrap(alpha + pi), beta' = wrap(yaw_goal - yaw - alpha'), v = -k_rho rho).
  It is never flipped during the run (PythonRobotics flips it every step, which
  chatters);
* the wheel speeds are scaled by one common factor into the wheel limit, so the
  path (its curvature omega / v) is the law's own, only slower;
* once the position is within e_tol / 2 (latched until it leaves e_tol + the latch
  band, see :func:`~posectl.control.common.drifted`) the robot turns on the spot,
  omega = k_yaw * wrap(yaw_goal - yaw): the polar law's heading converges only as
  fast as rho, and near rho = 0 the angles are ill-posed. Half of e_tol leaves room
  for the drift of a turn on the spot on a real plant.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..geometry import distance_m
from ..kernels import jitable, select
from .checks import goal_reached
from .common import (
    PI,
    ControlSetup,
    command,
    common_scale,
    drifted,
    gain,
    twist_to_wheels,
    validate_gains,
    wrap,
)
from .contract import Command, ControllerBase, FloatArray, KernelForm, floats_of, step_kernel

__all__ = [
    "POLAR_FORM",
    "POLAR_PARAMS",
    "POLAR_START",
    "PolarController",
    "PolarGains",
    "polar_params",
    "polar_step",
    "polar_warnings",
]

MODES = ("drive", "turn", "reached", "stop")
TURN_AT = 0.5
"""The final turn starts within this fraction of e_tol: a turn on the spot on a real
plant drifts the position (MuJoCo's caster: 1 to 2 cm in a half turn), and the polar
law closes the rest exponentially, at little cost (ln 2 / k_rho)."""


@dataclass(frozen=True)
class PolarGains:
    """Gains of the polar law ([control.polar]); Siegwart's example values by default."""

    k_rho: float = gain(3.0, "1/s", "distance gain: v = k_rho * rho", minimum=0.0, exclusive=True)
    k_alpha: float = gain(8.0, "1/s", "bearing gain on alpha")
    k_beta: float = gain(-1.5, "1/s", "goal heading gain on beta (negative)")
    k_yaw: float = gain(
        5.0,
        "1/s",
        "final turn on the spot: omega = k_yaw * heading error",
        minimum=0.0,
        exclusive=True,
    )

    def __post_init__(self) -> None:
        validate_gains(self)


def polar_warnings(gains: PolarGains, setup: ControlSetup) -> list[str]:
    """Why ``gains`` are outside the polar law's stability region, one sentence each."""
    k_rho, k_alpha, k_beta, dt_s = gains.k_rho, gains.k_alpha, gains.k_beta, setup.dt_s
    out = []
    if k_beta >= 0.0:
        out.append(
            f"k_beta = {k_beta:g} >= 0: the polar law needs k_beta < 0 for local stability "
            "(Siegwart et al., sec. 3.6.2); the path does not bend towards the goal heading"
        )
    if k_alpha - k_rho <= 0.0:
        out.append(
            f"k_alpha - k_rho = {k_alpha - k_rho:g} <= 0: the polar law needs k_alpha > k_rho "
            "for local stability"
        )
    strong = k_alpha + 5.0 / 3.0 * k_beta - 2.0 / np.pi * k_rho
    if strong <= 0.0:
        out.append(
            f"k_alpha + 5/3 k_beta - 2/pi k_rho = {strong:g} <= 0: the strong stability "
            "condition fails, alpha may leave (-pi/2, pi/2] and the "
            "robot would have to reverse"
        )
    if k_alpha * dt_s >= 1.0:
        out.append(
            f"k_alpha * dt = {k_alpha * dt_s:g} >= 1: each control step overshoots the bearing"
        )
    if gains.k_yaw * dt_s >= 1.0:
        out.append(
            f"k_yaw * dt = {gains.k_yaw * dt_s:g} >= 1: the final turn overshoots the goal "
            "heading at every step"
        )
    return out


@jitable(inline=True)
def polar_step(
    x: Any, y: Any, yaw: Any, gx: Any, gy: Any, gyaw: Any,
    direction: Any, turning: Any,
    k_rho: Any, k_alpha: Any, k_beta: Any, k_yaw: Any,
    wheel_radius: Any, half_track: Any, wheel_max: Any, e_tol: Any, yaw_tol: Any,
) -> tuple[Any, ...]:  # fmt: skip
    """One step of the polar law for robots at (x, y, yaw) driving to (gx, gy, gyaw).

    ``direction`` is +1 (forwards), -1 (backwards) or 0 (not chosen yet: chosen
    now); ``turning`` is 1 while latched in the final turn. Returns
    (phi_r, phi_l rad/s, mode, done, scale, direction, turning, rho m, alpha rad,
    beta rad, and phi_r, phi_l before the common scale).
    """
    dx, dy = gx - x, gy - y
    rho = distance_m(dx, dy)
    bearing = np.arctan2(dy, dx)
    e_yaw = wrap(gyaw - yaw)
    ahead = np.abs(wrap(bearing - yaw)) <= 0.5 * PI
    direction = select(direction == 0.0, select(ahead, 1.0, -1.0), direction)
    heading = yaw + select(direction < 0.0, PI, 0.0)
    alpha = wrap(bearing - heading)
    beta = wrap(gyaw - yaw - alpha)
    turning = select(
        turning > 0.5,
        select(drifted(rho, e_yaw, e_tol, yaw_tol), 0.0, 1.0),
        select(rho <= TURN_AT * e_tol, 1.0, 0.0),
    )
    turn = turning > 0.5
    v = select(turn, 0.0, direction * k_rho * rho)
    omega = select(turn, k_yaw * e_yaw, k_alpha * alpha + k_beta * beta)
    phi_r, phi_l = twist_to_wheels(v, omega, wheel_radius, half_track)
    scale = common_scale(phi_r, phi_l, wheel_max)
    done = goal_reached(e_yaw, rho <= e_tol, yaw_tol)
    mode = select(done, 2, select(turn, 1, 0))
    return (
        phi_r * scale, phi_l * scale, mode, done, scale, direction, turning, rho, alpha, beta,
        phi_r, phi_l,
    )  # fmt: skip


POLAR_START = (0.0, 0.0)
""":func:`polar_step`'s state at the start of a run: direction not chosen, not turning."""

POLAR_PARAMS = (
    "k_rho", "k_alpha", "k_beta", "k_yaw",
    "wheel_radius", "half_track", "wheel_max", "e_tol", "yaw_tol",
)  # fmt: skip
""":func:`polar_step`'s parameters after its state, in order (:func:`polar_params`)."""


def polar_params(setup: ControlSetup, gains: PolarGains) -> tuple[float, ...]:
    """The values of :data:`POLAR_PARAMS` for ``setup`` and ``gains`` (the controller's
    and the sweep engine's one source)."""
    return (
        gains.k_rho, gains.k_alpha, gains.k_beta, gains.k_yaw,
        setup.robot.wheel_radius, setup.robot.half_track, setup.wheel_speed_max_rad_s,
        setup.e_tol_m, setup.yaw_tol_rad,
    )  # fmt: skip


POLAR_FORM = KernelForm(
    polar_step, state=POLAR_START, params=POLAR_PARAMS, extra=5, modes=MODES,
    paused_modes=("turn",),
)  # fmt: skip
""":func:`polar_step` as an executor calls it."""


class PolarController(ControllerBase):
    """The polar law for N robots (see the module's docstring)."""

    name: str = "polar"
    modes: tuple[str, ...] = MODES
    paused_modes: tuple[str, ...] = POLAR_FORM.paused_modes
    columns: tuple[str, ...] = ("phi_r", "phi_l", "rho", "alpha", "beta", "direction")

    def __init__(self, setup: ControlSetup, gains: PolarGains | None = None) -> None:
        self.setup = setup
        self.gains = gains or PolarGains()
        self._params = polar_params(setup, self.gains)
        self._floats = floats_of(self._params)  # a single run's (step_kernel)
        self._direction = np.zeros(0)
        self._turning = np.zeros(0)

    def reset(self, goals: FloatArray) -> None:
        n = goals.shape[0]
        self._direction = np.full(n, POLAR_START[0])
        self._turning = np.full(n, POLAR_START[1])

    def step(self, poses: FloatArray, goals: FloatArray) -> Command:
        if self._direction.shape[0] != poses.shape[0]:
            self.reset(goals)
        out = step_kernel(polar_step, poses, goals, (self._direction, self._turning),
                          self._params, self._floats)  # fmt: skip
        phi_r, phi_l, mode, done, scale, self._direction, self._turning, rho, alpha, beta = out[:10]
        columns = {"phi_r": out[10], "phi_l": out[11], "rho": rho, "alpha": alpha, "beta": beta}
        columns["direction"] = self._direction
        return command(phi_r, phi_l, self.setup.robot, mode, done, scale, columns)
