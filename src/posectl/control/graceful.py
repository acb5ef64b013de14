"""The graceful controller: Park & Kuipers' smooth control law as Nav2 implements it.

J. J. Park and B. Kuipers, "A smooth control law for graceful motion of differential
wheeled mobile robots in 2D environments", ICRA 2011; the formulas and defaults are
those of Nav2's ``nav2_graceful_controller`` (``smooth_control_law.cpp``,
``ego_polar_coords.hpp``, ``graceful_controller.cpp``, ``parameter_handler.cpp``).

The motion target is the goal pose itself (Nav2 takes a point of a path, at most
``max_lookahead`` ahead; a pose goal has no path). In the egocentric polar
coordinates of the target (r the distance, phi the target's heading and delta the
robot's heading, both against the line of sight ``los = -atan2(dy, dx)``)::

    phi   = wrap(yaw_target + los),   delta = wrap(yaw + los)
    kappa = -1/r * ( k_delta (delta - atan(-k_phi phi))
                     + (1 + k_phi / (1 + (k_phi phi)^2)) sin(delta) )
    v     = v_linear_max / (1 + beta |kappa|^lambda)
    v     = min(v, v_linear_max * r / slowdown_radius, sqrt(2 r deceleration_max))
    v     = clip(v, v_linear_min, v_linear_max)
    omega = clip(kappa v, -v_angular_max, v_angular_max);  v = omega / kappa

Around it, as Nav2 does: an initial rotation on the spot while the goal's bearing is
``initial_rotation_tolerance`` (here in degrees) or more off the heading (once, at
the start); within ``max_lookahead`` of the goal (``prefer_final_rotation``) the
target's heading is the line of sight, so that the robot drives straight in instead of
sweeping an arc; and
once within e_tol a rotation on the spot, omega = rotation_scaling_factor * error *
v_angular_max, at least v_angular_min_in_place. Backwards driving (Nav2's
``allow_backward``, off by default and exclusive with the initial rotation) is left out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..geometry import distance_m
from ..kernels import jitable, maximum, minimum, select
from .checks import goal_reached
from .common import (
    ControlSetup,
    clamp,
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
    "GRACEFUL_FORM",
    "GRACEFUL_PARAMS",
    "GRACEFUL_START",
    "GracefulController",
    "GracefulGains",
    "graceful_params",
    "graceful_step",
    "graceful_warnings",
]

MODES = ("initial-rotation", "drive", "final-rotation", "reached", "stop")


def _positive(default: float, unit: str, help: str) -> Any:
    return gain(default, unit, help, minimum=0.0, exclusive=True)


@dataclass(frozen=True)
class GracefulGains:
    """Nav2's graceful controller parameters ([control.graceful]), Nav2's defaults."""

    k_phi: float = gain(2.0, "", "ratio of the rate of change of phi to that of r", minimum=0.0)
    k_delta: float = _positive(1.0, "", "heading error feedback gain")
    beta: float = _positive(0.4, "", "how fast v drops as the curvature grows")
    lambda_: float = gain(2.0, "", "sharpness of the curvature slow-down (lambda)", minimum=1.0)
    v_linear_min: float = gain(0.1, "m/s", "smallest forward speed", minimum=0.0)
    v_linear_max: float = _positive(0.5, "m/s", "largest forward speed")
    v_angular_max: float = _positive(1.0, "rad/s", "largest yaw rate of the law")
    v_angular_min_in_place: float = gain(
        0.25, "rad/s", "smallest yaw rate of a rotation on the spot", minimum=0.0
    )
    slowdown_radius: float = _positive(1.5, "m", "radius around the goal where v slows down")
    deceleration_max: float = _positive(2.5, "m/s^2", "v <= sqrt(2 r deceleration_max)")
    initial_rotation_tolerance_deg: float = gain(
        math.degrees(0.75),
        "deg",
        "bearing error that starts a rotation on the spot first (Nav2: 0.75 rad)",
        minimum=0.0,
        maximum=180.0,
    )
    max_lookahead: float = gain(
        1.0, "m", "within this distance the final heading is ignored until e_tol", minimum=0.0
    )
    rotation_scaling_factor: float = _positive(
        0.5, "", "rotation on the spot: omega = factor * error * v_angular_max"
    )

    def __post_init__(self) -> None:
        validate_gains(self)


def graceful_warnings(gains: GracefulGains, setup: ControlSetup) -> list[str]:
    """Why ``gains`` may not work as meant on ``setup``, one sentence each."""
    out = []
    if gains.v_linear_min > gains.v_linear_max:
        out.append(
            f"v_linear_min = {gains.v_linear_min:g} m/s > v_linear_max = "
            f"{gains.v_linear_max:g} m/s: the speed is always v_linear_max"
        )
    if gains.k_phi == 0.0:
        out.append("k_phi = 0: the law follows the position only (a waypoint follower)")
    fastest = (gains.v_linear_max + setup.robot.half_track * gains.v_angular_max) / (
        setup.robot.wheel_radius
    )
    if fastest > setup.wheel_speed_max_rad_s:
        out.append(
            f"v_linear_max + L v_angular_max needs {fastest:.3g} rad/s at a wheel, above the "
            f"limit {setup.wheel_speed_max_rad_s:g} rad/s: the wheels are scaled down together"
        )
    step = gains.v_angular_min_in_place * setup.dt_s
    if step > 2.0 * setup.yaw_tol_rad:
        out.append(
            f"v_angular_min_in_place * dt = {step:.3g} rad > 2 yaw_tol: the final rotation "
            "can step over the heading tolerance and oscillate"
        )
    return out


@jitable
def graceful_curvature(r: Any, phi: Any, delta: Any, k_phi: Any, k_delta: Any) -> Any:
    """Park & Kuipers' path curvature (1/m) from the egocentric (r m, phi rad, delta rad)."""
    prop = k_delta * (delta - np.arctan(-k_phi * phi))
    feedback = (1.0 + k_phi / (1.0 + (k_phi * phi) ** 2)) * np.sin(delta)
    return -(prop + feedback) / maximum(r, 1e-9)


@jitable
def rotate_to(angle: Any, factor: Any, omega_max: Any, omega_min: Any) -> Any:
    """Nav2's rotation on the spot towards ``angle`` rad: yaw rate, rad/s."""
    omega = factor * angle * omega_max
    return select(omega < 0.0, -1.0, 1.0) * maximum(np.abs(omega), omega_min)


@jitable(inline=True)
def graceful_step(
    x: Any, y: Any, yaw: Any, gx: Any, gy: Any, gyaw: Any, phase: Any,
    k_phi: Any, k_delta: Any, beta: Any, lambda_: Any, v_min: Any, v_max: Any,
    w_max: Any, w_min_in_place: Any, slowdown_radius: Any, decel_max: Any,
    rot_tol: Any, lookahead: Any, rot_factor: Any,
    wheel_radius: Any, half_track: Any, wheel_max: Any, e_tol: Any, yaw_tol: Any,
) -> tuple[Any, ...]:  # fmt: skip
    """One step of the graceful controller. ``phase`` is -1 (not started), 0 (initial
    rotation), 1 (drive) or 2 (final rotation). Returns (phi_r, phi_l rad/s, mode,
    done, scale, phase, r m, kappa 1/m, phi_r, phi_l before the common scale)."""
    dx, dy = gx - x, gy - y
    r = distance_m(dx, dy)
    bearing = np.arctan2(dy, dx)
    e_yaw = wrap(gyaw - yaw)
    off = wrap(bearing - yaw)
    phase = select(phase < 0.0, select(np.abs(off) >= rot_tol, 0.0, 1.0), phase)
    phase = select((phase == 0.0) & (np.abs(off) < rot_tol), 1.0, phase)
    phase = select((phase < 1.5) & (r <= e_tol), 2.0, phase)
    phase = select((phase == 2.0) & drifted(r, e_yaw, e_tol, yaw_tol), 1.0, phase)
    los = -bearing
    target_yaw = select(r < lookahead, bearing, gyaw)
    phi = wrap(target_yaw + los)
    delta = wrap(yaw + los)
    kappa = graceful_curvature(r, phi, delta, k_phi, k_delta)
    v = v_max / (1.0 + beta * np.abs(kappa) ** lambda_)
    v = minimum(v, v_max * r / slowdown_radius)
    v = minimum(v, np.sqrt(2.0 * r * decel_max))
    v = clamp(v, v_min, v_max)
    omega = clamp(kappa * v, -w_max, w_max)
    v = select(kappa != 0.0, omega / select(kappa != 0.0, kappa, 1.0), v)
    spin = select(phase == 0.0, off, e_yaw)
    in_place = phase != 1.0
    v = select(in_place, 0.0, v)
    omega = select(in_place, rotate_to(spin, rot_factor, w_max, w_min_in_place), omega)
    phi_r, phi_l = twist_to_wheels(v, omega, wheel_radius, half_track)
    scale = common_scale(phi_r, phi_l, wheel_max)
    done = goal_reached(e_yaw, r <= e_tol, yaw_tol)
    mode = select(done, 3, select(phase < 0.5, 0, select(phase < 1.5, 1, 2)))  # an index
    return phi_r * scale, phi_l * scale, mode, done, scale, phase, r, kappa, phi_r, phi_l


GRACEFUL_START = (-1.0,)
""":func:`graceful_step`'s state at the start of a run: the phase, not started."""

GRACEFUL_PARAMS = (
    "k_phi", "k_delta", "beta", "lambda_", "v_min", "v_max", "w_max", "w_min_in_place",
    "slowdown_radius", "decel_max", "rot_tol", "lookahead", "rot_factor",
    "wheel_radius", "half_track", "wheel_max", "e_tol", "yaw_tol",
)  # fmt: skip
""":func:`graceful_step`'s parameters after its state, in order (:func:`graceful_params`)."""


def graceful_params(setup: ControlSetup, gains: GracefulGains) -> tuple[float, ...]:
    """The values of :data:`GRACEFUL_PARAMS` for ``setup`` and ``gains`` (the
    controller's and the sweep engine's one source)."""
    g = gains
    return (
        g.k_phi, g.k_delta, g.beta, g.lambda_, g.v_linear_min, g.v_linear_max,
        g.v_angular_max, g.v_angular_min_in_place, g.slowdown_radius, g.deceleration_max,
        np.radians(g.initial_rotation_tolerance_deg), g.max_lookahead,
        g.rotation_scaling_factor,
        setup.robot.wheel_radius, setup.robot.half_track, setup.wheel_speed_max_rad_s,
        setup.e_tol_m, setup.yaw_tol_rad,
    )  # fmt: skip


GRACEFUL_FORM = KernelForm(
    graceful_step, state=GRACEFUL_START, params=GRACEFUL_PARAMS, extra=4, modes=MODES,
    paused_modes=("initial-rotation", "final-rotation"),
)  # fmt: skip
""":func:`graceful_step` as an executor calls it."""


class GracefulController(ControllerBase):
    """Park & Kuipers' graceful law for N robots, as Nav2 runs it (module docstring)."""

    name: str = "graceful"
    modes: tuple[str, ...] = MODES
    paused_modes: tuple[str, ...] = GRACEFUL_FORM.paused_modes
    columns: tuple[str, ...] = ("phi_r", "phi_l", "r", "kappa")

    def __init__(self, setup: ControlSetup, gains: GracefulGains | None = None) -> None:
        self.setup = setup
        self.gains = gains or GracefulGains()
        self._params = graceful_params(setup, self.gains)
        self._floats = floats_of(self._params)  # a single run's (step_kernel)
        self._phase = np.zeros(0)

    def reset(self, goals: FloatArray) -> None:
        self._phase = np.full(goals.shape[0], GRACEFUL_START[0])

    def step(self, poses: FloatArray, goals: FloatArray) -> Command:
        if self._phase.shape[0] != poses.shape[0]:
            self.reset(goals)
        out = step_kernel(graceful_step, poses, goals, (self._phase,), self._params,
                          self._floats)  # fmt: skip
        phi_r, phi_l, mode, done, scale, self._phase, r, kappa, want_r, want_l = out
        columns = {"phi_r": want_r, "phi_l": want_l, "r": r, "kappa": kappa}
        return command(phi_r, phi_l, self.setup.robot, mode, done, scale, columns)
