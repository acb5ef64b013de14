"""The lecture's pose control system, composed once of the handout's parts:

    pose error -> tolerance (regime) -> goal check -> pose control law
               -> velocity generator -> velocity normalization -> wheel speeds

:func:`lecture_step` is that chain as one elementwise kernel (:mod:`posectl.kernels`)
over the parts' own kernels (:mod:`~posectl.control.law`,
:mod:`~posectl.control.tolerance`, :mod:`~posectl.control.checks`,
:mod:`~posectl.control.generator`, :mod:`~posectl.control.normalize`); the parts are
chosen by flags (formulation, projection, tolerance policy), the same for every robot
of a batch. :class:`LectureController` runs it on arrays of N robots (a single run is
N = 1) and the compiled executor calls it per robot (:data:`LECTURE_FORM`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..kernels import jitable
from ..record.trace import CLASSIC_CSV, CLASSIC_MODES
from ..robot import DiffDriveRobot, twist_of
from .checks import goal_reached
from .common import ControlSetup
from .contract import (
    Command,
    ControllerBase,
    CsvLayout,
    FloatArray,
    KernelForm,
    floats_of,
    step_kernel,
)
from .generator import (
    InverseKinematicsGenerator,
    PseudoInverseGenerator,
    VelocityGenerator,
    ik_wheels,
    pinv_wheels,
)
from .law import bearing_direction, pose_control, pose_error
from .normalize import normalize
from .tolerance import LatchedTolerance, SquareTolerance, latched_inside, square_inside

__all__ = [
    "FORMULATIONS",
    "LECTURE_COLUMNS",
    "LECTURE_CSV",
    "LECTURE_FORM",
    "LECTURE_MODES",
    "LECTURE_PARAMS",
    "ORBIT_K",
    "PROJECTIONS",
    "SPIRAL_K",
    "TOLERANCES",
    "LectureController",
    "LectureGains",
    "lecture_params",
    "lecture_step",
    "lecture_warnings",
    "stability_warnings",
]

FORMULATIONS: dict[str, type[PseudoInverseGenerator] | type[InverseKinematicsGenerator]] = {
    "pinv": PseudoInverseGenerator,
    "ik": InverseKinematicsGenerator,
}
"""The handout's two velocity generators by name: ``pinv`` (formulation 1, 3x2
pseudo-inverse straight to wheel speeds), ``ik`` (formulation 2, (v, omega) then
inverse kinematics)."""

PROJECTIONS = ("bearing", "heading")
"""``bearing``: the matrices use theta, the bearing to the goal (the handout, literal);
``heading``: they use the robot's own heading."""

TOLERANCES = ("latched", "square")
"""``square``: the handout's square, decided afresh each step (literal); ``latched``:
stay in the rotate regime once inside, until the error leaves a hysteresis band."""

LECTURE_COLUMNS = (
    "theta",  # bearing to the goal, rad
    "xc_dot", "yc_dot", "yawc_dot",  # pose control output: m/s, m/s, rad/s
    "v_gen", "omega_gen",  # body velocity from the generator (before normalization)
    "phi_r", "phi_l",  # wheel speeds before normalization, rad/s
)  # fmt: skip
"""The lecture controller's own trace columns (``Command.columns``)."""

LECTURE_MODES = CLASSIC_MODES
"""The lecture controller's regimes, indexed by ``Command.mode``: the names in the
``mode`` column of its trace.csv (the classic file's, :mod:`posectl.record.trace`)."""

LECTURE_CSV = CLASSIC_CSV
"""The lecture's ``trace.csv`` layout: the classic one posectl has always written
(:data:`posectl.record.trace.CLASSIC_CSV`). Its ``v``/``omega`` are the velocity
generator's (the trace's ``v_gen``/``omega_gen``), not the sent ones: those are the
forward kinematics of ``phi_r_n``/``phi_l_n`` (``posectl.record.trace.Trace.sent_velocity``)."""


LECTURE_PARAMS = (
    "k1", "k2", "k3", "e_tol", "hysteresis", "yaw_tol_rad", "phi_norm",
    "wheel_radius", "half_track", "pinv", "heading", "latched",
)  # fmt: skip
""":func:`lecture_step`'s parameters after its state, in order (:func:`lecture_params`);
the last three are flags (1.0 or 0.0), the same for every robot of a batch:
formulation 1, the heading projection, the latched tolerance."""


@jitable(inline=True)
def lecture_step(
    x: Any, y: Any, yaw: Any, gx: Any, gy: Any, gyaw: Any, inside_before: Any,
    k1: Any, k2: Any, k3: Any, e_tol: Any, hysteresis: Any, yaw_tol: Any, phi_norm: Any,
    wheel_radius: Any, half_track: Any, pinv: Any, heading: Any, latched: Any,
) -> tuple[Any, ...]:  # fmt: skip
    """One step of the lecture's chain for robots at (x, y, yaw) driving to (gx, gy, gyaw).

    ``inside_before`` (1.0 or 0.0) is the tolerance's state; the flags ``pinv``,
    ``heading`` and ``latched`` choose the parts, the same for every robot of a call
    (:attr:`KernelForm.compiled`): only the chosen part is computed, in NumPy as in the
    compiled executor. Returns (phi_rn, phi_ln rad/s (zero once reached), mode, reached,
    factor, inside (the new state), and the columns theta, xc_dot, yc_dot, yawc_dot,
    v_gen, omega_gen, phi_r, phi_l of :data:`LECTURE_COLUMNS`).
    """
    e_x, e_y, e_yaw, theta = pose_error(x, y, yaw, gx, gy, gyaw)
    if latched > 0.5:
        inside = latched_inside(e_x, e_y, inside_before > 0.5, e_tol, hysteresis)
    else:
        inside = square_inside(e_x, e_y, e_tol)
    reached = goal_reached(e_yaw, inside, yaw_tol)
    xc_dot, yc_dot, yawc_dot = pose_control(e_x, e_y, e_yaw, theta, yaw, inside, k1, k2, k3)
    if heading > 0.5:
        cos_a, sin_a = np.cos(yaw), np.sin(yaw)
    else:
        cos_a, sin_a = bearing_direction(e_x, e_y)
    if pinv > 0.5:
        phi_r, phi_l, v_gen, omega_gen = pinv_wheels(
            xc_dot, yc_dot, yawc_dot, cos_a, sin_a, wheel_radius, half_track
        )
    else:
        phi_r, phi_l, v_gen, omega_gen = ik_wheels(
            xc_dot, yc_dot, yawc_dot, cos_a, sin_a, wheel_radius, half_track
        )
    phi_rn, phi_ln, factor = normalize(phi_r, phi_l, phi_norm)
    # translate 0, rotate 1, reached 2 (reached implies inside: goal_reached)
    mode = 1 * inside + 1 * reached
    # A robot that reached its goal is commanded nothing (x * 1 + 0 is x, x * 0 + 0 is
    # +0.0: exact).
    moving = ~reached
    return (
        phi_rn * moving + 0.0, phi_ln * moving + 0.0, mode, reached, factor,
        inside * 1.0,
        theta, xc_dot, yc_dot, yawc_dot, v_gen, omega_gen, phi_r, phi_l,
    )  # fmt: skip


LECTURE_FORM = KernelForm(
    lecture_step, state=(0.0,), params=LECTURE_PARAMS, extra=len(LECTURE_COLUMNS),
    modes=LECTURE_MODES, paused_modes=("rotate",), compiled=("pinv", "heading", "latched"),
)  # fmt: skip
"""The lecture law as an executor calls it."""


@dataclass(frozen=True)
class LectureGains:
    """The lecture law's own settings (the ``[control]`` section's: K1, K2, K3 in 1/s,
    phi_norm in rad/s, the parts by name, the hysteresis in m); each number a float or
    an array of shape (N,), one per robot. e_tol and yaw_tol are the run's
    (:class:`~posectl.control.common.ControlSetup`)."""

    k1: Any = 0.5
    k2: Any = 0.5
    k3: Any = 1.5
    phi_norm: Any = 10.0
    formulation: str = "pinv"
    projection: str = "bearing"
    tolerance: str = "latched"
    hysteresis: Any = 0.01

    def __post_init__(self) -> None:
        for name, allowed in (
            ("formulation", tuple(FORMULATIONS)),
            ("projection", PROJECTIONS),
            ("tolerance", TOLERANCES),
        ):
            value = getattr(self, name)
            if value not in allowed:
                raise ValueError(f"{name} {value!r}: expected one of {list(allowed)}")

    @property
    def bearing_k(self) -> Any:
        """K = max(K1, K2) where the literal law's stability analysis applies (the
        bearing projection, :func:`stability_warnings`), else None."""
        return max(self.k1, self.k2) if self.projection == "bearing" else None


def lecture_params(setup: ControlSetup, gains: LectureGains) -> tuple[Any, ...]:
    """The values of :data:`LECTURE_PARAMS` for ``setup`` and ``gains`` (the controller's
    and the compiled executor's one source); floats, or arrays of shape (N,)."""
    return (
        gains.k1, gains.k2, gains.k3, setup.e_tol_m, gains.hysteresis, setup.yaw_tol_rad,
        gains.phi_norm, setup.robot.wheel_radius, setup.robot.half_track,
        float(gains.formulation == "pinv"), float(gains.projection == "heading"),
        float(gains.tolerance == "latched"),
    )  # fmt: skip


class LectureController(ControllerBase):
    """The lecture's pose control system for N robots (a ``Controller``): it runs
    :func:`lecture_step` on arrays.

    Parameters
    ----------
    setup : ControlSetup
        R and L (the generator's, and the sent (v, omega)'s), e_tol (m) and yaw_tol
        (rad), floats or arrays of shape (N,).
    gains : LectureGains
        K1, K2, K3, phi_norm, the parts and the hysteresis.

    :meth:`from_settings` builds one from gains and names (or the parts as objects).
    Its trace file keeps the lecture's ``trace.csv`` layout (:attr:`csv_layout`,
    :data:`LECTURE_CSV`): there ``v`` and ``omega`` are the generator's (before
    normalization), i.e. the columns ``v_gen``/``omega_gen``.
    """

    name: str = "lecture"
    modes: tuple[str, ...] = LECTURE_MODES
    columns: tuple[str, ...] = LECTURE_COLUMNS
    paused_modes: tuple[str, ...] = LECTURE_FORM.paused_modes
    kept_when_stopped: tuple[str, ...] = ("theta",)
    """Columns a stop row keeps (the loop zeroes the others: nothing is commanded)."""
    csv_layout: CsvLayout | None = LECTURE_CSV

    def __init__(self, setup: ControlSetup, gains: LectureGains | None = None) -> None:
        self.setup = setup
        self.gains = gains or LectureGains()
        robot = setup.robot
        # Numbers as arrays (0-d for one value for all robots, or (N,)): numpy combines
        # an array with an array faster than with a Python float; the flags stay floats.
        params = lecture_params(setup, self.gains)
        self._params = tuple(np.asarray(value, dtype=float) for value in params[:-3])
        self._params += params[-3:]
        self._floats = floats_of(params)  # a single run's (step_kernel)
        # Forward kinematics of the sent wheels, as 0-d arrays (cheap to combine).
        self._half_r = np.asarray(robot.wheel_radius / 2.0)
        self._spin = np.asarray(robot.wheel_radius / (2.0 * robot.half_track))
        self._inside: Any = np.zeros(1)

    @classmethod
    def from_settings(
        cls,
        robot: DiffDriveRobot,
        *,
        k1: Any,
        k2: Any,
        k3: Any,
        e_tol: Any,
        yaw_tol: Any,
        phi_norm: Any,
        formulation: str | VelocityGenerator = "pinv",
        projection: str = "bearing",
        tolerance: str | SquareTolerance | LatchedTolerance = "latched",
        hysteresis: Any = 0.0,
    ) -> LectureController:
        """The controller of gains (1/s), tolerances (m, rad), phi_norm (rad/s) and the
        parts by name, or as the parts' objects (a generator of :data:`FORMULATIONS`, a
        :class:`SquareTolerance` or :class:`LatchedTolerance`, whose e_tol and
        hysteresis are then theirs)."""
        if not isinstance(formulation, str):
            formulation = formulation.name
        policy = tolerance if isinstance(tolerance, str) else ""
        if isinstance(tolerance, SquareTolerance):
            policy, e_tol = "square", tolerance.e_tol
        elif isinstance(tolerance, LatchedTolerance):
            policy, e_tol, hysteresis = "latched", tolerance.e_tol, tolerance.hysteresis
        gains = LectureGains(k1, k2, k3, phi_norm, formulation, projection, policy, hysteresis)
        return cls(ControlSetup(robot, e_tol_m=e_tol, yaw_tol_rad=yaw_tol), gains)

    def reset(self, goals: FloatArray) -> None:
        """Start N = len(goals) runs: no robot has entered its tolerance yet."""
        self._inside = np.zeros(len(goals))

    def step(self, poses: FloatArray, goals: FloatArray) -> Command:
        """One control step of the chain for robots at ``poses`` (N, 3) to ``goals``."""
        if np.shape(self._inside) != (len(poses),):
            self.reset(goals)
        out = step_kernel(lecture_step, poses, goals, (self._inside,), self._params,
                          self._floats)  # fmt: skip
        phi_rn, phi_ln, mode, reached, factor, self._inside = out[:6]
        wheels = np.empty((len(poses), 2))
        wheels[:, 0], wheels[:, 1] = phi_rn, phi_ln
        v, omega = twist_of(wheels[:, 0], wheels[:, 1], self._half_r, self._spin)
        return Command(
            wheels=wheels,
            v=v,
            omega=omega,
            mode=np.asarray(mode, dtype=np.int8),
            done=np.asarray(reached, dtype=bool),
            time_scale=factor,
            columns=dict(zip(LECTURE_COLUMNS, out[6:], strict=True)),
        )


SPIRAL_K = 1.0
"""K = max(K1, K2) from which the literal law's straight approach is unstable (it spirals
in): :func:`stability_warnings`, and the sweep's predicted regimes."""

ORBIT_K = math.pi / 2
"""K = max(K1, K2) from which the literal law orbits the goal or runs away."""


def lecture_warnings(gains: LectureGains, setup: ControlSetup) -> list[str]:
    """:func:`stability_warnings` of ``gains`` at the control period ``setup.dt_s``."""
    return stability_warnings(gains.k1, gains.k2, gains.k3, setup.dt_s, gains.projection)


def stability_warnings(k1: float, k2: float, k3: float, dt: float, projection: str) -> list[str]:
    """Why the given gains are outside the law's safe range, one sentence each.

    Outside the tolerance the literal law (``bearing`` projection) gives, in polar
    form, alpha_dot = -alpha + K sin(alpha) with K between K1 and K2 (alpha the
    bearing error): the straight approach is stable only for K < 1, and from
    K = pi/2 on the robot settles on an orbit or runs away; normalization rescales
    time, not the path, so it does not help. The ``heading`` projection converges at
    any positive gain. K3 * dt >= 1 makes every heading step overshoot (``dt`` the
    backend's control period, s).
    """
    warnings = []
    k_max = max(k1, k2)
    if projection == "bearing" and k_max >= ORBIT_K:
        warnings.append(
            f"max(k1, k2) = {k_max:g} >= pi/2 ~ 1.571: with the literal bearing projection the "
            "robot orbits the goal or runs away (alpha' = -alpha + K sin alpha has no stable "
            "approach); use gains below 1 or --projection heading"
        )
    elif projection == "bearing" and k_max >= SPIRAL_K:
        warnings.append(
            f"max(k1, k2) = {k_max:g} >= 1: with the literal bearing projection the straight "
            "approach is unstable (alpha' = -alpha + K sin alpha), the robot spirals in; use "
            "gains below 1 or --projection heading"
        )
    if k3 * dt >= 1.0:
        warnings.append(
            f"k3 * dt = {k3:g} * {dt:g} s = {k3 * dt:g} >= 1: each control step overshoots the "
            "goal heading (oscillation, divergence from 2 on); use k3 < 1/dt"
        )
    return warnings
