"""A run folder written as a ROS 2 bag (MCAP storage, CDR messages) or one ``.mcap`` file.

The trace is read from ``trace.csv`` chunk by chunk while the messages are written
(:meth:`~posectl.record.trace.Trace.read_csv_chunks`): a run of any length costs the
memory of one chunk and of the thinned ``/plan``. The bag is written by ``rosbags``
into a temporary folder beside the target and renamed into place when complete, so a
failed export leaves no half bag and an earlier one untouched. The sim time ``t`` is
both every message's log time and its header stamp; the run's summary (with its
configuration) is in the bag's metadata (``custom_data``, in ``metadata.yaml`` and in
the MCAP file's ``rosbag2`` metadata record).
"""

from __future__ import annotations

import json
import math
import os
import shutil
from collections.abc import Callable, Iterable
from pathlib import Path

from rosbags.interfaces import Connection
from rosbags.rosbag2 import StoragePlugin, Writer

from ..errors import ConfigError
from ..record.files import SUMMARY, TRACE
from ..record.outdir import MANIFEST, OutputFolder, ResultFiles, commit, os_cause, temp_path
from ..record.readback import check_trace_csv, read_summary
from ..record.summary import RunSummary
from ..record.trace import Trace
from ..robot import DiffDriveRobot
from .names import COLUMNS_KEY, CONFIG_KEY, DEFAULT_NAMES, FORMATS, SUMMARY_KEY
from .topics import LATCHED, PER_ROW, TOPICS, TYPESTORE, Messages, stamp_ns
from .urdf import p3dx_urdf

__all__ = [
    "COLUMNS_KEY",
    "CONFIG_KEY",
    "PLAN_POSES",
    "SUMMARY_KEY",
    "export_into",
    "export_run",
    "write_bag",
]

PLAN_POSES = 4096
"""The most poses of ``/plan``: every k-th row, k doubling as the run grows, and the
last row (a 10⁶-step path would be a 100 MB message)."""


class _Thinned:
    """Every ``stride``-th row's stamp and true pose, the stride doubling whenever more
    than :data:`PLAN_POSES` are kept, and the last row."""

    def __init__(self) -> None:
        self.stride, self.rows = 1, 0
        self.kept: list[tuple[int, tuple[float, float, float]]] = []
        self.last: tuple[int, tuple[float, float, float]] | None = None

    def take(self, ns: int, pose: tuple[float, float, float]) -> None:
        if self.rows % self.stride == 0:
            self.kept.append((ns, pose))
            if len(self.kept) > PLAN_POSES:
                self.kept = self.kept[::2]
                self.stride *= 2
        self.last = (ns, pose)
        self.rows += 1

    def poses(self) -> list[tuple[int, tuple[float, float, float]]]:
        if self.last is not None and (not self.kept or self.kept[-1] != self.last):
            return [*self.kept, self.last]
        return list(self.kept)


def write_bag(
    bag: Path, chunks: Iterable[Trace], summary: RunSummary, columns: Iterable[str]
) -> int:
    """Write the bag folder ``bag`` (new) from the trace ``chunks`` (consumed one at a
    time) and the run's ``summary``; ``columns`` are the trace's; returns the number of
    trace rows written."""
    robot = summary.robot
    writer = Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP)
    content = json.loads(summary.to_json())  # NaN as null, as in summary.json
    config = content.pop("config", {})
    writer.set_custom_data(SUMMARY_KEY, json.dumps(content, separators=(",", ":")))
    writer.set_custom_data(CONFIG_KEY, json.dumps(config, separators=(",", ":")))
    writer.set_custom_data(COLUMNS_KEY, ",".join(columns))
    with writer:

        def connect(name: str) -> Connection:
            topic = next(t for t in TOPICS if t.name == name)
            qos = [LATCHED] if topic.latched else []
            return writer.add_connection(
                name, topic.msgtype, typestore=TYPESTORE, offered_qos_profiles=qos
            )

        return _write_rows(writer, connect, chunks, summary, robot)


def _write_rows(
    writer: Writer, add: Callable[[str], Connection], chunks: Iterable[Trace],
    summary: RunSummary, robot: DiffDriveRobot,
) -> int:  # fmt: skip
    """The messages of every row, then ``/plan``; returns the rows written."""
    write = writer.write
    first = True
    rows = 0
    plan = _Thinned()
    angles = [0.0, 0.0]
    last: tuple[int, float, float] | None = None  # stamp, wheel speeds of the row before
    per_row: dict[str, Connection] = {}
    truth = False
    for chunk in chunks:
        if not len(chunk):
            continue
        if first:
            ns0 = stamp_ns(float(chunk["t"][0]))
            goal = summary.goal
            write(add("/robot_description"), ns0, Messages.text(p3dx_urdf(robot)))
            write(add("/goal_pose"), ns0, Messages.pose_stamped(ns0, goal.x, goal.y, goal.yaw))
            truth = chunk.has("x_true")
            for name in PER_ROW:
                if name != "/ground_truth" or truth:
                    per_row[name] = add(name)
            first = False
        measured = chunk.has("phi_r_meas") and chunk.has("phi_l_meas")
        t = chunk["t"].tolist()
        x, y, yaw = chunk["x"].tolist(), chunk["y"].tolist(), chunk["yaw"].tolist()
        tx, ty, tyaw = (column.tolist() for column in chunk.true_pose())
        e_x, e_y, e_yaw = chunk["e_x"].tolist(), chunk["e_y"].tolist(), chunk["e_yaw"].tolist()
        sent_r, sent_l = chunk["phi_r_n"].tolist(), chunk["phi_l_n"].tolist()
        if measured:
            meas_r, meas_l = chunk["phi_r_meas"].tolist(), chunk["phi_l_meas"].tolist()
        else:
            meas_r, meas_l = sent_r, sent_l
        v_sent, w_sent = (c.tolist() for c in chunk.sent_velocity(robot))
        v_meas, w_meas = robot.forward(
            chunk["phi_r_meas"] if measured else chunk["phi_r_n"],
            chunk["phi_l_meas"] if measured else chunk["phi_l_n"],
        )
        v_meas, w_meas = v_meas.tolist(), w_meas.tolist()
        tf, odom, cmd = per_row["/tf"], per_row["/odom"], per_row["/cmd_vel"]
        joints, commands = per_row["/joint_states"], per_row["/joint_commands"]
        ex, ey, eyaw, dist = (per_row[n] for n in ("/error/x", "/error/y", "/error/yaw",
                                                   "/error/distance"))  # fmt: skip
        ground = per_row.get("/ground_truth")
        for i in range(len(t)):
            ns = stamp_ns(t[i])
            if last is not None:  # each wheel turned at the speed of the row before
                dt = (ns - last[0]) * 1e-9
                angles[0] += last[1] * dt
                angles[1] += last[2] * dt
            last = (ns, meas_r[i], meas_l[i])
            write(tf, ns, Messages.tf(ns, (x[i], y[i], yaw[i]), (angles[0], angles[1]), robot))
            write(odom, ns, Messages.odometry(ns, x[i], y[i], yaw[i], v_meas[i], w_meas[i]))
            if ground is not None:
                write(ground, ns, Messages.odometry(ns, tx[i], ty[i], tyaw[i], v_meas[i],
                                                    w_meas[i]))  # fmt: skip
            write(cmd, ns, Messages.twist(v_sent[i], w_sent[i]))
            write(joints, ns, Messages.joints(ns, (meas_r[i], meas_l[i]), (angles[0], angles[1])))
            write(commands, ns, Messages.joints(ns, (sent_r[i], sent_l[i]), None))
            write(ex, ns, Messages.number(e_x[i]))
            write(ey, ns, Messages.number(e_y[i]))
            write(eyaw, ns, Messages.number(e_yaw[i]))
            write(dist, ns, Messages.number(math.hypot(e_x[i], e_y[i])))
            plan.take(ns, (tx[i], ty[i], tyaw[i]))
        rows += len(t)
    if rows:
        kept = plan.poses()
        end = kept[-1][0]
        write(add("/plan"), end, Messages.path(end, [k[0] for k in kept], [k[1] for k in kept]))
    return rows


def _columns(trace_csv: Path) -> list[str]:
    """The trace columns of ``trace.csv`` (its first row, as the trace names them)."""
    return list(next(Trace.read_csv_chunks(trace_csv, rows=1)).columns)


def _fsync_tree(folder: Path) -> None:
    for path in folder.iterdir():
        if path.is_file():
            fd = os.open(path, os.O_RDONLY | os.O_CLOEXEC)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)


def _target(run_folder: Path, target: Path | None, fmt: str) -> Path:
    """Where the export goes, checked before anything is written."""
    if fmt not in FORMATS:
        raise ConfigError(f"--format {fmt!r}: not a format; expected one of {', '.join(FORMATS)}")
    path = run_folder / DEFAULT_NAMES[fmt] if target is None else target
    shown = repr(str(path))
    if not path.parent.is_dir():
        raise ConfigError(f"-o {shown}: no such folder {str(path.parent)!r}")
    if fmt == "mcap":
        if path.suffix != ".mcap":
            raise ConfigError(f"-o {shown}: an MCAP file's name ends in .mcap")
        if path.exists() and not path.is_file():
            raise ConfigError(f"-o {shown}: exists and is not a file")
    elif path.exists() and not (path / "metadata.yaml").is_file():
        # an earlier bag is replaced; anything else is not ours to remove
        raise ConfigError(f"-o {shown}: exists and is not a ROS 2 bag folder")
    return path


def _replace_folder(new: Path, path: Path) -> None:
    """Put the complete folder ``new`` in place of ``path`` (an earlier bag, if any, is
    removed once the new one is in place)."""
    old = None
    if path.exists():
        old = temp_path(path).with_name(temp_path(path).name + "-old")
        os.replace(path, old)
    try:
        os.replace(new, path)
    except BaseException:
        if old is not None:
            os.replace(old, path)
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def export_into(files: ResultFiles, run_folder: Path, target: Path, fmt: str) -> bool:
    """Export the checked run in ``run_folder`` to ``target`` in format ``fmt``,
    recorded in ``files`` (written, or missing with its cause); True when written."""
    summary = RunSummary.from_json((run_folder / SUMMARY).read_text(encoding="utf-8-sig"))
    work = temp_path(target)
    try:
        files.prepare()
        shutil.rmtree(work, ignore_errors=True)
        work.mkdir()
        bag = work / (target.name if fmt == "rosbag2" else target.stem)
        chunks = Trace.read_csv_chunks(run_folder / TRACE)
        write_bag(bag, chunks, summary, _columns(run_folder / TRACE))
        _fsync_tree(bag)
        if fmt == "mcap":
            commit(bag / f"{bag.name}.mcap", target, sync=False)
            written = [target]
        else:
            _replace_folder(bag, target)
            written = sorted(target.iterdir())
    except Exception as exc:
        files.fail(target, os_cause(exc))
        return False
    finally:
        shutil.rmtree(work, ignore_errors=True)
    files.missing.pop(target, None)
    files.record(written)
    return True


def export_run(run_folder: Path, target: Path | None = None, *, fmt: str = "rosbag2") -> Path:
    """Export the run folder ``run_folder`` (``summary.json`` and ``trace.csv``) as a
    ROS 2 bag folder (``fmt="rosbag2"``) or one MCAP file (``fmt="mcap"``) at
    ``target`` (default: ``rosbag2/`` or ``run.mcap`` in the run folder); returns it.

    Raises
    ------
    ConfigError
        Not a run folder, a damaged one (one line naming file, line, problem), an
        unknown format or a target that cannot be one.
    WriteError
        The bag could not be written (nothing is left of it; an earlier one stays).
    """
    if not run_folder.is_dir():
        raise ConfigError(f"run folder {str(run_folder)!r}: no such folder")
    for name in (SUMMARY, TRACE):
        if not (run_folder / name).is_file():
            raise ConfigError(
                f"run folder {str(run_folder)!r}: no {name} (not a posectl run folder?)"
            )
    path = _target(run_folder, target, fmt)
    read_summary(run_folder / SUMMARY)
    check_trace_csv(run_folder / TRACE)
    # Into a posectl results folder: hold it and list the bag in its manifest.
    ours = (path.parent / MANIFEST).exists()
    files = OutputFolder.update(path.parent) if ours else ResultFiles(path.parent)
    try:
        export_into(files, run_folder, path, fmt)
        files.check()
    finally:
        if isinstance(files, OutputFolder):
            files.release()
    return path
