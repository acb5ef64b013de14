"""The lecture's pose control system as a :class:`~posectl.control.contract.Controller`
for N robots, composed of the handout's parts:

    pose error -> tolerance (regime) -> goal check -> pose control law
               -> velocity generator -> velocity normalization -> wheel speeds

Each part is its own small object over elementwise kernels (:mod:`posectl.kernels`),
so that one can be swapped (another tolerance policy, the other formulation, an
object of one's own) without touching the rest. A single run is N = 1.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..robot import DiffDriveRobot
from .checks import GoalChecker
from .contract import Command, FloatArray
from .generator import InverseKinematicsGenerator, PseudoInverseGenerator, VelocityGenerator
from .law import PoseControlLaw, bearing_direction, pose_error
from .normalize import normalize
from .tolerance import LatchedTolerance, PositionTolerance, SquareTolerance

__all__ = [
    "FORMULATIONS",
    "LECTURE_COLUMNS",
    "LECTURE_CSV",
    "LECTURE_MODES",
    "PROJECTIONS",
    "TOLERANCES",
    "LectureController",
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

_ZERO = np.zeros(())  # 0-d: adding it costs less than adding the float 0.0

LECTURE_MODES = ("translate", "rotate", "reached", "stop")
"""The lecture controller's regimes, indexed by ``Command.mode``: the names in the
``mode`` column of its trace.csv."""

LECTURE_CSV: tuple[tuple[str, str], ...] = (
    ("t", "t"), ("x", "x"), ("y", "y"), ("yaw", "yaw"),
    ("e_x", "e_x"), ("e_y", "e_y"), ("e_yaw", "e_yaw"), ("theta", "theta"),
    ("xc_dot", "xc_dot"), ("yc_dot", "yc_dot"), ("yawc_dot", "yawc_dot"),
    ("v", "v_gen"), ("omega", "omega_gen"),  # the generator's v, omega (before normalization)
    ("phi_r", "phi_r"), ("phi_l", "phi_l"), ("phi_r_n", "phi_r_n"), ("phi_l_n", "phi_l_n"),
    ("mode", "mode"),
)  # fmt: skip
"""The lecture's ``trace.csv`` layout, (CSV header, trace column) in order, as it has
always been written; the backend's columns follow. Its ``v``/``omega`` are the velocity
generator's (the trace's ``v_gen``/``omega_gen``), not the sent ones: those are the
forward kinematics of ``phi_r_n``/``phi_l_n`` (``posectl.record.trace.Trace.sent_velocity``)."""


LECTURE_COLUMNS = (
    "theta",  # bearing to the goal, rad
    "xc_dot", "yc_dot", "yawc_dot",  # pose control output: m/s, m/s, rad/s
    "v_gen", "omega_gen",  # body velocity from the generator (before normalization)
    "phi_r", "phi_l",  # wheel speeds before normalization, rad/s
)  # fmt: skip
"""The lecture controller's own trace columns (``Command.columns``)."""


class LectureController:
    """The lecture's pose control system for N robots (a ``Controller``).

    Parameters
    ----------
    robot : DiffDriveRobot
        R and L of the generator and of the sent (v, omega).
    law : PoseControlLaw
        The gains K1, K2, K3.
    tolerance : PositionTolerance
        The regime decision (:class:`SquareTolerance`, :class:`LatchedTolerance`, or
        one's own).
    generator : VelocityGenerator
        Formulation 1 or 2 (or one's own).
    goal_check : GoalChecker
        The heading tolerance that ends a run.
    phi_norm : float or ndarray
        Wheel speed limit of the normalization, rad/s.
    projection : str
        ``bearing`` or ``heading`` (see :data:`PROJECTIONS`).

    :meth:`from_settings` builds one from gains and names, as the configuration
    gives them.

    Its trace file keeps the lecture's ``trace.csv`` layout (:attr:`csv_layout`,
    :data:`LECTURE_CSV`): there ``v`` and ``omega`` are the
    generator's (before normalization), i.e. the columns ``v_gen``/``omega_gen``.
    """

    name: str = "lecture"
    modes: tuple[str, ...] = LECTURE_MODES
    columns: tuple[str, ...] = LECTURE_COLUMNS
    kept_when_stopped: tuple[str, ...] = ("theta",)
    """Columns a stop row keeps (the loop zeroes the others: nothing is commanded)."""
    csv_layout = LECTURE_CSV

    def __init__(
        self,
        robot: DiffDriveRobot,
        *,
        law: PoseControlLaw,
        tolerance: PositionTolerance,
        generator: VelocityGenerator,
        goal_check: GoalChecker,
        phi_norm: Any,
        projection: str = "bearing",
    ) -> None:
        if projection not in PROJECTIONS:
            raise ValueError(f"projection {projection!r}: expected one of {list(PROJECTIONS)}")
        self.robot = robot
        self.law = law
        self.tolerance = tolerance
        self.generator = generator
        self.goal_check = goal_check
        self.phi_norm = np.asarray(phi_norm, dtype=float)  # (N,) or 0-d: cheap to broadcast
        self.projection = projection
        self._heading = projection == "heading"
        # Forward kinematics of the sent wheels, as 0-d arrays (cheap to combine).
        self._half_r = np.asarray(robot.wheel_radius / 2.0)
        self._spin = np.asarray(robot.wheel_radius / (2.0 * robot.half_track))
        self._inside = np.zeros(1, dtype=bool)
        empty = np.zeros(0)
        self._goals: tuple[FloatArray, ...] = (empty, empty, empty, empty)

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
        tolerance: str | PositionTolerance = "latched",
        hysteresis: Any = 0.0,
    ) -> LectureController:
        """The controller of gains (1/s), tolerances (m, rad), phi_norm (rad/s) and the
        parts by name (or as objects)."""
        # Settings as arrays (0-d for one value for all robots, or (N,)): numpy combines
        # an array with an array faster than with a Python float.
        k1, k2, k3, e_tol, yaw_tol, hysteresis = (
            np.asarray(value, dtype=float) for value in (k1, k2, k3, e_tol, yaw_tol, hysteresis)
        )
        generator: VelocityGenerator
        if isinstance(formulation, str):
            if formulation not in FORMULATIONS:
                raise ValueError(
                    f"formulation {formulation!r}: expected one of {list(FORMULATIONS)}"
                )
            generator = FORMULATIONS[formulation](robot)
        else:
            generator = formulation
        region: PositionTolerance
        if isinstance(tolerance, str):
            if tolerance not in TOLERANCES:
                raise ValueError(f"tolerance {tolerance!r}: expected one of {list(TOLERANCES)}")
            region = (
                LatchedTolerance(e_tol, hysteresis)
                if tolerance == "latched"
                else SquareTolerance(e_tol)
            )
        else:
            region = tolerance
        return cls(
            robot,
            law=PoseControlLaw(k1, k2, k3),
            tolerance=region,
            generator=generator,
            goal_check=GoalChecker(yaw_tol),
            phi_norm=phi_norm,
            projection=projection,
        )

    def reset(self, goals: FloatArray) -> None:
        """Start N = len(goals) runs: no robot has entered its tolerance yet."""
        self._inside = np.zeros(len(goals), dtype=bool)
        self._goals = (goals, goals[:, 0], goals[:, 1], goals[:, 2])

    def _goal_columns(self, goals: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        if goals is not self._goals[0]:  # not the reset's: take its columns afresh
            self._goals = (goals, goals[:, 0], goals[:, 1], goals[:, 2])
        return self._goals[1], self._goals[2], self._goals[3]

    def step(self, poses: FloatArray, goals: FloatArray) -> Command:
        """One control step of the chain for robots at ``poses`` (N, 3) to ``goals``."""
        x, y, yaw = poses[:, 0], poses[:, 1], poses[:, 2]
        e_x, e_y, e_yaw, theta = pose_error(x, y, yaw, *self._goal_columns(goals))
        inside = self.tolerance.inside(e_x, e_y, self._inside)
        self._inside = inside
        reached = self.goal_check.reached(e_yaw, inside)
        xc_dot, yc_dot, yawc_dot = self.law(e_x, e_y, e_yaw, theta, yaw, inside)
        if self._heading:
            cos_a, sin_a = np.cos(yaw), np.sin(yaw)
        else:
            cos_a, sin_a = bearing_direction(e_x, e_y)
        phi_r, phi_l, v_gen, omega_gen = self.generator(xc_dot, yc_dot, yawc_dot, cos_a, sin_a)
        phi_rn, phi_ln, factor = normalize(phi_r, phi_l, self.phi_norm)
        # A robot that reached its goal is commanded nothing (x * 1 + 0 is x, x * 0 + 0
        # is +0.0: exact); the loop ends its run and records that last row with every
        # rate zero (theta kept).
        moving = ~reached
        wheels = np.empty((len(poses), 2))
        wheels[:, 0] = phi_rn * moving + _ZERO
        wheels[:, 1] = phi_ln * moving + _ZERO
        phi_rn, phi_ln = wheels[:, 0], wheels[:, 1]
        return Command(
            wheels=wheels,
            v=self._half_r * (phi_rn + phi_ln),
            omega=self._spin * (phi_rn - phi_ln),
            mode=inside.astype(np.int8) + reached,  # translate 0, rotate 1, reached 2
            done=reached,
            time_scale=factor,
            columns={
                "theta": theta,
                "xc_dot": xc_dot,
                "yc_dot": yc_dot,
                "yawc_dot": yawc_dot,
                "v_gen": v_gen,
                "omega_gen": omega_gen,
                "phi_r": phi_r,
                "phi_l": phi_l,
            },
        )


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
    if projection == "bearing" and k_max >= math.pi / 2:
        warnings.append(
            f"max(k1, k2) = {k_max:g} >= pi/2 ~ 1.571: with the literal bearing projection the "
            "robot orbits the goal or runs away (alpha' = -alpha + K sin alpha has no stable "
            "approach); use gains below 1 or --projection heading"
        )
    elif projection == "bearing" and k_max >= 1.0:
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
