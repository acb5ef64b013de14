"""The scene and the simulation of the test double: an object tree with the P3DX model's
paths, poses, a stop that restores the poses of the start, the stock script, and the
P3DX moving by its wheel speeds (exact arcs over 5 ms physics steps)."""

from __future__ import annotations

import itertools
import math
import re
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ...backends.kinematic import integrate_arc
from ...geometry import Pose
from .constants import (
    BASE_HEIGHT,
    DEFAULT_VERSION,
    DUMMY,
    HALF_TRACK,
    JOINT,
    LAST_BEFORE_STOP,
    MOTOR_MAX_SPEED,
    NOT_MODEL,
    OBJECT_MISSING,
    PAUSED,
    RUNNING,
    SCRIPT,
    SCRIPT_SPEED,
    SCRIPTS_INACTIVE,
    SENSOR,
    SHAPE,
    STOPPED,
    WHEEL_RADIUS,
    WRONG_TYPE,
    C,
    StandinError,
)
from .maths import Matrix, rot_x, rot_y, rot_z


@dataclass
class SceneObject:
    handle: int
    alias: str
    kind: int
    parent: int  # -1: at the scene root
    position: Matrix  # relative to the parent, m
    rotation: Matrix  # relative to the parent
    model_property: int = NOT_MODEL
    size: tuple[float, float, float] = (0.0, 0.0, 0.0)  # shape bounding box, m
    int_params: dict[int, int] = field(default_factory=dict)
    color: list[float] | None = None
    joint_angle: float = 0.0  # rad
    joint_target_velocity: float = 0.0  # rad/s
    joint_velocity: float = 0.0  # rad/s
    joint_max_velocity: float = MOTOR_MAX_SPEED  # rad/s


@dataclass
class SimRobot:
    """A simulated P3DX: the pose of its wheel axle's midpoint and its handles."""

    base: int
    left: int
    right: int
    script: int | None  # the 4.3+ script object; None for a legacy child script
    pose: Pose  # axle midpoint on the floor, world frame
    axle_in_base: Matrix  # axle midpoint in the base frame, m
    tilt: Matrix  # rotation of the body relative to level ground (uneven floor)


@dataclass
class Drawing:
    kind: int
    size: float
    parent: int
    max_items: int
    color: list[float] | None
    items: list[list[float]] = field(default_factory=list)


_SEGMENT = re.compile(r"^([A-Za-z0-9_]+)(?:\[(\d+)\])?$")


class World:
    """The scene and the simulation; every method runs with the server's lock held."""

    def __init__(
        self,
        *,
        robot: bool,
        robot_pose: Pose,
        legacy_names: bool,
        goal: Pose | None,
        tilt_deg: tuple[float, float],
        axle_offset: float,
        dt: float,
        physics_dt: float,
    ) -> None:
        self.version = DEFAULT_VERSION  # sim.intparam_program_full_version
        self.objects: dict[int, SceneObject] = {}
        self.robots: dict[int, SimRobot] = {}
        self.drawings: dict[int, Drawing] = {}
        self.dt = dt
        self.physics_dt = physics_dt
        self.state = STOPPED
        self.steps = 0  # simulation steps since the start
        self.total_steps = 0  # simulation steps since the stand-in started
        self.script_overrides = 0  # steps in which a stock script set the motors
        self.pending: tuple[int, int] | None = None  # (state to reach, requests left)
        self.stop_requests = 0  # sim.intparam_stop_request_counter: every stop request
        self.pause_at_step_end = False  # a pause requested during a step: after it
        self.snapshot: dict[int, tuple[Matrix, Matrix]] = {}
        self.robot_snapshot: dict[int, Pose] = {}
        self.poses_at_stop: dict[int, Pose] = {}  # robots' poses just before the last stop
        self.tilt = rot_y(math.radians(tilt_deg[1])) @ rot_x(math.radians(tilt_deg[0]))
        self.axle_offset = axle_offset
        self._handles = itertools.count(13)
        self._drawing_handles = itertools.count(100000)
        self.add_object("Floor", SHAPE, size=(5.0, 5.0, 0.01))
        if robot:
            self.add_p3dx(robot_pose, legacy_names)
        if goal is not None:
            handle = self.add_object("Goal", DUMMY)
            self.objects[handle].position = np.array([goal.x, goal.y, 0.0])
            self.objects[handle].rotation = rot_z(goal.yaw)

    # -- objects ------------------------------------------------------------------------

    def add_object(
        self,
        alias: str,
        kind: int,
        parent: int = -1,
        position: tuple[float, float, float] = (0.0, 0.0, 0.0),
        size: tuple[float, float, float] = (0.0, 0.0, 0.0),
    ) -> int:
        handle = next(self._handles)
        self.objects[handle] = SceneObject(
            handle, alias, kind, parent, np.array(position, dtype=float), np.eye(3), size=size
        )
        return handle

    def add_p3dx(self, pose: Pose, legacy: bool) -> int:
        """The P3DX model tree, its axle midpoint at ``pose``; returns the base handle."""
        prefix = "Pioneer_p3dx_" if legacy else ""
        base = self.add_object("Pioneer_p3dx" if legacy else "PioneerP3DX", SHAPE)
        self.objects[base].model_property = 0
        self.objects[base].size = (0.455, 0.381, 0.217)
        motor_z = WHEEL_RADIUS - BASE_HEIGHT
        motors = []
        for side, y in (("left", HALF_TRACK), ("right", -HALF_TRACK)):
            motor = self.add_object(
                f"{prefix}{side}Motor", JOINT, base, (self.axle_offset, y, motor_z)
            )
            self.add_object(
                f"{prefix}{side}Wheel",
                SHAPE,
                motor,
                size=(2 * WHEEL_RADIUS, 2 * WHEEL_RADIUS, 0.047),
            )
            motors.append(motor)
        for i in range(16):
            self.add_object(
                f"{prefix}ultrasonicSensor{i + 1}" if legacy else "ultrasonicSensor", SENSOR, base
            )
        script = None if legacy else self.add_object("Script", SCRIPT, base)
        axle = np.array([self.axle_offset, 0.0, motor_z])
        self.robots[base] = SimRobot(base, motors[0], motors[1], script, pose, axle, self.tilt)
        self._place_base(self.robots[base])
        return base

    def _place_base(self, robot: SimRobot) -> None:
        """The base object's pose from the robot's axle pose."""
        base = self.objects[robot.base]
        rotation = rot_z(robot.pose.yaw) @ robot.tilt
        axle_world = np.array([robot.pose.x, robot.pose.y, WHEEL_RADIUS])
        base.rotation = rotation
        base.position = axle_world - rotation @ robot.axle_in_base

    def _robot_from_base(self, robot: SimRobot) -> None:
        """The robot's axle pose after the base object was moved by a client."""
        rotation, position = self.world(robot.base)
        axle = position + rotation @ robot.axle_in_base
        robot.pose = Pose(
            float(axle[0]), float(axle[1]), math.atan2(rotation[1, 0], rotation[0, 0])
        )
        self._place_base(robot)  # back onto the floor, with the floor's tilt

    def get(self, handle: Any) -> SceneObject:
        if not isinstance(handle, int) or isinstance(handle, bool):
            raise StandinError(WRONG_TYPE)
        if handle not in self.objects:
            raise StandinError(OBJECT_MISSING)
        return self.objects[handle]

    def children(self, handle: int) -> list[SceneObject]:
        return [o for o in self.objects.values() if o.parent == handle]

    def tree(self, handle: int) -> Iterator[SceneObject]:
        """``handle`` and its descendants, depth first (scene order)."""
        yield self.objects[handle]
        for child in self.children(handle):
            yield from self.tree(child.handle)

    def scene_order(self) -> Iterator[SceneObject]:
        for root in self.children(-1):
            yield from self.tree(root.handle)

    def world(self, handle: int) -> tuple[Matrix, Matrix]:
        """(rotation, position) of an object in the world frame."""
        obj = self.objects[handle]
        if obj.parent == -1:
            return obj.rotation, obj.position
        parent_r, parent_p = self.world(obj.parent)
        return parent_r @ obj.rotation, parent_p + parent_r @ obj.position

    def frame(self, handle: Any, relative: Any) -> tuple[Matrix, Matrix]:
        """(rotation, position) of the frame an object's pose is relative to.

        A relative handle that is not an integer means the world frame, without an
        error: CoppeliaSim does the same, which is why clients must send ints.
        """
        if not isinstance(relative, int) or isinstance(relative, bool) or relative == -1:
            return np.eye(3), np.zeros(3)
        if relative == C["handle_parent"]:
            parent = self.get(handle).parent
            return self.world(parent) if parent != -1 else (np.eye(3), np.zeros(3))
        self.get(relative)
        return self.world(relative)

    def relative_pose(self, handle: Any, relative: Any) -> tuple[Matrix, Matrix]:
        self.get(handle)
        rotation, position = self.world(handle)
        frame_r, frame_p = self.frame(handle, relative)
        return frame_r.T @ rotation, frame_r.T @ (position - frame_p)

    def set_world(self, handle: int, rotation: Matrix, position: Matrix) -> None:
        obj = self.objects[handle]
        if obj.parent == -1:
            obj.rotation, obj.position = rotation, position
        else:
            parent_r, parent_p = self.world(obj.parent)
            obj.rotation, obj.position = parent_r.T @ rotation, parent_r.T @ (position - parent_p)
        if handle in self.robots:
            self._robot_from_base(self.robots[handle])

    def path(self, handle: int) -> str:
        """The full path, with ``[i]`` where siblings share an alias."""
        parts = []
        obj: SceneObject | None = self.objects[handle]
        while obj is not None:
            same = [o.handle for o in self.children(obj.parent) if o.alias == obj.alias]
            index = same.index(obj.handle)
            parts.append(obj.alias + (f"[{index}]" if index > 0 else ""))
            obj = self.objects.get(obj.parent)
        return "/" + "/".join(reversed(parts))

    def find(self, path: str, index: int = 0) -> int:
        """The handle at an absolute path, or -1.

        Each segment names a child by alias (``alias[i]``: the i-th sibling of that
        alias); the first segment may also name a unique alias anywhere in the scene
        and later ones any descendant, as CoppeliaSim's shortened paths allow.
        """
        if not path.startswith("/") or path == "/":
            return -1
        current = -1
        for depth, segment in enumerate(path[1:].split("/")):
            match = _SEGMENT.match(segment)
            if match is None:
                return -1
            alias, nth = match.group(1), int(match.group(2) or 0)
            direct = [o for o in self.children(current) if o.alias == alias]
            if not direct:
                if current == -1:
                    direct = [o for o in self.scene_order() if o.alias == alias]
                else:
                    direct = [o for o in list(self.tree(current))[1:] if o.alias == alias]
            if depth == path.count("/") - 1:
                nth += index
            if nth >= len(direct):
                return -1
            current = direct[nth].handle
        return current

    def remove(self, handle: int) -> None:
        obj = self.objects[handle]
        for child in self.children(handle):
            rotation, position = self.world(child.handle)
            child.parent = obj.parent
            self.set_world(child.handle, rotation, position)
        del self.objects[handle]
        self.robots.pop(handle, None)
        self.snapshot.pop(handle, None)

    # -- simulation ---------------------------------------------------------------------

    def request_start(self) -> int:
        if self.state == PAUSED:
            self.state = RUNNING
            return 1
        if self.state != STOPPED or self.pending is not None:
            return 0
        self.snapshot = {h: (o.rotation.copy(), o.position.copy()) for h, o in self.objects.items()}
        self.robot_snapshot = {h: r.pose for h, r in self.robots.items()}
        self.pending = (RUNNING, 2)  # running as from the second request after this one
        return 1

    def request_stop(self) -> int:
        if self.state == STOPPED or (self.pending is not None and self.pending[0] == STOPPED):
            return 0  # stopped, or stopping already
        self.stop_requests += 1
        self.pause_at_step_end = False
        self.state = LAST_BEFORE_STOP
        self.pending = (STOPPED, 2)  # the next request still sees "last before stop"
        return 1

    def request_pause(self, in_step: bool = False) -> int:
        """Pause a running simulation: at once, or, ``in_step`` (a step is under way),
        once that step is made (CoppeliaSim pauses between simulation steps)."""
        if self.state != RUNNING:
            return 0
        if in_step:
            self.pause_at_step_end = True
        else:
            self.state = PAUSED
        return 1

    def tick(self, held: bool = False) -> None:
        """A request arrived: a pending start or stop may now take effect.

        ``pending = (state, n)``: the n-th request from now sees ``state``. ``held``: a
        client that holds a stepping level has not asked for the next step; the last
        simulation pass before a stop is a step too, and waits for it (the add-on's
        ``sysCall_actuation``), so a pending stop does not progress.
        """
        if self.pending is None:
            return
        target, left = self.pending
        if target == STOPPED and held:
            return
        if left > 1:
            self.pending = (target, left - 1)
            return
        self.pending = None
        self.state = target
        if target == STOPPED:
            self._restore()

    def _restore(self) -> None:
        """What a stop does: time back to 0, objects back to their poses at the start."""
        self.poses_at_stop = {h: r.pose for h, r in self.robots.items()}
        self.steps = 0
        for handle, (rotation, position) in self.snapshot.items():
            if handle in self.objects:
                self.objects[handle].rotation, self.objects[handle].position = rotation, position
        for handle, pose in self.robot_snapshot.items():
            if handle in self.robots:
                self.robots[handle].pose = pose
                self._place_base(self.robots[handle])
        for obj in self.objects.values():
            obj.joint_velocity = 0.0

    @property
    def running(self) -> bool:
        return self.state == RUNNING

    def advance(self) -> None:
        """One simulation step: the models' scripts, then the physics steps."""
        if not self.running:
            return
        for robot in self.robots.values():
            if self._script_active(robot):
                self.objects[robot.left].joint_target_velocity = SCRIPT_SPEED
                self.objects[robot.right].joint_target_velocity = SCRIPT_SPEED
                self.script_overrides += 1
        substeps = max(1, round(self.dt / self.physics_dt))
        for robot in self.robots.values():
            left, right = self.objects[robot.left], self.objects[robot.right]
            for joint in (left, right):
                limit = joint.joint_max_velocity
                joint.joint_velocity = max(-limit, min(limit, joint.joint_target_velocity))
            v = WHEEL_RADIUS * (right.joint_velocity + left.joint_velocity) / 2.0
            omega = WHEEL_RADIUS * (right.joint_velocity - left.joint_velocity) / (2.0 * HALF_TRACK)
            h = self.dt / substeps
            for _ in range(substeps):
                robot.pose = integrate_arc(robot.pose, v, omega, h)
                for joint in (left, right):
                    joint.joint_angle = math.remainder(
                        joint.joint_angle + joint.joint_velocity * h, math.tau
                    )
            self._place_base(robot)
        self.steps += 1
        self.total_steps += 1
        if self.pause_at_step_end:
            self.pause_at_step_end = False
            self.state = PAUSED

    def _script_active(self, robot: SimRobot) -> bool:
        if robot.script is not None and robot.script not in self.objects:
            return False  # the script object was removed
        return not self.objects[robot.base].model_property & SCRIPTS_INACTIVE

    @property
    def time(self) -> float:
        return self.steps * self.dt
