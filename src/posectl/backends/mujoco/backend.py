"""The MuJoCo backend: the P3DX model stepped by MuJoCo's physics.

The model (``p3dx.xml``, shipped with the package) holds what never changes in a
run; one ``MjData`` holds the state. A control step sets the two wheel servos'
target speeds and advances the physics by ``dt / physics_dt`` steps of
``physics_dt`` each, so that control runs once per simulation step, as in
CoppeliaSim, paced by the stepping and never by the wall clock.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from ...errors import ConfigError
from ...geometry import Pose
from ...robot import DiffDriveRobot
from ..base import SingleRobotBackend
from ..kinematic import integrate_arc

__all__ = [
    "LOCALIZATIONS",
    "MODEL_FILE",
    "ModelFacts",
    "MujocoBackend",
    "check_robot",
    "control_substeps",
    "load_model",
    "model_xml",
    "shift_free_joint",
]

MODEL_FILE = "p3dx.xml"
"""The MJCF file of the Pioneer P3DX, a resource of this package."""

LOCALIZATIONS = ("truth", "odometry")
"""``truth``: the chassis body's pose; ``odometry``: dead reckoning from the wheel
joint angles, started at the true start pose."""

_SETTLE_TIME = 0.25
"""Seconds the robot stands still after a reset so that its contacts find their
equilibrium (the tyres sink a fraction of a millimetre) before time 0."""


def control_substeps(dt: float, physics_dt: float) -> int:
    """Physics steps per control period: ``dt / physics_dt``, which must be whole.

    Raises
    ------
    ValueError
        When ``dt`` (s) is not a whole multiple of ``physics_dt`` (s).
    """
    substeps = round(dt / physics_dt)
    if substeps < 1 or abs(substeps * physics_dt - dt) > 1e-9 * dt:
        raise ValueError(f"dt = {dt:g} s is not a whole multiple of physics_dt = {physics_dt:g} s")
    return substeps


def model_xml() -> str:
    """The MJCF text of the shipped P3DX model."""
    return resources.files(__package__).joinpath(MODEL_FILE).read_text(encoding="utf-8")


def load_model(physics_dt: float, xml: str | None = None) -> mujoco.MjModel:
    """The P3DX model (``xml``, or the shipped one) with its physics step set to
    ``physics_dt`` seconds."""
    model = mujoco.MjModel.from_xml_string(model_xml() if xml is None else xml)
    model.opt.timestep = physics_dt
    return model


@dataclass(frozen=True, slots=True)
class ModelFacts:
    """What the controller and the summary need to know about the model, read from it.

    Attributes
    ----------
    mass : float
        Total mass, kg.
    wheel_radius : float
        R: radius of the driven tyres, metres.
    half_track : float
        L: half the distance between the two driven wheels' centres, metres.
    max_wheel_speed : float
        Upper end of the wheel servos' target range, rad/s.
    max_wheel_torque : float
        The wheel servos' torque limit, N m.
    max_wheel_accel : float
        The wheels' acceleration at that torque when the robot speeds up straight,
        rad/s^2: tau / (m R^2 / 2 + I), with I a wheel's moment about its axle plus its
        armature (damping, the caster and rolling friction make the measured figure
        about 5 % lower: 23.5 rad/s^2 against 24.65 with the shipped model).
    """

    mass: float
    wheel_radius: float
    half_track: float
    max_wheel_speed: float
    max_wheel_torque: float
    max_wheel_accel: float

    @classmethod
    def of(cls, model: mujoco.MjModel) -> ModelFacts:
        """Measure ``model`` (compiled): masses, tyre size, wheel positions, actuators."""
        right = model.body("right_wheel").pos
        left = model.body("left_wheel").pos
        mass = float(mujoco.mj_getTotalmass(model))
        radius = float(model.geom("right_tyre").size[0])
        torque = float(model.actuator("right_motor").forcerange[1])
        # A tyre's largest principal moment is the one about its axle.
        axle = float(np.max(model.body("right_wheel").inertia))
        axle += float(model.dof_armature[model.joint("right_wheel").dofadr[0]])
        return cls(
            mass=mass,
            wheel_radius=radius,
            half_track=float(np.linalg.norm(left - right)) / 2.0,
            max_wheel_speed=float(model.actuator("right_motor").ctrlrange[1]),
            max_wheel_torque=torque,
            max_wheel_accel=torque / (mass * radius * radius / 2.0 + axle),
        )


def yaw_sine_cosine(w: Any, x: Any, y: Any, z: Any) -> tuple[Any, Any]:
    """The two arguments of ``atan2`` whose angle is the yaw of the unit quaternion
    (w, x, y, z): floats or arrays (the same operations, so the same bits, in a single
    run and in a batch)."""
    return 2.0 * (x * y + w * z), 1.0 - 2.0 * (y * y + z * z)


def roll_sine_cosine(w: Any, x: Any, y: Any, z: Any) -> tuple[Any, Any]:
    """The two arguments of ``atan2`` whose angle is the roll of the unit quaternion
    (w, x, y, z): floats or arrays, as :func:`yaw_sine_cosine`."""
    return 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)


def pitch_sine(w: Any, x: Any, y: Any, z: Any) -> Any:
    """The sine of the pitch of the unit quaternion (w, x, y, z), before clipping to
    [-1, 1]: floats or arrays, as :func:`yaw_sine_cosine`."""
    return 2.0 * (w * y - x * z)


def shift_free_joint(qpos: NDArray[np.float64], dx: float, dy: float, dyaw: float) -> None:
    """Move a free joint's 7 coordinates (x, y, z, quaternion; a view, changed in place)
    by (dx, dy) metres and turn it by ``dyaw`` radians about the world's z axis,
    keeping its height and tilt: how a settled robot is put back at its start."""
    qpos[0] += dx
    qpos[1] += dy
    turn = np.zeros(4)
    mujoco.mju_axisAngle2Quat(turn, np.array([0.0, 0.0, 1.0]), dyaw)
    turned = np.zeros(4)
    mujoco.mju_mulQuat(turned, turn, qpos[3:7].copy())
    qpos[3:7] = turned


def _attitude(quat: Sequence[float]) -> tuple[float, float, float]:
    """Yaw, pitch and roll (rad, Z-Y-X Euler angles) of a unit quaternion (w, x, y, z).

    Yaw is the heading of the body's x axis projected on the floor, so a few
    degrees of roll or pitch do not disturb it.
    """
    w, x, y, z = (float(q) for q in quat)
    yaw = math.atan2(*yaw_sine_cosine(w, x, y, z))
    pitch = math.asin(max(-1.0, min(1.0, pitch_sine(w, x, y, z))))
    roll = math.atan2(*roll_sine_cosine(w, x, y, z))
    return yaw, pitch, roll


class MujocoBackend(SingleRobotBackend):
    """A Pioneer P3DX simulated by MuJoCo: motors with torque limits, a swivel caster,
    friction, a robot that takes time to speed up and to turn.

    Parameters
    ----------
    dt : float
        Control period, seconds; a whole multiple of ``physics_dt``.
    physics_dt : float
        Physics step, seconds.
    localization : str
        ``truth`` (the chassis body's pose) or ``odometry`` (dead reckoning from the
        wheel joint angles); see :data:`LOCALIZATIONS`.
    max_wheel_speed : float or None
        The motors' speed limit, rad/s (target speeds are clipped to it); None keeps
        the model's.
    xml : str or None
        MJCF text of a variant of the model to simulate instead of the shipped one
        (it must keep the shipped model's names: ``chassis``, ``right_wheel``,
        ``left_wheel``, ``right_tyre``, ``right_motor``, ``left_motor``).

    Attributes
    ----------
    facts : ModelFacts
        The model's mass, R, L and motor limits, measured from it.
    xml : str
        The MJCF text of the model simulated.
    """

    name = "mujoco"

    def __init__(
        self,
        dt: float = 0.05,
        physics_dt: float = 0.005,
        localization: str = "truth",
        max_wheel_speed: float | None = None,
        xml: str | None = None,
    ) -> None:
        if localization not in LOCALIZATIONS:
            raise ValueError(f"localization {localization!r}: expected one of {LOCALIZATIONS}")
        self.dt = dt
        self.physics_dt = physics_dt
        self.substeps = control_substeps(dt, physics_dt)
        self.localization = localization
        self.xml = model_xml() if xml is None else xml
        self.model = load_model(physics_dt, self.xml)
        self._shipped = xml is None
        if max_wheel_speed is not None:
            self.model.actuator_ctrlrange[:] = (-max_wheel_speed, max_wheel_speed)
        self.facts = ModelFacts.of(self.model)
        self.wheel_accel_limit_rad_s2 = self.facts.max_wheel_accel
        # The servos ramp the wheel speed through the period, at most at that limit.
        self.response_lag_s = 0.5 * dt
        self.robot = DiffDriveRobot(
            "Pioneer P3DX (MuJoCo model)",
            self.facts.wheel_radius,
            self.facts.half_track,
            self.facts.max_wheel_speed,
        )
        self.data = mujoco.MjData(self.model)
        self._free_qpos = int(self.model.joint("chassis").qposadr[0])
        self._wheel_qpos = tuple(
            int(self.model.joint(name).qposadr[0]) for name in ("right_wheel", "left_wheel")
        )
        self._wheel_dof = tuple(
            int(self.model.joint(name).dofadr[0]) for name in ("right_wheel", "left_wheel")
        )
        self._steps = 0
        self._odometry = Pose(0.0, 0.0, 0.0)
        self._last_angles = (0.0, 0.0)
        self._closed = False
        self._extra_names = tuple(self.extra_values())
        self._measure()

    def reset_pose(self, start: Pose | None) -> Pose:
        where = self.ground_truth_pose() if start is None else start
        data, model = self.data, self.model
        mujoco.mj_resetData(model, data)
        self._place(where.x, where.y, self.facts.wheel_radius, where.yaw)
        mujoco.mj_forward(model, data)
        mujoco.mj_step(model, data, nstep=max(1, round(_SETTLE_TIME / self.physics_dt)))
        # Settling moves the robot a fraction of a millimetre; put it back so the run
        # starts exactly at ``start``, keeping the height and tilt it settled to.
        settled = self.ground_truth_pose()
        shift_free_joint(data.qpos[self._free_qpos : self._free_qpos + 7],
                         where.x - settled.x, where.y - settled.y,
                         where.yaw - settled.yaw)  # fmt: skip
        data.qvel[:] = 0.0
        data.ctrl[:] = 0.0
        data.time = 0.0
        mujoco.mj_forward(model, data)
        self._steps = 0
        self._odometry = self.ground_truth_pose()
        self._last_angles = self._wheel_angles()
        self._measure()
        return self.localize_pose()

    def _place(self, x: float, y: float, z: float, yaw: float) -> None:
        """Put the chassis at (x, y, z) m, level, heading ``yaw`` rad."""
        qpos = self.data.qpos[self._free_qpos : self._free_qpos + 7]
        qpos[:3] = (x, y, z)
        qpos[3:7] = (math.cos(yaw / 2.0), 0.0, 0.0, math.sin(yaw / 2.0))

    def _wheel_angles(self) -> tuple[float, float]:
        right, left = self._wheel_qpos
        return float(self.data.qpos[right]), float(self.data.qpos[left])

    def localize_pose(self) -> Pose:
        return self._odometry if self.localization == "odometry" else self.ground_truth_pose()

    def ground_truth_pose(self) -> Pose:
        # The free joint's coordinates, not xpos/xmat: after mj_step those still
        # describe the state before the last integration, one physics step stale.
        qpos = self.data.qpos[self._free_qpos : self._free_qpos + 7]
        yaw, _, _ = _attitude(qpos[3:7])
        return Pose(float(qpos[0]), float(qpos[1]), yaw)

    def command_wheels(self, phi_r: float, phi_l: float) -> None:
        if self._closed:
            return
        # MuJoCo clips the targets to the actuators' ctrlrange (the motors' limit).
        self.data.ctrl[:] = (phi_r, phi_l)

    def step(self) -> None:
        mujoco.mj_step(self.model, self.data, nstep=self.substeps)
        self._steps += 1
        if self.localization == "odometry":
            self._dead_reckon()
        self._measure()

    def _measure(self) -> None:
        """Read the step's pose and extras once, as the arrays the loop asks for (the
        control loop reads each of them once per step; the pose-valued methods read
        the simulator afresh)."""
        data = self.data
        # One read of each MjData array (each access builds a view).
        x, y, z, *quat = data.qpos[self._free_qpos : self._free_qpos + 7].tolist()
        yaw, pitch, roll = _attitude(quat)
        qvel, force = data.qvel, data.actuator_force
        right, left = self._wheel_dof
        values = [x, y, yaw, qvel[right], qvel[left], force[0], force[1], z, roll, pitch]
        if self.localization == "odometry":
            self._seen_row = self._odometry.as_row()
            values += [x, y, yaw]
        block = np.array(values)
        self._truth_row = block[None, :3]  # (1, 3)
        if self.localization == "truth":
            self._seen_row = self._truth_row
        column = block[3:, None]
        self._extras = {name: column[index] for index, name in enumerate(self._extra_names)}

    def localize(self) -> NDArray[np.float64]:
        return self._seen_row

    def ground_truth(self) -> NDArray[np.float64]:
        return self._truth_row

    def extras(self) -> Mapping[str, NDArray[np.float64]]:
        return self._extras

    def command(self, wheels: NDArray[np.float64]) -> None:
        if wheels.shape != (1, 2):
            super().command(wheels)  # the one-robot check and its error
        elif not self._closed:
            # MuJoCo clips the targets to the actuators' ctrlrange (the motors' limit).
            self.data.ctrl[:] = wheels[0]

    def _dead_reckon(self) -> None:
        """Advance the odometry pose by the wheel rotations of the last control period.

        As a robot's encoders would be read once per control step: the wheel angle
        increments are taken as constant speeds over the period, an exact arc.
        """
        (right, left), (right_before, left_before) = self._wheel_angles(), self._last_angles
        self._last_angles = (right, left)
        turned_r, turned_l = right - right_before, left - left_before
        v, omega = self.robot.forward(turned_r / self.dt, turned_l / self.dt)
        self._odometry = integrate_arc(self._odometry, v, omega, self.dt)

    @property
    def time(self) -> float:
        return self._steps * self.dt

    def extra_values(self) -> Mapping[str, float]:
        data = self.data
        right, left = self._wheel_dof
        chassis = data.qpos[self._free_qpos : self._free_qpos + 7]
        _, pitch, roll = _attitude(chassis[3:7])
        columns = {
            "phi_r_meas": float(data.qvel[right]),
            "phi_l_meas": float(data.qvel[left]),
            "tau_r": float(data.actuator_force[0]),
            "tau_l": float(data.actuator_force[1]),
            "z": float(chassis[2]),
            "roll": roll,
            "pitch": pitch,
        }
        if self.localization == "odometry":
            truth = self.ground_truth_pose()
            columns.update(x_true=truth.x, y_true=truth.y, yaw_true=truth.yaw)
        return columns

    def info(self) -> dict[str, Any]:
        facts = self.facts
        return {
            "dt_s": self.dt,
            "physics_dt_s": self.physics_dt,
            "substeps": self.substeps,
            "localization": self.localization,
            "model": {
                "file": MODEL_FILE if self._shipped else "(custom MJCF)",
                "mass_kg": facts.mass,
                "wheel_radius_m": facts.wheel_radius,
                "half_track_m": facts.half_track,
                "max_wheel_speed_rad_s": facts.max_wheel_speed,
                "max_wheel_torque_Nm": facts.max_wheel_torque,
                "max_wheel_accel_rad_s2": facts.max_wheel_accel,
            },
            "mujoco_version": mujoco.__version__,
        }

    def close(self) -> None:
        self.stop()
        self._closed = True


def check_robot(backend: MujocoBackend, wheel_radius: float, half_track: float) -> None:
    """Refuse a ``[robot]`` description whose R or L differ from the model's."""
    facts = backend.facts
    for key, asked, modelled in (
        ("wheel_radius", wheel_radius, facts.wheel_radius),
        ("half_track", half_track, facts.half_track),
    ):
        if not math.isclose(asked, modelled, rel_tol=1e-9, abs_tol=1e-12):
            raise ConfigError(
                f"[robot] {key} = {asked:g} m: the MuJoCo model's is {modelled:g} m; "
                "the MuJoCo backend drives its P3DX model, [robot] applies to the kinematic backend"
            )
