"""The topics of a run's bag and their messages: one place that names them.

Every message is built with ``rosbags``' own type store (ROS 2 Jazzy's definitions,
embedded in the bag so that no reader needs ROS installed) and serialized as CDR.
Frames: ``odom`` is posectl's world frame (the poses of the trace), ``base_link`` the
robot (:mod:`posectl.export.urdf`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability
from rosbags.interfaces import QosTime as _QosTime
from rosbags.typesys import Stores, get_typestore

from ..robot import DiffDriveRobot
from .urdf import BASE_FRAME, WHEEL_JOINTS, wheel_link

__all__ = [
    "LATCHED",
    "ODOM_FRAME",
    "PER_ROW",
    "TOPICS",
    "TYPESTORE",
    "Messages",
    "Topic",
    "stamp_ns",
]

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
"""The message definitions (ROS 2 Jazzy), from rosbags."""

ODOM_FRAME = "odom"
"""The fixed frame of every pose: posectl's world frame."""

_DEFAULT = _QosTime(2147483647, 4294967295)  # rmw's "infinite"
LATCHED = Qos(
    QosHistory.KEEP_LAST, 1, QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL,
    _DEFAULT, _DEFAULT, QosLiveliness.AUTOMATIC, _DEFAULT, False,
)  # fmt: skip
"""Transient-local QoS (what robot_state_publisher offers on ``/robot_description``):
a subscriber that comes later still gets the message."""


@dataclass(frozen=True)
class Topic:
    """A topic of the bag: its name, ROS type, when it is written, what it carries."""

    name: str
    msgtype: str
    when: str
    carries: str
    latched: bool = False


TOPICS: tuple[Topic, ...] = (
    Topic("/robot_description", "std_msgs/msg/String", "once, at the start",
          "the URDF of the P3DX with the run's R and L", latched=True),
    Topic("/goal_pose", "geometry_msgs/msg/PoseStamped", "once, at the start",
          "the goal (frame odom)", latched=True),
    Topic("/tf", "tf2_msgs/msg/TFMessage", "each row",
          "odom → base_link: the pose x, y, yaw; base_link → each wheel, turned by its angle"),
    Topic("/odom", "nav_msgs/msg/Odometry", "each row",
          "pose x, y, yaw; twist v, ω of the wheels' speeds (measured where measured)"),
    Topic("/ground_truth", "nav_msgs/msg/Odometry", "each row, where the backend dead-reckons",
          "the true pose (x_true, y_true, yaw_true)"),
    Topic("/cmd_vel", "geometry_msgs/msg/Twist", "each row",
          "v, ω sent: the forward kinematics of the wheel speeds sent"),
    Topic("/joint_states", "sensor_msgs/msg/JointState", "each row",
          "the wheels: speed measured (where the backend measures it, else the speed "
          "sent) and angle"),
    Topic("/joint_commands", "sensor_msgs/msg/JointState", "each row",
          "the wheel speeds sent, phi_r_n and phi_l_n"),
    Topic("/error/x", "std_msgs/msg/Float64", "each row", "e_x, m"),
    Topic("/error/y", "std_msgs/msg/Float64", "each row", "e_y, m"),
    Topic("/error/yaw", "std_msgs/msg/Float64", "each row", "e_yaw, rad"),
    Topic("/error/distance", "std_msgs/msg/Float64", "each row", "√(e_x² + e_y²), m"),
    Topic("/plan", "nav_msgs/msg/Path", "once, at the end",
          "the driven path (true pose), at most 4096 rows of it"),
)  # fmt: skip
"""Every topic a posectl bag may hold, in the order they are added."""

PER_ROW = tuple(topic.name for topic in TOPICS if topic.when.startswith("each row"))
"""The topics with one message per trace row."""

_t = TYPESTORE.types
_Time, _Header = _t["builtin_interfaces/msg/Time"], _t["std_msgs/msg/Header"]
_Point, _Quaternion = _t["geometry_msgs/msg/Point"], _t["geometry_msgs/msg/Quaternion"]
_Pose, _PoseStamped = _t["geometry_msgs/msg/Pose"], _t["geometry_msgs/msg/PoseStamped"]
_Vector3, _Twist = _t["geometry_msgs/msg/Vector3"], _t["geometry_msgs/msg/Twist"]
_Transform = _t["geometry_msgs/msg/Transform"]
_TransformStamped = _t["geometry_msgs/msg/TransformStamped"]
_PoseCov = _t["geometry_msgs/msg/PoseWithCovariance"]
_TwistCov = _t["geometry_msgs/msg/TwistWithCovariance"]
_Odometry, _TFMessage = _t["nav_msgs/msg/Odometry"], _t["tf2_msgs/msg/TFMessage"]
_Path, _JointState = _t["nav_msgs/msg/Path"], _t["sensor_msgs/msg/JointState"]
_String, _Float64 = _t["std_msgs/msg/String"], _t["std_msgs/msg/Float64"]
_ZERO_COV = np.zeros(36)
_NO_VALUES = np.zeros(0)
_serialize = TYPESTORE.serialize_cdr


def stamp_ns(t_s: float) -> int:
    """A time in seconds as integer nanoseconds (the bag's log time)."""
    return round(t_s * 1e9)


def _header(ns: int, frame: str) -> Any:
    return _Header(_Time(ns // 1_000_000_000, ns % 1_000_000_000), frame)


def _pose(x: float, y: float, yaw: float) -> Any:
    return _Pose(_Point(x, y, 0.0), _Quaternion(0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)))


class Messages:
    """The serialized (CDR) messages of the topics, built from numbers in SI units."""

    @staticmethod
    def text(text: str) -> bytes:
        """``std_msgs/String``."""
        return bytes(_serialize(_String(text), "std_msgs/msg/String"))

    @staticmethod
    def pose_stamped(ns: int, x: float, y: float, yaw: float) -> bytes:
        """``geometry_msgs/PoseStamped`` in ``odom``: x, y (m), yaw (rad)."""
        message = _PoseStamped(_header(ns, ODOM_FRAME), _pose(x, y, yaw))
        return bytes(_serialize(message, "geometry_msgs/msg/PoseStamped"))

    @staticmethod
    def tf(ns: int, pose: tuple[float, float, float], wheels: tuple[float, float],
           robot: DiffDriveRobot) -> bytes:  # fmt: skip
        """``tf2_msgs/TFMessage``: odom → base_link (x m, y m, yaw rad), and base_link →
        each wheel turned by its angle (rad; right, left) about y at its joint, as
        robot_state_publisher sends from ``/joint_states``."""
        x, y, yaw = pose
        header = _header(ns, ODOM_FRAME)
        transforms = [_TransformStamped(header, BASE_FRAME, _Transform(
            _Vector3(x, y, 0.0), _Quaternion(0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))
        ))]  # fmt: skip
        base = _header(ns, BASE_FRAME)
        for name, side, angle in zip(WHEEL_JOINTS, (-1.0, 1.0), wheels, strict=True):
            turn = _Quaternion(0.0, math.sin(angle / 2), 0.0, math.cos(angle / 2))
            at = _Vector3(0.0, side * robot.half_track, robot.wheel_radius)
            transforms.append(_TransformStamped(base, wheel_link(name), _Transform(at, turn)))
        return bytes(_serialize(_TFMessage(transforms), "tf2_msgs/msg/TFMessage"))

    @staticmethod
    def odometry(ns: int, x: float, y: float, yaw: float, v: float, omega: float) -> bytes:
        """``nav_msgs/Odometry``: the pose in ``odom``, the twist (v m/s, ω rad/s) in
        ``base_link``; covariances unknown (zero)."""
        twist = _Twist(_Vector3(v, 0.0, 0.0), _Vector3(0.0, 0.0, omega))
        message = _Odometry(
            _header(ns, ODOM_FRAME), BASE_FRAME,
            _PoseCov(_pose(x, y, yaw), _ZERO_COV), _TwistCov(twist, _ZERO_COV),
        )  # fmt: skip
        return bytes(_serialize(message, "nav_msgs/msg/Odometry"))

    @staticmethod
    def twist(v: float, omega: float) -> bytes:
        """``geometry_msgs/Twist``: v (m/s) along x, ω (rad/s) about z."""
        message = _Twist(_Vector3(v, 0.0, 0.0), _Vector3(0.0, 0.0, omega))
        return bytes(_serialize(message, "geometry_msgs/msg/Twist"))

    @staticmethod
    def joints(ns: int, speeds: tuple[float, float], angles: tuple[float, float] | None) -> bytes:
        """``sensor_msgs/JointState`` of the wheels (right, left): speeds (rad/s) and,
        when given, angles (rad)."""
        position = np.array(angles) if angles is not None else _NO_VALUES
        message = _JointState(
            _header(ns, ""), list(WHEEL_JOINTS), position, np.array(speeds), _NO_VALUES
        )
        return bytes(_serialize(message, "sensor_msgs/msg/JointState"))

    @staticmethod
    def number(value: float) -> bytes:
        """``std_msgs/Float64``."""
        return bytes(_serialize(_Float64(value), "std_msgs/msg/Float64"))

    @staticmethod
    def path(ns: int, stamps_ns: list[int], poses: list[tuple[float, float, float]]) -> bytes:
        """``nav_msgs/Path`` in ``odom`` stamped ``ns``: the poses (x m, y m, yaw rad)
        with their own stamps."""
        message = _Path(
            _header(ns, ODOM_FRAME),
            [
                _PoseStamped(_header(stamp, ODOM_FRAME), _pose(*pose))
                for stamp, pose in zip(stamps_ns, poses, strict=True)
            ],
        )
        return bytes(_serialize(message, "nav_msgs/msg/Path"))
