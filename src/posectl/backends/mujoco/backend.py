"""The MuJoCo backend: P3DX models stepped by MuJoCo's physics, for N robots.

The model (``p3dx.xml``, shipped with the package) holds what never changes in a run;
the state is the robots' ``MjData``. A control step sets the wheel servos' target
speeds and advances the physics by ``dt / physics_dt`` steps of ``physics_dt`` each,
so that control runs once per simulation step, as in CoppeliaSim, paced by the
stepping and never by the wall clock.

One class, :class:`MujocoBackend`, simulates any number of robots; a single run is a
batch of one.

- **Reset**: each robot is settled in the single model by :func:`settle` (placed level,
  stood still, put back at its start) and its integration state (positions,
  velocities, activations, the solver's warm start, the controls) copied into its slot;
  the settled states are kept per start pose, so that a sweep's grid points, which
  share their cases, settle each start once.
- **Groups**: the robots are stepped in groups of up to :data:`GROUP_ROBOTS`, each group
  one MjData of a model holding that many copies of the robot
  (:func:`~posectl.backends.mujoco.packed.packed_model`; a group of one is a packed
  model of one robot): one ``mj_step`` advances the whole group, and MuJoCo's fixed cost
  per call is shared (docs/mujoco.md).
- **Step**: a control step writes the wheel targets into the slots and advances every
  group by the control decimation, the groups shared out among ``threads`` threads
  (MuJoCo releases the GIL).
- **Retire**: when robots' runs end, the robots still running are packed afresh (their
  states moved with them): full groups, then the rest in groups of 16, 8, 4, 2 and 1,
  so that ended robots are not simulated and only six models are compiled (each once
  per process; each size's MjData made once per backend).

The robots of a group share the solver's iterations, so a robot agrees with its run
alone to about 1e-14 m, not bit for bit (tests/test_mujoco_batch.py); a run alone
agrees with the single model's physics (the backend before packing) as closely
(docs/mujoco.md).
"""

from __future__ import annotations

import math
import os
import threading
from collections import OrderedDict
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor, wait
from dataclasses import dataclass
from importlib import resources
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from ...errors import BackendError, ConfigError
from ...geometry import Pose
from ...robot import DiffDriveRobot, arc_step
from ..base import Backend, as_poses
from .packed import ROBOT_BODY, RobotBlock, packed_model

__all__ = [
    "EXTRAS",
    "GROUP_ROBOTS",
    "LOCALIZATIONS",
    "MODEL_FILE",
    "Group",
    "ModelFacts",
    "MujocoBackend",
    "attitude",
    "check_robot",
    "clear_settled",
    "control_substeps",
    "load_model",
    "model_xml",
    "settle",
    "shift_free_joint",
]

MODEL_FILE = "p3dx.xml"
"""The MJCF file of the Pioneer P3DX, a resource of this package."""

LOCALIZATIONS = ("truth", "odometry")
"""``truth``: the chassis body's pose; ``odometry``: dead reckoning from the wheel
joint angles, started at the true start pose."""

GROUP_ROBOTS = 32
"""Robots in one MuJoCo model at most (above 16 a robot's physics costs no less, but
fewer groups cost less Python; docs/mujoco.md)."""

EXTRAS = ("phi_r_meas", "phi_l_meas", "tau_r", "tau_l", "z", "roll", "pitch")
"""The trace columns the backend measures: the wheels' joint speeds (rad/s), the
motors' torques (N m), the chassis' height (m), roll and pitch (rad); with odometry the
true pose follows (``x_true``, ``y_true``, ``yaw_true``)."""

_SETTLE_TIME = 0.25
"""Seconds the robot stands still after a reset so that its contacts find their
equilibrium (the tyres sink a fraction of a millimetre) before time 0."""

FloatArray = NDArray[np.float64]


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


def attitude(w: float, x: float, y: float, z: float) -> tuple[float, float, float]:
    """Yaw, pitch and roll (rad, Z-Y-X Euler angles) of the unit quaternion (w, x, y, z).

    Yaw is the heading of the body's x axis projected on the floor, so a few degrees of
    roll or pitch do not disturb it.
    """
    yaw = math.atan2(*yaw_sine_cosine(w, x, y, z))
    pitch = math.asin(max(-1.0, min(1.0, pitch_sine(w, x, y, z))))
    roll = math.atan2(*roll_sine_cosine(w, x, y, z))
    return yaw, pitch, roll


def _free_joint_pose(qpos: Sequence[float]) -> Pose:
    """The floor pose of a free joint's 7 coordinates (x, y, z, quaternion)."""
    x, y, _, w, qx, qy, qz = (float(q) for q in qpos[:7])
    return Pose(x, y, attitude(w, qx, qy, qz)[0])


def settle(model: mujoco.MjModel, data: mujoco.MjData, start: Pose) -> None:
    """Put the robot of the single model ``model`` at rest at ``start`` in ``data``.

    Placed level at wheel height, it stands still for 0.25 s so that its contacts find
    their equilibrium (the tyres sink a fraction of a millimetre); settling moves it a
    fraction of a millimetre, so it is put back at ``start``, keeping the height and
    tilt it settled to. No speed, no command, time 0, ``data`` forwarded.
    """
    free = int(model.joint(ROBOT_BODY).qposadr[0])
    mujoco.mj_resetData(model, data)
    qpos = data.qpos[free : free + 7]
    qpos[:3] = (start.x, start.y, float(model.geom("right_tyre").size[0]))
    qpos[3:7] = (math.cos(start.yaw / 2.0), 0.0, 0.0, math.sin(start.yaw / 2.0))
    mujoco.mj_forward(model, data)
    mujoco.mj_step(model, data, nstep=max(1, round(_SETTLE_TIME / model.opt.timestep)))
    settled = _free_joint_pose(qpos)
    shift_free_joint(qpos, start.x - settled.x, start.y - settled.y, start.yaw - settled.yaw)
    data.qvel[:] = 0.0
    data.ctrl[:] = 0.0
    data.time = 0.0
    mujoco.mj_forward(model, data)


_FIELDS = ("qpos", "qvel", "act", "qacc_warmstart", "ctrl")  # a robot's integration state


def _widths(block: RobotBlock) -> tuple[int, ...]:
    """How many values each of _FIELDS holds for one robot of ``block``."""
    return (block.nq, block.nv, block.na, block.nv, block.nu)


_SETTLED: OrderedDict[tuple[object, ...], tuple[FloatArray, ...]] = OrderedDict()
_SETTLED_MOST = 8192  # settled states kept (about 350 bytes each)
_SETTLED_LOCK = threading.Lock()


def _settled(
    model: mujoco.MjModel,
    scratch: Callable[[], mujoco.MjData],
    key: tuple[object, ...],
    start: Pose,
) -> tuple[FloatArray, ...]:
    """The integration state (_FIELDS) :func:`settle` leaves at ``start`` in the single
    model ``model`` (in the scratch state ``scratch()`` gives, asked for only when a
    settle is needed), kept for later resets of this process under ``key`` (the model's
    MJCF, physics step and control ranges) and the start."""
    key = (*key, start.x, start.y, start.yaw)
    with _SETTLED_LOCK:
        state = _SETTLED.get(key)
        if state is not None:
            _SETTLED.move_to_end(key)
            return state
    data = scratch()
    settle(model, data, start)
    state = tuple(getattr(data, field).copy() for field in _FIELDS)
    with _SETTLED_LOCK:
        _SETTLED[key] = state
        while len(_SETTLED) > _SETTLED_MOST:
            _SETTLED.popitem(last=False)
    return state


def clear_settled() -> None:
    """Forget the settled states kept for later resets (benchmarks: every start new)."""
    with _SETTLED_LOCK:
        _SETTLED.clear()


_UNSTABLE = slice(int(mujoco.mjtWarning.mjWARN_BADQPOS), int(mujoco.mjtWarning.mjWARN_BADQACC) + 1)
"""MuJoCo's warnings of a simulation gone unstable (bad qpos, qvel, qacc: consecutive),
after which ``mj_step`` resets the whole MjData: every robot of the group."""


class Group:
    """Robots stepped as one: an MjData of the packed model of ``size`` robots.

    Attributes
    ----------
    model : mujoco.MjModel
        The packed model (shared by every group of its size: do not change it).
    data : mujoco.MjData
        The group's state.
    blocks : tuple of ndarray
        Views (size, width) of each robot's block of ``qpos``, ``qvel``, ``act``,
        ``qacc_warmstart`` and ``ctrl``.
    force : ndarray
        View (size, nu) of the motors' torques, N m (after a step).
    robots : ndarray of int
        The robot (its index in the backend) in each slot.
    """

    __slots__ = ("blocks", "data", "force", "model", "robots", "unstable")

    def __init__(self, model: mujoco.MjModel, block: RobotBlock) -> None:
        self.model = model
        self.data = mujoco.MjData(model)
        size = model.nu // block.nu
        self.blocks = tuple(
            getattr(self.data, f).reshape(size, w)
            for f, w in zip(_FIELDS, _widths(block), strict=True)
        )
        self.force = self.data.actuator_force.reshape(size, block.nu)
        self.unstable = self.data.warning.number[_UNSTABLE]  # counts, live
        self.robots: NDArray[np.intp] = np.empty(0, dtype=np.intp)


def _step_groups(groups: list[Group], nstep: int) -> None:
    for group in groups:
        mujoco.mj_step(group.model, group.data, nstep=nstep)
        if np.count_nonzero(group.unstable):
            raise BackendError(
                "MuJoCo's physics went unstable (a robot's state not finite or too large) "
                "and reset the robots stepped with it; the run cannot go on"
            )


_ARRAY_ROBOTS = 16
"""Robots from which :func:`_measured_rows` computes on arrays rather than floats (the
same operations, the same bits: below, NumPy's cost per call is more than its gain)."""


def _measured_rows(chassis: FloatArray, wheels: FloatArray, torques: FloatArray) -> FloatArray:
    """Per robot, from its chassis' free joint (k, 7), wheel speeds (k, 2) and motor
    torques (k, 2): x, y, yaw, then :data:`EXTRAS`; a new array (k, 3 + len(EXTRAS)).

    The angles are ``math``'s (NumPy's vectorized arctan2 may differ in the last bit);
    their arguments are the same operations on floats or on arrays
    (:func:`yaw_sine_cosine`), so a robot's row does not depend on how many are measured.
    """
    k = len(chassis)
    if k < _ARRAY_ROBOTS:
        values = [(x, y, yaw, right, left, tau_r, tau_l, z, roll, pitch)
                  for (x, y, z, *quat), (right, left), (tau_r, tau_l)
                  in zip(chassis.tolist(), wheels.tolist(), torques.tolist(), strict=True)
                  for yaw, pitch, roll in (attitude(*quat),)]  # fmt: skip
        return np.array(values).reshape(k, 3 + len(EXTRAS))
    w, x, y, z = chassis[:, 3], chassis[:, 4], chassis[:, 5], chassis[:, 6]
    sine, cosine = yaw_sine_cosine(w, x, y, z)
    roll_sine, roll_cosine = roll_sine_cosine(w, x, y, z)
    pitches = np.clip(pitch_sine(w, x, y, z), -1.0, 1.0)
    rows = np.empty((k, 3 + len(EXTRAS)))
    rows[:, :2] = chassis[:, :2]
    rows[:, 2] = list(map(math.atan2, sine.tolist(), cosine.tolist()))
    rows[:, 3:5], rows[:, 5:7], rows[:, 7] = wheels, torques, chassis[:, 2]
    rows[:, 8] = list(map(math.atan2, roll_sine.tolist(), roll_cosine.tolist()))
    rows[:, 9] = list(map(math.asin, pitches.tolist()))
    return rows


class MujocoBackend(Backend):
    """Pioneer P3DX robots simulated by MuJoCo: motors with torque limits, a swivel
    caster, friction, robots that take time to speed up and to turn. Any number of
    robots (set by :meth:`reset`); they never touch one another.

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
        ``left_wheel``, ``right_tyre``, ``right_motor``, ``left_motor``, and its world
        hold only static geoms, :mod:`.packed`).
    threads : int or None
        Threads that step the groups, the caller's included; None for one per CPU this
        process may use (used from two full groups on).
    group : int
        Robots in one MuJoCo model at most.

    Attributes
    ----------
    facts : ModelFacts
        The model's mass, R, L and motor limits, measured from it.
    model : mujoco.MjModel
        The single model (one robot): the robots' description, where they settle.
    xml : str
        The MJCF text of the model simulated.
    threads : int
        Threads that step the groups at most.
    """

    name = "mujoco"
    in_process = True
    max_robots = None

    def __init__(
        self,
        dt: float = 0.05,
        physics_dt: float = 0.005,
        localization: str = "truth",
        max_wheel_speed: float | None = None,
        xml: str | None = None,
        threads: int | None = None,
        group: int = GROUP_ROBOTS,
    ) -> None:
        if localization not in LOCALIZATIONS:
            raise ValueError(f"localization {localization!r}: expected one of {LOCALIZATIONS}")
        if group < 1:
            raise ValueError(f"group = {group}: a group holds at least one robot")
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
        self._block = RobotBlock.of(self.model)
        self._wheel_qpos = tuple(
            int(self.model.joint(name).qposadr[0]) for name in ("right_wheel", "left_wheel")
        )
        self._wheel_dof = tuple(
            int(self.model.joint(name).dofadr[0]) for name in ("right_wheel", "left_wheel")
        )
        self._settling: mujoco.MjData | None = None  # scratch state of the settles
        self._settled_key = (self.xml, physics_dt, tuple(self.model.actuator_ctrlrange.ravel()))
        self._group_most = group
        cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else 1
        self.threads = max(1, threads or cpus)
        self._pool: ThreadPoolExecutor | None = None  # made when first needed
        self._spare: dict[int, list[Group]] = {}  # MjData of each size, not in use
        self._groups: list[Group] = []
        self._shares: list[list[Group]] = []  # the groups of each thread
        self._full = 1  # robots in a full group
        self._order: NDArray[np.intp] = np.empty(0, dtype=np.intp)  # robot of each slot
        self._views: tuple[list[FloatArray], list[FloatArray], list[FloatArray]] = ([], [], [])
        self._steps = 0
        self._closed = False
        # Before the first reset: one robot where the model puts it, not settled.
        self._count = 1
        # A new MjData's state, without making one (1.2 ms: MuJoCo clears its arena).
        start = [self.model.qpos0, *(np.zeros(w) for w in _widths(self._block)[1:])]
        self._pack(np.arange(1), [values[None, :] for values in start], 0.0)
        self._measured = np.zeros((1, 3 + len(EXTRAS)))
        self._odometry = np.zeros((1, 3))  # dead-reckoned poses (odometry)
        self._angles = np.zeros((1, 2))  # wheel angles at the last step, rad
        self._measure()

    def _scratch(self) -> mujoco.MjData:
        """The scratch state of the settles, made when first needed."""
        if self._settling is None:
            self._settling = mujoco.MjData(self.model)
        return self._settling

    @property
    def n(self) -> int:
        return self._count

    @property
    def groups(self) -> tuple[Group, ...]:
        """The groups the running robots are stepped in, in layout order."""
        return tuple(self._groups)

    def reset(self, starts: FloatArray | None) -> FloatArray:
        """Put the robots at rest at ``starts`` (N, 3) (None: where they truly stand),
        each settled by :func:`settle` (kept per start: a start settled before in this
        process is not settled again, with the same result)."""
        if self._closed:
            raise BackendError("the MuJoCo backend is closed")
        poses = self._measured[:, :3].copy() if starts is None else as_poses(starts)
        n, block = len(poses), self._block
        states = [np.empty((n, w)) for w in _widths(block)]
        for i, row in enumerate(poses):
            settled = _settled(self.model, self._scratch, self._settled_key, Pose.from_row(row))
            for state, values in zip(states, settled, strict=True):
                state[i] = values
        if n != self._count:
            self._count = n
            self._measured = np.zeros((n, 3 + len(EXTRAS)))
            self._odometry, self._angles = np.zeros((n, 3)), np.zeros((n, 2))
        self._full = min(self._group_most, n)
        self._steps = 0
        self._pack(np.arange(n), states, 0.0)
        for group in self._groups:  # the torques at rest
            mujoco.mj_forward(group.model, group.data)
        self._measure()
        if self.localization == "odometry":  # from the true start
            self._odometry = self._measured[:, :3].copy()
            self._angles = self._wheel_angles()
        return self.localize()

    def reset_robots(self, chosen: NDArray[np.bool_], starts: FloatArray) -> FloatArray:
        """Put the ``chosen`` robots (a mask, shape (N,)) at rest at their rows of
        ``starts`` (N, 3), each settled as :meth:`reset` settles it; the others go on
        untouched (their integration states, velocities and the solver's warm start
        kept). Every robot must be running (none retired). Returns :meth:`localize`.

        Raises
        ------
        ConfigError
            A mask or starts of the wrong shape.
        BackendError
            The backend is closed, or a robot was retired.
        """
        if self._closed:
            raise BackendError("the MuJoCo backend is closed")
        chosen = np.asarray(chosen, dtype=bool)
        poses = as_poses(starts)
        if chosen.shape != (self._count,) or len(poses) != self._count:
            raise ConfigError(
                f"reset_robots: a mask of shape {chosen.shape} and {len(poses)} starts; "
                f"expected ({self._count},) and {self._count}"
            )
        if len(self._order) != self._count:
            raise BackendError("reset_robots: some robots were retired; reset() them all")
        states = [np.concatenate([group.blocks[f] for group in self._groups])
                  for f in range(len(_FIELDS))]  # fmt: skip
        slot = np.empty(self._count, dtype=np.intp)
        slot[self._order] = np.arange(self._count)
        for robot in np.flatnonzero(chosen):
            start = Pose.from_row(poses[robot])
            settled = _settled(self.model, self._scratch, self._settled_key, start)
            for state, values in zip(states, settled, strict=True):
                state[slot[robot]] = values
        self._pack(self._order, states, self._groups[0].data.time)
        self._measure()
        if self.localization == "odometry":  # the restarted robots' from their true start
            odometry = self._odometry.copy()
            odometry[chosen] = self._measured[chosen, :3]
            self._odometry = odometry
            self._angles[self._order] = self._wheel_angles()
        return self.localize()

    def _pack(self, robots: NDArray[np.intp], states: Sequence[FloatArray], time: float) -> None:
        """Lay ``robots`` (their ``states``, one array per field of _FIELDS, a row each)
        out in groups, in order: full ones, then the rest in groups of powers of two
        (few sizes of model to compile: 32, 16, 8, 4, 2, 1; each size's MjData are
        made once). The threads do not change the layout, so neither the results. The
        simulation's ``time``, s."""
        for group in self._groups:
            self._spare.setdefault(len(group.blocks[0]), []).append(group)
        k, full = len(robots), self._full
        rest = k % full  # in groups of the powers of two it is made of: 13 = 8 + 4 + 1
        sizes = [full] * (k // full) + [1 << b for b in reversed(range(rest.bit_length()))
                                         if rest >> b & 1]  # fmt: skip
        groups, start = [], 0
        for size in sizes:
            group = self._take(size)
            rows = slice(start, start + size)
            for view, state in zip(group.blocks, states, strict=True):
                view[:] = state[rows]
            group.data.time = time
            group.unstable[:] = 0  # a group taken again starts without a warning
            group.robots = robots[rows]
            groups.append(group)
            start += size
        self._groups = groups
        self._order = robots
        # what _measure reads of each group: chassis free joints, wheel speeds, torques
        free, (right, left) = self._block.free_qpos, self._wheel_dof
        wheels = slice(right, right + 2) if left == right + 1 else [right, left]
        self._views = (
            [group.blocks[0][:, free : free + 7] for group in groups],
            [group.blocks[1][:, wheels] for group in groups],
            [group.force[:, :2] for group in groups],
        )
        self._shares = [groups[t :: self.threads] for t in range(min(self.threads, len(groups)))]

    def _take(self, size: int) -> Group:
        spare = self._spare.get(size)
        if spare:
            return spare.pop()
        return Group(packed_model(self.model, self.xml, size), self._block)

    def _measure(self) -> None:
        """The poses and extras after a reset or a step: a new array each time (the loop
        and the trace keep the arrays they are given); an ended robot's stay where its
        run ended."""
        chassis, wheels, torques = self._views
        if len(chassis) == 1:
            rows = _measured_rows(chassis[0], wheels[0], torques[0])
        elif chassis:
            rows = _measured_rows(np.concatenate(chassis), np.concatenate(wheels),
                                  np.concatenate(torques))  # fmt: skip
        else:
            rows = self._measured[:0]
        if len(rows) == self._count:  # every robot runs, in order
            measured = rows
        else:
            measured = self._measured.copy()
            measured[self._order] = rows
        self._measured = measured
        truth = measured[:, :3]
        self._extras = {name: measured[:, 3 + i] for i, name in enumerate(EXTRAS)}
        if self.localization == "odometry":  # the true pose follows
            self._extras.update(x_true=truth[:, 0], y_true=truth[:, 1], yaw_true=truth[:, 2])

    def _wheel_angles(self) -> FloatArray:
        """The running robots' wheel joint angles (k, 2): right, left, rad."""
        right, left = self._wheel_qpos
        angles = [group.blocks[0][:, [right, left]] for group in self._groups]
        return angles[0] if len(angles) == 1 else np.concatenate(angles)

    def _dead_reckon(self) -> None:
        """Advance the running robots' odometry by the wheel rotations of the last
        control period.

        As a robot's encoders would be read once per control step: the wheel angle
        increments are taken as constant speeds over the period, an exact arc.
        """
        order, everyone = self._order, len(self._order) == self._count
        angles = self._wheel_angles()
        turned = angles - (self._angles if everyone else self._angles[order])
        v, omega = self.robot.forward(turned[:, 0] / self.dt, turned[:, 1] / self.dt)
        x, y, yaw = (self._odometry if everyone else self._odometry[order]).T
        moved = np.column_stack(arc_step(x, y, yaw, v, omega, self.dt))
        if everyone:
            self._odometry, self._angles = moved, angles
        else:
            self._odometry = self._odometry.copy()
            self._odometry[order] = moved
            self._angles[order] = angles

    def localize(self) -> FloatArray:
        """Each robot's pose (N, 3) as it localizes: x m, y m, yaw rad."""
        return self._odometry if self.localization == "odometry" else self._measured[:, :3]

    def ground_truth(self) -> FloatArray:
        """Each robot's true pose (N, 3), from its chassis' free joint (not ``xpos``,
        which after ``mj_step`` still describes the state one physics step before)."""
        return self._measured[:, :3]

    def extras(self) -> Mapping[str, FloatArray]:
        """Per robot: :data:`EXTRAS`, and with odometry the true pose."""
        return self._extras

    def command(self, wheels: FloatArray) -> None:
        if np.shape(wheels) != (self._count, 2):
            raise ValueError(f"wheels of shape {np.shape(wheels)}: expected ({self._count}, 2)")
        if self._closed:  # a command after the close goes nowhere
            return
        # MuJoCo clips the targets to the actuators' ctrlrange (the motors' limit).
        if len(self._groups) == 1 and len(self._order) == self._count:
            self._groups[0].blocks[4][:] = wheels
        else:
            for group in self._groups:
                group.blocks[4][:] = wheels[group.robots]

    def retire(self, ended: NDArray[np.bool_]) -> None:
        ended = np.asarray(ended, dtype=bool)
        keep = ~ended[self._order]
        if keep.all():
            return
        states = [np.concatenate([group.blocks[f] for group in self._groups])[keep]
                  for f in range(len(_FIELDS))]  # fmt: skip
        self._pack(self._order[keep], states, self._groups[0].data.time)

    def step(self) -> None:
        if self._closed:
            raise BackendError("the MuJoCo backend is closed")
        shares, nstep = self._shares, self.substeps
        # Threads for two full groups and more (below, the hand-over costs more CPU
        # than the second core saves).
        if len(shares) > 1 and len(self._order) >= 2 * self._full:
            if self._pool is None:
                self._pool = ThreadPoolExecutor(self.threads - 1)
            pending = [self._pool.submit(_step_groups, share, nstep) for share in shares[1:]]
            try:
                _step_groups(shares[0], nstep)
            finally:  # Ctrl-C or an error here: no thread may still be stepping after
                wait(pending)
            for future in pending:
                future.result()
        else:
            _step_groups(self._groups, nstep)
        self._steps += 1
        self._measure()
        if self.localization == "odometry" and self._groups:
            self._dead_reckon()

    @property
    def time(self) -> float:
        return self._steps * self.dt

    def info(self) -> dict[str, Any]:
        facts = self.facts
        info: dict[str, Any] = {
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
        if self._count > 1:
            threads = max(1, min(self.threads, math.ceil(self._count / self._full)))
            info.update(batch=self._count, group=self._full, threads=threads)
        return info

    def close(self) -> None:
        self.stop()
        self._closed = True
        self._groups, self._shares, self._spare = [], [], {}
        self._order = np.empty(0, dtype=np.intp)
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None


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
