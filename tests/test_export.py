"""Runs exported as ROS 2 bags and MCAP files (docs/export.md), read back by two
independent readers (rosbags' AnyReader, and mcap with the mcap_ros2 decoder), by
Rerun, and by ``posectl plot`` / ``posectl animate``."""

from __future__ import annotations

import json
import math
import re
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from _viz_fixtures import SavedRun

from posectl.cli import main
from posectl.config import load_config
from posectl.export import load_recording
from posectl.export.bag import PLAN_POSES, _Thinned, write_bag
from posectl.export.topics import PER_ROW, TOPICS
from posectl.export.urdf import WHEEL_JOINTS, p3dx_urdf, wheels_of_urdf
from posectl.jobs import run_to_folder
from posectl.record.files import load_run
from posectl.record.summary import RunSummary
from posectl.record.trace import Trace
from posectl.robot import P3DX, DiffDriveRobot

POSECTL = [sys.executable, "-m", "posectl.cli"]


def _cli(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    """``posectl ARGS`` in this process: the exit status and what went to stderr."""
    status = main(args)
    return status, capsys.readouterr().err


@pytest.fixture(scope="module")
def noisy_run(tmp_path_factory: pytest.TempPathFactory) -> SavedRun:
    """A kinematic run that dead-reckons (noisy localization: /ground_truth) and
    measures its wheels (an acceleration limit), with its own R and L."""
    folder = tmp_path_factory.mktemp("export") / "run"
    config = load_config(overrides={
        "run": {"backend": "kinematic", "goal": [1.0, -0.8, 150.0], "seed": 7},
        "kinematic": {"wheel_accel_limit": 20.0, "noise_xy": 0.004, "noise_yaw": 0.5},
        "robot": {"wheel_radius": 0.09, "half_track": 0.17},
    })  # fmt: skip
    run_to_folder(config, folder, record=("rosbag2", "mcap"))
    files = load_run(folder)
    return SavedRun(folder, files.trace, files.summary)


def _rosbags_messages(path: Path) -> dict[str, list[tuple[int, Any]]]:
    from rosbags.highlevel import AnyReader

    found: dict[str, list[tuple[int, Any]]] = defaultdict(list)
    with AnyReader([path]) as reader:
        for connection, ns, raw in reader.messages():
            found[connection.topic].append((ns, reader.deserialize(raw, connection.msgtype)))
    return found


def _mcap_messages(path: Path) -> dict[str, list[tuple[int, Any]]]:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    found: dict[str, list[tuple[int, Any]]] = defaultdict(list)
    with path.open("rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for _, channel, message, decoded in reader.iter_decoded_messages():
            found[channel.topic].append((message.log_time, decoded))
    return found


def _yaw(q: Any) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def _stamp(header: Any) -> int:
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def _check_against_trace(found: dict[str, list[tuple[int, Any]]], run: SavedRun) -> None:
    trace, robot = run.trace, run.summary.robot
    rows = len(trace)
    assert rows > 100
    for topic in PER_ROW:
        assert len(found[topic]) == rows, topic
    t_ns = np.array([round(t * 1e9) for t in trace["t"]])
    assert np.array_equal([ns for ns, _ in found["/odom"]], t_ns)  # log time = sim time
    odom = [m for _, m in found["/odom"]]
    assert np.array_equal([_stamp(m.header) for m in odom], t_ns)  # header stamp = sim time
    assert np.abs(np.array([_stamp(m.header) for m in odom]) * 1e-9 - trace["t"]).max() < 1e-9
    x = np.array([m.pose.pose.position.x for m in odom])
    y = np.array([m.pose.pose.position.y for m in odom])
    yaw = np.array([_yaw(m.pose.pose.orientation) for m in odom])
    assert np.abs(x - trace["x"]).max() < 1e-9 and np.abs(y - trace["y"]).max() < 1e-9
    assert np.abs(np.angle(np.exp(1j * (yaw - trace["yaw"])))).max() < 1e-9
    v_meas, w_meas = robot.forward(trace["phi_r_meas"], trace["phi_l_meas"])
    assert np.abs(np.array([m.twist.twist.linear.x for m in odom]) - v_meas).max() < 1e-9
    assert np.abs(np.array([m.twist.twist.angular.z for m in odom]) - w_meas).max() < 1e-9
    truth = [m for _, m in found["/ground_truth"]]
    assert np.abs(np.array([m.pose.pose.position.x for m in truth]) - trace["x_true"]).max() < 1e-9
    tf = [m.transforms[0] for _, m in found["/tf"]]
    assert {(f.header.frame_id, f.child_frame_id) for f in tf} == {("odom", "base_link")}
    assert np.abs(np.array([f.transform.translation.y for f in tf]) - trace["y"]).max() < 1e-9
    wheels = [list(m.transforms[1:]) for _, m in found["/tf"]]
    assert {(w.header.frame_id, w.child_frame_id) for pair in wheels for w in pair} == {
        ("base_link", "right_wheel"), ("base_link", "left_wheel")
    }  # fmt: skip
    turned = np.array([[2 * math.atan2(w.transform.rotation.y, w.transform.rotation.w)
                        for w in pair] for pair in wheels])  # fmt: skip
    angles = np.array([list(m.position) for _, m in found["/joint_states"]])
    assert np.abs(np.angle(np.exp(1j * (turned - angles)))).max() < 1e-9
    # each wheel turned at its speed of the row before (zero-order hold, as sent)
    dt = np.diff(trace["t"])
    held = np.cumsum(trace["phi_r_meas"][:-1] * dt)
    assert np.abs(angles[1:, 0] - held).max() < 1e-6
    assert wheels[0][0].transform.translation.y == -robot.half_track  # the right wheel at -L
    v, omega = trace.sent_velocity(robot)
    cmd = [m for _, m in found["/cmd_vel"]]
    assert np.abs(np.array([m.linear.x for m in cmd]) - v).max() < 1e-9
    assert np.abs(np.array([m.angular.z for m in cmd]) - omega).max() < 1e-9
    sent = np.array([list(m.velocity) for _, m in found["/joint_commands"]])
    assert np.abs(sent - np.column_stack([trace["phi_r_n"], trace["phi_l_n"]])).max() < 1e-9
    joints = [m for _, m in found["/joint_states"]]
    assert all(list(m.name) == list(WHEEL_JOINTS) for m in joints)
    measured = np.array([list(m.velocity) for m in joints])
    assert (
        np.abs(measured - np.column_stack([trace["phi_r_meas"], trace["phi_l_meas"]])).max() < 1e-9
    )
    for topic, column in (("/error/x", "e_x"), ("/error/y", "e_y"), ("/error/yaw", "e_yaw")):
        values = np.array([m.data for _, m in found[topic]])
        assert np.abs(values - trace[column]).max() < 1e-9, topic
    distance = np.array([m.data for _, m in found["/error/distance"]])
    assert np.abs(distance - np.hypot(trace["e_x"], trace["e_y"])).max() < 1e-9
    (goal_ns, goal), = found["/goal_pose"]  # fmt: skip
    assert goal_ns == t_ns[0]
    assert math.isclose(goal.pose.position.x, run.summary.goal.x, abs_tol=1e-12)
    assert math.isclose(_yaw(goal.pose.orientation), run.summary.goal.yaw, abs_tol=1e-9)
    (plan_ns, plan), = found["/plan"]  # fmt: skip
    assert plan_ns == t_ns[-1] and len(plan.poses) == rows  # short run: every row
    assert plan.poses[-1].pose.position.x == trace["x_true"][-1]
    (_, description), = found["/robot_description"]  # fmt: skip
    assert wheels_of_urdf(description.data) == (robot.wheel_radius, robot.half_track)


def test_bag_round_trip_through_rosbags(noisy_run: SavedRun) -> None:
    bag = noisy_run.folder / "rosbag2"
    assert sorted(p.name for p in bag.iterdir()) == ["metadata.yaml", "rosbag2.mcap"]
    _check_against_trace(_rosbags_messages(bag), noisy_run)


def test_bag_round_trip_through_mcap_ros2(noisy_run: SavedRun) -> None:
    _check_against_trace(_mcap_messages(noisy_run.folder / "rosbag2" / "rosbag2.mcap"), noisy_run)
    _check_against_trace(_mcap_messages(noisy_run.folder / "run.mcap"), noisy_run)
    _check_against_trace(_rosbags_messages(noisy_run.folder / "run.mcap"), noisy_run)


def test_bag_metadata_holds_summary_config_and_latched_description(noisy_run: SavedRun) -> None:
    from ruamel.yaml import YAML

    info = YAML(typ="safe").load((noisy_run.folder / "rosbag2" / "metadata.yaml").read_text())
    info = info["rosbag2_bagfile_information"]
    assert info["storage_identifier"] == "mcap"
    custom = info["custom_data"]
    written = json.loads((noisy_run.folder / "summary.json").read_text())
    assert json.loads(custom["posectl.config"]) == written.pop("config")
    assert json.loads(custom["posectl.summary"]) == written
    topics = {t["topic_metadata"]["name"]: t for t in info["topics_with_message_count"]}
    assert set(topics) == {topic.name for topic in TOPICS}
    for name in ("/robot_description", "/goal_pose"):
        (qos,) = topics[name]["topic_metadata"]["offered_qos_profiles"]
        assert qos["durability"] == "transient_local" and qos["depth"] == 1, name
    assert topics["/odom"]["topic_metadata"]["offered_qos_profiles"] == []
    assert topics["/odom"]["message_count"] == len(noisy_run.trace)


def test_urdf_parses_with_the_runs_wheels() -> None:
    robot = DiffDriveRobot("test", 0.11, 0.2, 10.0)
    root = ET.fromstring(p3dx_urdf(robot))
    assert root.tag == "robot"
    links = {link.get("name") for link in root.iter("link")}
    assert {"base_link", "chassis", "right_wheel", "left_wheel", "caster"} <= links
    joints = {joint.get("name"): joint for joint in root.iter("joint")}
    for name in WHEEL_JOINTS:
        joint = joints[name]
        assert joint.get("type") == "continuous"
        assert joint.find("parent").get("link") == "base_link"  # type: ignore[union-attr]
        child = joint.find("child").get("link")  # type: ignore[union-attr]
        cylinder = root.find(f"link[@name='{child}']/visual/geometry/cylinder")
        assert cylinder is not None and float(cylinder.get("radius", "")) == 0.11  # R
    ys = [float(joints[n].find("origin").get("xyz").split()[1]) for n in WHEEL_JOINTS]  # type: ignore[union-attr]
    assert ys[0] == -0.2 and ys[1] == 0.2  # right at -L, left at +L: separation 2L
    assert wheels_of_urdf(p3dx_urdf(P3DX)) == (P3DX.wheel_radius, P3DX.half_track)


def test_plot_and_animate_read_a_bag(
    noisy_run: SavedRun, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    mcap = tmp_path / "copy.mcap"
    shutil.copy(noisy_run.folder / "run.mcap", mcap)
    back = load_recording(mcap)
    assert (
        back.summary.to_dict()
        == RunSummary.from_json((noisy_run.folder / "summary.json").read_text()).to_dict()
    )
    trace = noisy_run.trace
    assert len(back.trace) == len(trace)
    for name in ("t", "x", "y", "e_x", "e_y", "phi_r_n", "phi_l_n", "phi_r_meas"):
        assert np.abs(back.trace[name] - trace[name]).max() < 1e-9, name
    assert np.abs(np.angle(np.exp(1j * (back.trace["e_yaw"] - trace["e_yaw"])))).max() < 1e-9
    assert _cli(["plot", str(mcap)], capsys) == (0, "")
    assert (tmp_path / "copy.png").stat().st_size > 10_000
    bag = tmp_path / "bag"
    shutil.copytree(noisy_run.folder / "rosbag2", bag)
    assert _cli(["animate", str(bag), "--format", "gif", "--fps", "2"], capsys)[0] == 0
    assert (bag / "animation.gif").stat().st_size > 1000
    assert not (bag / ".posectl-manifest.json").exists()  # a bag folder is not ours


def _foreign_bag(path: Path) -> None:
    """A bag as a real robot records one: /odom and /goal_pose only, no posectl metadata,
    stamps far from zero."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    from posectl.export.topics import TYPESTORE, Messages

    rng = np.random.default_rng(3)
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        odom = writer.add_connection("/odom", "nav_msgs/msg/Odometry", typestore=TYPESTORE)
        goal = writer.add_connection("/goal_pose", "geometry_msgs/msg/PoseStamped",
                                     typestore=TYPESTORE)  # fmt: skip
        base = 1_700_000_000 * 10**9
        writer.write(goal, base, Messages.pose_stamped(base, 2.0, 1.0, 0.5))
        for i in range(50):
            ns = base + i * 100_000_000
            x, y = 0.04 * i, 0.02 * i + float(rng.normal(0, 1e-3))
            writer.write(odom, ns, Messages.odometry(ns, x, y, 0.01 * i, 0.4, 0.1))


def test_a_foreign_bag_is_drawn_with_errors_from_its_poses(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag = tmp_path / "robot"
    _foreign_bag(bag)
    back = load_recording(bag)
    assert len(back.trace) == 50 and back.trace["t"][0] == 0.0
    assert math.isclose(back.trace["t"][-1], 4.9, abs_tol=1e-9)
    assert np.allclose(back.trace["e_x"], 2.0 - back.trace["x"])
    assert back.summary.reason == "recorded" and back.summary.robot == P3DX
    phi_r, phi_l = P3DX.inverse(0.4, 0.1)  # from the odometry's twist
    assert np.allclose(back.trace["phi_r_n"], phi_r) and np.allclose(back.trace["phi_l_n"], phi_l)
    assert not back.trace.has("phi_r_meas")
    assert _cli(["plot", str(bag), "-o", str(tmp_path / "robot.svg")], capsys) == (0, "")
    assert (tmp_path / "robot.svg").read_text().startswith("<?xml")


def test_a_damaged_bag_gets_one_line_and_exit_2(noisy_run: SavedRun, tmp_path: Path) -> None:
    cut = tmp_path / "cut.mcap"
    data = (noisy_run.folder / "run.mcap").read_bytes()
    cut.write_bytes(data[: len(data) // 3])
    bag = tmp_path / "bag"
    shutil.copytree(noisy_run.folder / "rosbag2", bag)
    (bag / "metadata.yaml").write_text("rosbag2_bagfile_information: [\n")
    nothing = tmp_path / "odd"
    nothing.mkdir()
    (nothing / "metadata.yaml").write_text("rosbag2_bagfile_information:\n  version: 9\n")
    for path, command in ((cut, "plot"), (bag, "animate"), (nothing, "plot")):
        done = subprocess.run([*POSECTL, command, str(path)], capture_output=True, text=True)
        assert done.returncode == 2, (path, done.stderr)
        lines = done.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("posectl: error: "), done.stderr
        assert str(path) in lines[0] and "Traceback" not in done.stderr


def test_export_command_and_its_refusals(
    noisy_run: SavedRun, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run = str(noisy_run.folder)
    out = tmp_path / "again.mcap"
    assert _cli(["export", run, "--format", "mcap", "-o", str(out)], capsys) == (0, "")
    assert len(_rosbags_messages(out)["/odom"]) == len(noisy_run.trace)
    bag = tmp_path / "bag"
    for _ in range(2):  # an earlier bag is replaced
        assert _cli(["export", run, "-o", str(bag)], capsys) == (0, "")
    assert sorted(p.name for p in bag.iterdir()) == ["bag.mcap", "metadata.yaml"]
    assert not [p for p in tmp_path.iterdir() if "posectl-tmp" in p.name]
    keep = tmp_path / "keep"
    keep.mkdir()
    (keep / "mine.txt").write_text("mine")
    for args in (["-o", str(keep)], ["--format", "mcap", "-o", str(tmp_path / "x.bag")],
                 ["--format", "ros1"]):  # fmt: skip
        status, err = _cli(["export", run, *args], capsys)
        assert status == 2 and len(err.strip().splitlines()) == 1, err
    assert (keep / "mine.txt").read_text() == "mine"
    damaged = tmp_path / "damaged"
    shutil.copytree(noisy_run.folder, damaged, ignore=shutil.ignore_patterns("rosbag2", "*.mcap"))
    with (damaged / "trace.csv").open("a") as stream:
        stream.write("1.0,2.0\n")
    status, err = _cli(["export", str(damaged)], capsys)
    assert status == 2 and "trace.csv" in err and "line" in err
    assert not (damaged / "rosbag2").exists()


def test_the_writer_consumes_the_trace_as_a_stream(noisy_run: SavedRun, tmp_path: Path) -> None:
    """The bag is written from chunks taken one at a time: each chunk is turned into
    messages before the next is read (nothing gathers the trace), and /plan stays
    thinned however long the run."""
    trace = noisy_run.trace
    taken: list[int] = []

    def chunks() -> Any:
        for start in range(0, len(trace), 16):
            taken.append(start)
            piece = {name: trace[name][start : start + 16] for name in trace.columns}
            piece["mode"] = piece["mode"].astype(np.int8)
            yield Trace.from_columns(piece, modes=trace.mode_names)

    from posectl.export import bag as bag_module

    seen: list[int] = []
    original = bag_module.Messages.tf

    def spy(ns: int, *args: Any) -> bytes:
        seen.append(len(taken))  # how many chunks had been read when this row was written
        return original(ns, *args)

    bag_module.Messages.tf = staticmethod(spy)  # type: ignore[method-assign]
    try:
        rows = write_bag(tmp_path / "bag", chunks(), noisy_run.summary, trace.columns)
    finally:
        bag_module.Messages.tf = staticmethod(original)  # type: ignore[method-assign]
    assert rows == len(trace)
    assert seen == [row // 16 + 1 for row in range(len(trace))]
    streamed = Trace.read_csv_chunks(noisy_run.folder / "trace.csv", rows=50)
    assert len(next(streamed)) == 50  # a generator: read as it is used
    plan = _Thinned()
    for row in range(100_003):
        plan.take(row, (float(row), 0.0, 0.0))
    kept = [ns for ns, _ in plan.poses()]
    assert PLAN_POSES // 2 <= len(kept) <= PLAN_POSES + 1
    assert kept[0] == 0 and kept[-1] == 100_002 and kept == sorted(set(kept))
    assert len(set(np.diff(kept[:-1]).tolist())) == 1  # every k-th row, then the last


def test_rerun_opens_the_mcap(noisy_run: SavedRun, tmp_path: Path) -> None:
    """Rerun reads the MCAP itself: its converter turns /tf into transforms (three a
    row: the robot and its wheels), /goal_pose into a pose and /robot_description into
    the robot's geometry."""
    rerun = shutil.which("rerun", path=str(Path(sys.executable).parent))
    if rerun is None:
        pytest.skip("rerun-sdk not installed (the dev extra has it)")
    rrd = tmp_path / "run.rrd"
    done = subprocess.run([rerun, "mcap", "convert", str(noisy_run.folder / "run.mcap"), "-o",
                           str(rrd)], capture_output=True, text=True, timeout=300)  # fmt: skip
    assert done.returncode == 0, done.stderr
    printed = subprocess.run([rerun, "rrd", "print", str(rrd)], capture_output=True, text=True,
                             timeout=300)  # fmt: skip
    assert printed.returncode == 0, printed.stderr
    rows: dict[str, int] = defaultdict(int)
    for line in printed.stdout.splitlines() + printed.stderr.splitlines():
        found = re.search(r"with (\d+) rows .* - (/\S+) - data columns: \[(.*)\]", line)
        if found:
            rows[f"{found[2]} {found[3].split(':')[0]}"] += int(found[1])
    assert rows["/tf Transform3D"] == 3 * len(noisy_run.trace)  # base_link and two wheels
    assert rows["/goal_pose CoordinateFrame"] == 1
    assert any("/visual_geometries/right_wheel/" in key and "Cylinders3D" in key for key in rows)


def test_run_record_writes_the_bag_of_an_interrupted_run(tmp_path: Path) -> None:
    """Ctrl-C in the middle of ``posectl run --record rosbag2``: the wheels stop, and
    the bag is written beside the trace with every row the run recorded."""
    config = load_config(overrides={"run": {"backend": "kinematic", "goal": [3.0, 2.0, 0.0]}})

    def interrupt(step: Any) -> None:
        if step.t >= 1.0:
            raise KeyboardInterrupt

    job = run_to_folder(config, tmp_path / "run", on_step=interrupt, record=("rosbag2",))
    assert job.result.reason == "interrupted" and not job.missing
    trace = load_run(tmp_path / "run").trace
    found = _rosbags_messages(tmp_path / "run" / "rosbag2")
    assert len(found["/odom"]) == len(trace) > 10
    assert "/ground_truth" not in found  # the kinematic backend without noise: no truth
    manifest = json.loads((tmp_path / "run" / ".posectl-manifest.json").read_text())
    assert {"rosbag2/metadata.yaml", "rosbag2/rosbag2.mcap"} <= set(manifest["files"])


def test_a_bag_that_cannot_be_written_is_missing_and_the_run_kept(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A full disk while the bag is written: no half bag, no temporary folder left,
    the run's own files kept, the bag named missing with its cause (exit status 2)."""
    import errno

    from posectl.export import bag as bag_module

    real = bag_module.write_bag

    def full_disk(bag: Path, *args: Any) -> int:
        real(bag, *args)  # the bag is all there in the temporary folder...
        raise OSError(errno.ENOSPC, "No space left on device")  # ...when the disk fills

    monkeypatch.setattr(bag_module, "write_bag", full_disk)
    config = load_config(overrides={"run": {"backend": "kinematic", "goal": [0.5, 0.2, 0.0]}})
    job = run_to_folder(config, tmp_path / "run", plot=False, record=("rosbag2",))
    assert job.missing == {"rosbag2": "disk full (no space left on device)"}
    assert job.exit_status == 2
    assert sorted(p.name for p in (tmp_path / "run").iterdir()) == [
        ".posectl-manifest.json", "summary.json", "trace.csv"
    ]  # fmt: skip
    written = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert written["missing_files"] == job.missing
