"""Many P3DX simulations stepped together: robots packed into MuJoCo models, on threads.

:class:`MujocoBatchBackend` is the MuJoCo backend for N robots (the one backend
contract, :class:`~posectl.backends.base.Backend`), so the one loop
(:func:`posectl.loop.drive_batch`) closes it with any controller for all robots at
once.

- **Reset**: each robot is reset exactly as a single run's, by the single-robot
  backend (:meth:`~posectl.backends.mujoco.backend.MujocoBackend.reset_pose`: placed,
  settled, put back at its start), and its integration state (positions, velocities,
  activations, the solver's warm start, the controls) copied into its slot; the settled
  states are kept per start pose, so that a sweep's grid points, which share their
  cases, settle each start once.
- **Groups**: the robots are stepped in groups of up to :data:`GROUP_ROBOTS`, each
  group one MjData of a model holding that many copies of the robot
  (:func:`~posectl.backends.mujoco.packed.packed_model`): one ``mj_step`` advances the
  whole group, and MuJoCo's fixed cost per call is shared (about 40 µs of CPU per
  robot and control step against 59 for the single model, docs/mujoco.md).
- **Step**: a control step writes the wheel targets into the slots and advances every
  group by the control decimation (``dt / physics_dt`` calls of ``mj_step``), the
  groups shared out among ``threads`` threads (MuJoCo releases the GIL).
- **Retire**: when robots' runs end, the robots still running are packed afresh (their
  states moved with them): full groups, then the rest in groups of 16, 8, 4, 2 and 1,
  so that ended robots are not simulated and only six models are compiled (each once
  per process; each size's MjData made once per batch).

The robots of a group share the solver's iterations, so each agrees with its single
run to about 1e-14 m, not bit for bit (the issue asks 1e-6 m; the reasons and step
counts are the single runs', tests/test_mujoco_batch.py). Localization is the single
backend's: the ground truth, or odometry (dead reckoning from the wheel joint angles,
as :meth:`MujocoBackend._dead_reckon` does it, for all robots at once).
"""

from __future__ import annotations

import math
import os
import threading
from collections import OrderedDict
from collections.abc import Mapping
from concurrent.futures import ThreadPoolExecutor, wait
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from ...errors import BackendError
from ...geometry import Pose
from ...robot import arc_step
from ..base import Backend, as_poses
from .backend import MujocoBackend, pitch_sine, roll_sine_cosine, yaw_sine_cosine
from .packed import RobotBlock, packed_model

__all__ = ["EXTRAS", "GROUP_ROBOTS", "MujocoBatchBackend", "clear_settled"]

GROUP_ROBOTS = 32
"""Robots in one MuJoCo model at most (above 16 a robot's physics costs no less, but
fewer groups cost less Python; docs/mujoco.md)."""

FloatArray = NDArray[np.float64]
_UNSTABLE = slice(int(mujoco.mjtWarning.mjWARN_BADQPOS), int(mujoco.mjtWarning.mjWARN_BADQACC) + 1)
"""MuJoCo's warnings of a simulation gone unstable (bad qpos, qvel, qacc: consecutive),
after which ``mj_step`` resets the whole MjData: every robot of the group."""
_FIELDS = ("qpos", "qvel", "act", "qacc_warmstart", "ctrl")  # a robot's integration state
EXTRAS = ("phi_r_meas", "phi_l_meas", "tau_r", "tau_l", "z", "roll", "pitch")
"""The trace columns a batch measures, as the single backend's; with odometry the true
pose follows (``x_true``, ``y_true``, ``yaw_true``)."""


class _Group:
    """Robots stepped as one: an MjData of the packed model of ``size`` robots, views
    of each robot's block of its state, and which robot is in each slot."""

    __slots__ = ("blocks", "data", "force", "model", "robots", "unstable")

    def __init__(self, model: mujoco.MjModel, block: RobotBlock) -> None:
        self.model = model
        self.data = mujoco.MjData(model)
        size = model.nu // block.nu
        widths = (block.nq, block.nv, block.na, block.nv, block.nu)
        # (size, width) views, in _FIELDS order
        self.blocks = tuple(
            getattr(self.data, f).reshape(size, w) for f, w in zip(_FIELDS, widths, strict=True)
        )
        self.force = self.data.actuator_force.reshape(size, block.nu)  # N m, after a step
        self.unstable = self.data.warning.number[_UNSTABLE]  # counts, live
        self.robots: NDArray[np.intp] = np.empty(0, dtype=np.intp)


_SETTLED: OrderedDict[tuple[object, ...], tuple[FloatArray, ...]] = OrderedDict()
_SETTLED_MOST = 8192  # settled states kept (about 350 bytes each)
_SETTLED_LOCK = threading.Lock()


def _settled(
    single: MujocoBackend, model: tuple[object, ...], start: tuple[float, ...]
) -> tuple[FloatArray, ...]:
    """The integration state (_FIELDS) ``single.reset_pose`` leaves at ``start`` (x m,
    y m, yaw rad) for the model ``model`` (its MJCF, physics step and control ranges),
    kept for later batches of this process."""
    key = (*model, *start)
    with _SETTLED_LOCK:
        state = _SETTLED.get(key)
        if state is not None:
            _SETTLED.move_to_end(key)
            return state
    single.reset_pose(Pose.from_row(np.array(start)))
    state = tuple(getattr(single.data, field).copy() for field in _FIELDS)
    with _SETTLED_LOCK:
        _SETTLED[key] = state
        while len(_SETTLED) > _SETTLED_MOST:
            _SETTLED.popitem(last=False)
    return state


def clear_settled() -> None:
    """Forget the settled states kept for later batches (benchmarks: every start new)."""
    with _SETTLED_LOCK:
        _SETTLED.clear()


def _step_groups(groups: list[_Group], nstep: int) -> None:
    for group in groups:
        mujoco.mj_step(group.model, group.data, nstep=nstep)
        if np.count_nonzero(group.unstable):
            raise BackendError(
                "MuJoCo's physics went unstable in a batch (a robot's state not finite or "
                "too large) and reset its group; run these runs one by one"
            )


class MujocoBatchBackend(Backend):
    """N MuJoCo P3DX robots, stepped together.

    Parameters
    ----------
    n : int
        Robots.
    single : MujocoBackend
        The single-robot backend whose model every robot copies and whose reset gives
        the settled state every robot starts from, and whose localization the robots
        use; closed with the batch.
    threads : int or None
        Threads that step the groups, the caller's included; None for one per CPU this
        process may use.
    group : int
        Robots in one MuJoCo model at most.
    """

    name = "mujoco"
    in_process = True
    max_robots = None

    def __init__(
        self, n: int, single: MujocoBackend, threads: int | None = None, group: int = GROUP_ROBOTS
    ) -> None:
        if n < 1:
            raise ValueError("a batch needs at least one robot")
        if group < 1:
            raise ValueError(f"group = {group}: a group holds at least one robot")
        self.single = single
        self.localization = single.localization
        self.robot = single.robot
        self.dt = single.dt
        self.substeps = single.substeps
        self.wheel_accel_limit_rad_s2 = single.wheel_accel_limit_rad_s2  # the plant's limits
        self.response_lag_s = single.response_lag_s
        self._count = n
        self._block = RobotBlock.of(single.model)
        self._group = min(group, n)
        cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else 1
        self.threads = max(1, min(threads or cpus, math.ceil(n / self._group)))
        packed_model(single.model, single.xml, self._group)  # refuse a model that does not pack
        self._pool = ThreadPoolExecutor(self.threads - 1) if self.threads > 1 else None
        self._spare: dict[int, list[_Group]] = {}  # MjData of each size, not in use
        self._groups: list[_Group] = []
        self._shares: list[list[_Group]] = []  # the groups of each thread
        self._order: NDArray[np.intp] = np.empty(0, dtype=np.intp)  # robot of each slot
        self._measured = np.zeros((n, 3 + len(EXTRAS)))  # x, y, yaw, then EXTRAS
        self._poses = self._measured[:, :3]  # the true poses
        self._extras: dict[str, FloatArray] = {}
        self._wheel_dof, self._wheel_qpos = single._wheel_dof, single._wheel_qpos
        self._odometry = np.zeros((n, 3))  # dead-reckoned poses (odometry)
        self._angles = np.zeros((n, 2))  # wheel angles at the last step, rad
        self._views: tuple[list[FloatArray], list[FloatArray], list[FloatArray]] = ([], [], [])
        self._steps = 0
        self._closed = False

    @property
    def n(self) -> int:
        return self._count

    def reset(self, starts: FloatArray | None) -> FloatArray:
        """Put the robots at rest at ``starts`` (None: where they truly stand), each
        reset exactly as a single run is (:meth:`MujocoBackend.reset_pose`: placed level,
        settled, put back at its start; its settled state is kept per start, so that a
        sweep's grid points reuse their cases' resets)."""
        if self._closed:
            raise BackendError("the MuJoCo batch is closed")
        poses = self._poses.copy() if starts is None else as_poses(starts)
        if len(poses) != self.n:
            raise ValueError(f"{len(poses)} starts for a batch of {self.n} robots")
        single, block = self.single, self._block
        states = [np.empty((self.n, w)) for w in (block.nq, block.nv, block.na, block.nv, block.nu)]
        model = (single.xml, single.physics_dt, tuple(single.model.actuator_ctrlrange.ravel()))
        for i, row in enumerate(poses.tolist()):
            settled = _settled(single, model, tuple(row))
            for state, values in zip(states, settled, strict=True):
                state[i] = values
        self._steps = 0
        self._pack(np.arange(self.n), states, 0.0)
        for group in self._groups:  # the torques at rest, as the single reset leaves them
            mujoco.mj_forward(group.model, group.data)
        self._measure()
        if self.localization == "odometry":  # from the true start, as the single run
            self._odometry = self._poses.copy()
            self._angles[:] = self._wheel_angles()
        return self.localize()

    def _pack(self, robots: NDArray[np.intp], states: list[FloatArray], time: float) -> None:
        """Lay ``robots`` (their ``states``, one array per field of _FIELDS, a row each)
        out in groups, in order: full ones, then the rest in groups of powers of two
        (few sizes of model to compile: 32, 16, 8, 4, 2, 1; each size's MjData are
        made once). The threads do not change the layout, so neither the results. The
        simulation's ``time``, s."""
        for group in self._groups:
            self._spare.setdefault(len(group.blocks[0]), []).append(group)
        k, full = len(robots), self._group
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
        self._shares = [groups[t :: self.threads] for t in range(self.threads)]

    def _take(self, size: int) -> _Group:
        spare = self._spare.get(size)
        if spare:
            return spare.pop()
        return _Group(packed_model(self.single.model, self.single.xml, size), self._block)

    def _measure(self) -> None:
        """The poses and extras after a reset or a step, as the single backend measures
        them (:meth:`MujocoBackend._measure`: the chassis' free joint, the wheels' joint
        speeds, the motors' torques): a new array each time (the loop and the trace
        keep the arrays they are given); an ended robot's stay where its run ended."""
        measured = self._measured.copy()
        if self._groups:
            chassis, wheels, torques = self._views
            q = np.concatenate(chassis) if len(chassis) > 1 else chassis[0]
            v = np.concatenate(wheels) if len(wheels) > 1 else wheels[0]
            tau = np.concatenate(torques) if len(torques) > 1 else torques[0]
            w, x, y, z = q[:, 3], q[:, 4], q[:, 5], q[:, 6]
            sine, cosine = yaw_sine_cosine(w, x, y, z)
            rows = np.empty((len(q), measured.shape[1]))
            rows[:, :2] = q[:, :2]
            # math.atan2, as the single run takes it: NumPy's vectorized arctan2 may
            # differ in the last bit (0.15 µs a robot).
            rows[:, 2] = list(map(math.atan2, sine.tolist(), cosine.tolist()))
            rows[:, 3:5], rows[:, 5:7], rows[:, 7] = v, tau, q[:, 2]
            rows[:, 8] = np.arctan2(*roll_sine_cosine(w, x, y, z))
            rows[:, 9] = np.arcsin(np.clip(pitch_sine(w, x, y, z), -1.0, 1.0))
            measured[self._order] = rows
        self._measured = measured
        self._poses = truth = measured[:, :3]
        self._extras = {name: measured[:, 3 + i] for i, name in enumerate(EXTRAS)}
        if self.localization == "odometry":  # the true pose follows, as in a single run's
            self._extras.update(x_true=truth[:, 0], y_true=truth[:, 1], yaw_true=truth[:, 2])

    def _wheel_angles(self) -> FloatArray:
        """The running robots' wheel joint angles (k, 2): right, left, rad."""
        right, left = self._wheel_qpos
        return np.concatenate([group.blocks[0][:, [right, left]] for group in self._groups])

    def _dead_reckon(self) -> None:
        """Advance the running robots' odometry by the wheel rotations of the last
        control period, an exact arc (:meth:`MujocoBackend._dead_reckon`)."""
        order = self._order
        angles = self._wheel_angles()
        turned = angles - self._angles[order]
        v, omega = self.robot.forward(turned[:, 0] / self.dt, turned[:, 1] / self.dt)
        odometry = self._odometry.copy()
        x, y, yaw = odometry[order].T
        odometry[order] = np.column_stack(arc_step(x, y, yaw, v, omega, self.dt))
        self._odometry = odometry
        self._angles[order] = angles

    def localize(self) -> FloatArray:
        """Each robot's pose (N, 3) as it localizes: x m, y m, yaw rad."""
        return self._odometry if self.localization == "odometry" else self._poses

    def ground_truth(self) -> FloatArray:
        """Each robot's true pose (N, 3), from its chassis' free joint."""
        return self._poses

    def extras(self) -> Mapping[str, FloatArray]:
        """Per robot, as a single run's trace has them: the wheels' measured speeds
        (rad/s), the motors' torques (N m), the chassis' height (m), roll and pitch (rad)."""
        return self._extras

    def command(self, wheels: FloatArray) -> None:
        if np.shape(wheels) != (self.n, 2):
            raise ValueError(f"wheels of shape {np.shape(wheels)}: expected ({self.n}, 2)")
        # MuJoCo clips the targets to the actuators' ctrlrange (the motors' limit).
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
            raise BackendError("the MuJoCo batch is closed")
        shares, nstep = self._shares, self.substeps
        # Threads for two full groups and more (below, the hand-over costs more CPU
        # than the second core saves).
        if self._pool is not None and len(self._order) >= 2 * self._group > 1:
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
        return {**self.single.info(), "batch": self.n, "group": self._group,
                "threads": self.threads}  # fmt: skip

    def close(self) -> None:
        # A command after the close goes nowhere, as the single backend ignores it.
        self._closed = True
        self._groups, self._shares, self._spare = [], [], {}
        self._order = np.empty(0, dtype=np.intp)
        if self._pool is not None:
            self._pool.shutdown(wait=True)
        self.single.close()
