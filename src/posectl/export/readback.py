"""A ROS 2 bag or MCAP file read back as the record the views take (a trace and a
summary), so that ``posectl plot`` and ``posectl animate`` draw it as they draw a run.

What is needed: ``/odom`` (nav_msgs/Odometry), or else ``/tf`` transforms to
``base_link``, and ``/goal_pose`` (geometry_msgs/PoseStamped; the last one counts).
One trace row per pose message, ``t`` its stamp from the first; the errors are
computed from the poses and the goal (``BatchTrace``'s formulas). The wheel speeds sent
are ``/joint_commands`` where the bag has them, else the inverse kinematics of
``/cmd_vel``, else of the odometry's twist, each held from its last message; R and L
come from ``/robot_description`` (:func:`~posectl.export.urdf.wheels_of_urdf`), else
the P3DX's. A posectl bag's summary is its own (its metadata); another bag's is
computed from the trace. Every regime reads ``translate``: a bag does not say.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import ConfigError
from ..geometry import Pose, end_errors, wrap_angles
from ..record.files import RunFiles
from ..record.summary import RunSummary
from ..record.trace import Trace
from ..robot import P3DX, DiffDriveRobot
from .names import COLUMNS_KEY, CONFIG_KEY, SUMMARY_KEY
from .urdf import BASE_FRAME, WHEEL_JOINTS, wheels_of_urdf

__all__ = ["is_recording", "load_recording"]

Array = NDArray[np.float64]


def is_recording(path: Path) -> bool:
    """True when ``path`` is a ROS 2 bag folder (``metadata.yaml``) or an ``.mcap`` file."""
    return (path.is_dir() and (path / "metadata.yaml").is_file()) or (
        path.is_file() and path.suffix == ".mcap"
    )


def _yaw(q: Any) -> float:
    """The yaw (rad) of a quaternion (x, y, z, w)."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def _ns(stamp: Any) -> int:
    """A ``builtin_interfaces/Time`` as integer nanoseconds (a float of seconds since
    1970 would keep only about 0.2 µs)."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


class _Series:
    """Stamped values of one topic (stamp ns, values)."""

    def __init__(self) -> None:
        self.t: list[int] = []
        self.values: list[tuple[float, ...]] = []

    def add(self, t: int, *values: float) -> None:
        self.t.append(t)
        self.values.append(values)

    def held(self, t: NDArray[np.int64]) -> Array | None:
        """The values at the times ``t``, each held from the last message at or
        before it (the first message's before it); None without messages."""
        if not self.t:
            return None
        index = np.searchsorted(np.array(self.t), t, side="right") - 1
        return np.array(self.values, dtype=float)[np.clip(index, 0, None)]


def _read(path: Path) -> tuple[dict[str, _Series], dict[str, str], str | None]:
    """The series of the topics the views use, the bag's custom data, the URDF."""
    from rosbags.highlevel import AnyReader

    series = {name: _Series() for name in ("odom", "tf", "cmd", "commands", "joints", "goal")}
    urdf: str | None = None
    with AnyReader([path]) as reader:
        custom = _custom_data(reader, path)
        wanted = [c for c in reader.connections if c.topic in _TOPICS]
        for connection, log_ns, raw in reader.messages(connections=wanted):
            message: Any = reader.deserialize(raw, connection.msgtype)
            kind = _TOPICS[connection.topic]
            if kind == "urdf":
                urdf = str(message.data)
            elif kind == "odom":
                pose, twist = message.pose.pose, message.twist.twist
                series["odom"].add(
                    _ns(message.header.stamp), pose.position.x, pose.position.y,
                    _yaw(pose.orientation), twist.linear.x, twist.angular.z,
                )  # fmt: skip
            elif kind == "tf":
                for transform in message.transforms:
                    if transform.child_frame_id.lstrip("/") == BASE_FRAME:
                        move, turn = transform.transform.translation, transform.transform.rotation
                        series["tf"].add(_ns(transform.header.stamp), move.x, move.y,
                                         _yaw(turn))  # fmt: skip
            elif kind == "goal":
                pose = message.pose
                series["goal"].add(_ns(message.header.stamp), pose.position.x,
                                   pose.position.y, _yaw(pose.orientation))  # fmt: skip
            elif kind == "cmd":
                series["cmd"].add(log_ns, message.linear.x, message.angular.z)
            elif kind in ("commands", "joints"):
                names = list(message.name)
                if all(name in names for name in WHEEL_JOINTS) and len(message.velocity):
                    right, left = (names.index(name) for name in WHEEL_JOINTS)
                    series[kind].add(_ns(message.header.stamp),
                                     message.velocity[right], message.velocity[left])  # fmt: skip
    return series, custom, urdf


_TOPICS = {
    "/robot_description": "urdf", "/odom": "odom", "/tf": "tf", "/goal_pose": "goal",
    "/cmd_vel": "cmd", "/joint_commands": "commands", "/joint_states": "joints",
}  # fmt: skip


def _custom_data(reader: Any, path: Path) -> dict[str, str]:
    """The bag's ``custom_data``: from metadata.yaml (rosbags reads it), or from the
    ``rosbag2`` metadata record of a lone MCAP file (which rosbags does not read)."""
    for bag in getattr(reader, "readers", []):
        storage = getattr(bag, "storage", None)  # rosbags keeps custom_data there
        custom = getattr(getattr(storage, "metadata", None), "custom", None)
        if isinstance(custom, dict):
            return {str(k): str(v) for k, v in custom.items()}
    if not path.is_file():
        return {}
    from mcap.reader import make_reader
    from ruamel.yaml import YAML

    with path.open("rb") as stream:
        for record in make_reader(stream).iter_metadata():
            if record.name == "rosbag2" and "serialized_metadata" in record.metadata:
                info = YAML(typ="safe").load(record.metadata["serialized_metadata"])
                custom = info.get("custom_data") if isinstance(info, dict) else None
                if isinstance(custom, dict):
                    return {str(k): str(v) for k, v in custom.items()}
    return {}


def _trace(
    series: dict[str, _Series], robot: DiffDriveRobot, path: Path, measured_ok: bool
) -> Trace:
    odom = series["odom"] if series["odom"].t else series["tf"]
    if not odom.t:
        raise ConfigError(f"{str(path)!r}: no /odom and no /tf to base_link: no poses to draw")
    if not series["goal"].t:
        raise ConfigError(f"{str(path)!r}: no /goal_pose: the errors need the goal")
    stamps = np.array(odom.t, dtype=np.int64)
    t = (stamps - stamps[0]) * 1e-9
    values = np.array(odom.values, dtype=float)
    x, y, yaw = values[:, 0], values[:, 1], values[:, 2]
    goal = series["goal"].values[-1]
    sent = series["commands"].held(stamps)
    if sent is None:
        twist = series["cmd"].held(stamps)
        if twist is None:
            twist = values[:, 3:5] if values.shape[1] >= 5 else np.zeros((len(t), 2))
        sent = np.column_stack(robot.inverse(twist[:, 0], twist[:, 1]))
    data: dict[str, Any] = {
        "t": t, "x": x, "y": y, "yaw": yaw,
        "e_x": goal[0] - x, "e_y": goal[1] - y, "e_yaw": wrap_angles(goal[2] - yaw),
        "phi_r_n": sent[:, 0], "phi_l_n": sent[:, 1],
        # the speeds before normalization are not in a bag: the sent ones stand in
        "phi_r": sent[:, 0], "phi_l": sent[:, 1],
        "mode": np.zeros(len(t), dtype=np.int8),
    }  # fmt: skip
    data["v"], data["omega"] = robot.forward(sent[:, 0], sent[:, 1])
    measured = series["joints"].held(stamps) if measured_ok else None
    if measured is not None:
        data["phi_r_meas"], data["phi_l_meas"] = measured[:, 0], measured[:, 1]
    return Trace.from_columns(data)


def _summary_of(trace: Trace, custom: dict[str, str], robot: DiffDriveRobot,
                goal: tuple[float, ...], path: Path) -> RunSummary:  # fmt: skip
    """The run's own summary (a posectl bag), else one computed from the trace."""
    if SUMMARY_KEY in custom:
        try:
            data = json.loads(custom[SUMMARY_KEY])
            data["config"] = json.loads(custom.get(CONFIG_KEY, "{}"))
            return RunSummary.from_dict(data, trace)
        except (ValueError, TypeError, AttributeError) as exc:
            raise ConfigError(
                f"{str(path)!r}: {SUMMARY_KEY} is not a posectl summary ({exc})"
            ) from None
    x, y, yaw = (float(column[-1]) for column in trace.true_pose())
    final, target = Pose(x, y, yaw), Pose(float(goal[0]), float(goal[1]), float(goal[2]))
    position, heading = end_errors(final.as_row(), target.as_row())
    first = Pose(*(float(column[0]) for column in trace.true_pose()))
    return RunSummary(
        reached=False, reason="recorded", detail=f"read from {path.name}",
        time_s=float(trace["t"][-1]), steps=len(trace), start=first, goal=target, final=final,
        position_error_m=float(position[0]), heading_error_deg=math.degrees(float(heading[0])),
        path_length_m=trace.path_length(), max_wheel_speed_rad_s=trace.max_wheel_speed(),
        backend="bag", backend_info={}, formulation="?", robot=robot, wall_time_s=math.nan,
    )  # fmt: skip


def load_recording(path: Path) -> RunFiles:
    """A ROS 2 bag folder or ``.mcap`` file read back as a run (trace and summary).

    Raises
    ------
    ConfigError
        Not readable as a bag (one line: the path and the cause), or without the
        poses or the goal the views need.
    """
    if not path.exists():
        raise ConfigError(f"{str(path)!r}: no such file or folder")
    try:
        series, custom, urdf = _read(path)
    except ConfigError:
        raise
    except Exception as exc:  # rosbags and its storages raise many kinds
        cause = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ConfigError(
            f"{str(path)!r}: not a readable ROS 2 bag or MCAP file ({cause})"
        ) from None
    wheels = wheels_of_urdf(urdf) if urdf is not None else None
    robot = P3DX
    if wheels is not None:
        robot = DiffDriveRobot(P3DX.name, wheels[0], wheels[1], P3DX.max_wheel_speed)
    # /joint_states is measured unless a posectl bag says its trace measured nothing
    columns = custom.get(COLUMNS_KEY)
    trace = _trace(series, robot, path, columns is None or "phi_r_meas" in columns.split(","))
    summary = _summary_of(trace, custom, robot, series["goal"].values[-1], path)
    return RunFiles(summary, trace, path)
