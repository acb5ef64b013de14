"""``posectl doctor``: is this CoppeliaSim scene ready for a run? One check per line.

Against a running CoppeliaSim it checks, each with what to do when it fails: the
protocol and version, the robot and motor paths (with close matches), R and L measured
against the P3DX preset, the stock script's state, that synchronous stepping advances
one step per ``sim.step``, a half-second wheel test (commanded against measured joint
speed), and the goal object if one is given.

The scene is left as found: the wheel test runs only in a simulation the doctor starts
itself (a stop puts the robot back), the model's scripts are restored, the stepping
level released and the client ended. A running simulation is stepped a few times but
not driven.

:func:`release_stepping` (``posectl doctor --release``) frees a simulation held by
another client's stepping level, through ``sim.stopSimulation``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator
from typing import TYPE_CHECKING

from ...checklist import FAIL, PASS, SKIP, Check
from ...errors import BackendError
from ...geometry import wrap_angle
from ...robot import P3DX, DiffDriveRobot
from .objects import find_object, measure_geometry, planar_pose
from .remote import SIM, Remote, held_message
from .versions import SUPPORTED

if TYPE_CHECKING:
    from ...config import CoppeliaSimSettings

__all__ = ["Check", "diagnose", "release_stepping"]

GEOMETRY_TOLERANCE = 0.05  # relative: R and L within 5 % of the preset pass
WHEEL_TEST_RAD_S = (2.0, 1.0)  # right, left, for WHEEL_TEST_S: forward, turning left
WHEEL_TEST_S = 0.5
WHEEL_SPEED_TOLERANCE = 0.10  # relative: measured joint speed within 10 % of commanded
STEPPING_STEPS = 5


def diagnose(settings: CoppeliaSimSettings, preset: DiffDriveRobot = P3DX) -> Iterator[Check]:
    """Check the CoppeliaSim at ``settings.host:port`` and its scene; one :class:`Check` at
    a time, as each is done.

    Raises
    ------
    BackendError
        CoppeliaSim cannot be reached, or is too old to speak protocol 2 (before any
        check is yielded).
    """
    remote = Remote(settings.host, settings.port, settings.connect_timeout, settings.call_timeout)
    try:
        yield _version(remote)
        found: dict[str, int | None] = {}
        for key, what, option in (
            ("robot", "robot base", "--robot"),
            ("left_motor", "left motor", "--left-motor"),
            ("right_motor", "right motor", "--right-motor"),
        ):
            path = getattr(settings, key)
            check, found[key] = _path(remote, path, what, option)
            yield check
        base, left, right = found["robot"], found["left_motor"], found["right_motor"]
        if base is None or left is None or right is None:
            reason = "needs the robot and both motors"
            for name in ("wheel geometry", "stock script", "stepping", "wheel test"):
                yield Check(SKIP, name, reason)
        else:
            yield _geometry(remote, base, left, right, preset)
            yield _script(remote, base)
            yield from _stepping_and_wheels(remote, settings, base, left, right)
        if settings.goal_object:
            check, goal = _path(remote, settings.goal_object, "goal object", "--goal-object")
            if goal is not None:
                pose = planar_pose(remote.call("getObjectMatrix", goal, SIM.handle_world))
                at = f"x {pose.x:.3f} m, y {pose.y:.3f} m, yaw {pose.yaw_deg:.1f}°"
                check = Check(PASS, check.name, f"{check.detail} at {at}")
            yield check
    finally:
        remote.close()


def _version(remote: Remote) -> Check:
    name = "CoppeliaSim"
    version = remote.version
    where = f"at {remote.endpoint}, ZMQ remote API protocol 2"
    if version is None:
        return Check(
            FAIL, name, f"{where}; its version cannot be read: posectl supports {SUPPORTED}"
        )
    problems = version.warnings(remote.call_timeout)
    if problems:
        return Check(FAIL, name, f"{version} {where}: {'; '.join(problems)}")
    return Check(PASS, name, f"{version} {where}")


def _path(remote: Remote, path: str, what: str, option: str) -> tuple[Check, int | None]:
    try:
        handle = find_object(remote, path, what, option)
    except BackendError as exc:
        if exc.reason != "missing-object":
            raise
        return Check(FAIL, what, str(exc)), None
    return Check(PASS, what, f"{path} found"), handle


def _geometry(remote: Remote, base: int, left: int, right: int, preset: DiffDriveRobot) -> Check:
    measured = measure_geometry(remote, base, left, right)
    name = "wheel geometry"
    parts, bad = [], []
    for label, value, expected in (
        ("R", measured.wheel_radius, preset.wheel_radius),
        ("L", measured.half_track, preset.half_track),
    ):
        if value is None:
            bad.append(f"{label} not measurable")
            continue
        parts.append(f"{label} {value:.4f} m ({preset.name} {expected:.4f} m)")
        if abs(value - expected) > GEOMETRY_TOLERANCE * expected:
            bad.append(f"{label} differs by {100 * (value / expected - 1):+.0f} %")
    shown = ", ".join(parts)
    if bad:
        return Check(
            FAIL, name,
            f"{shown}; {', '.join(bad)}: is this the P3DX model? posectl run uses what it "
            "measures ([coppeliasim] geometry = robot uses the [robot] values instead)",
        )  # fmt: skip
    return Check(PASS, name, shown)


def _script(remote: Remote, base: int) -> Check:
    prop = int(remote.call("getModelProperty", base))
    name = "stock script"
    if (prop & SIM.modelproperty_not_model) == SIM.modelproperty_not_model:
        return Check(
            FAIL, name,
            "the robot base is not a model, so its scripts cannot be made inactive: a script "
            "that sets the motors would override posectl; load the P3DX model (posectl scene)",
        )  # fmt: skip
    if prop & SIM.modelproperty_scripts_inactive:
        return Check(PASS, name, "inactive (the model's scripts are off)")
    return Check(
        PASS, name,
        "active: posectl run makes it inactive for each run and restores it (posectl scene "
        "turns it off for good)",
    )  # fmt: skip


def _stepping_and_wheels(
    remote: Remote, settings: CoppeliaSimSettings, base: int, left: int, right: int
) -> Iterator[Check]:
    state = int(remote.call("getSimulationState"))
    if state in (SIM.simulation_paused, SIM.simulation_advancing_lastbeforepause):
        yield Check(FAIL, "stepping", "the simulation is paused: resume or stop it, then again")
        yield Check(SKIP, "wheel test", "the simulation is paused")
        return
    if state not in (SIM.simulation_stopped, SIM.simulation_advancing_running):
        yield Check(FAIL, "stepping", f"the simulation is starting or stopping (state {state})")
        yield Check(SKIP, "wheel test", "the simulation is starting or stopping")
        return
    ours = state == SIM.simulation_stopped
    prop = int(remote.call("getModelProperty", base))
    restore_prop = (
        ours
        and not prop & SIM.modelproperty_scripts_inactive
        and ((prop & SIM.modelproperty_not_model) != SIM.modelproperty_not_model)
    )
    remote.take_stepping()  # one level, also after a stop button left one
    try:
        if ours:
            if restore_prop:
                remote.call("setModelProperty", base, prop | SIM.modelproperty_scripts_inactive)
            remote.call("startSimulation")
            _wait(remote, lambda s: bool(s & SIM.simulation_advancing), settings.call_timeout)
        yield _stepping(remote, released=ours)
        if ours:
            yield _wheels(remote, base, left, right)
        else:
            yield Check(
                SKIP, "wheel test",
                "the simulation is running: stop it to let the doctor drive the wheels "
                "(a stop puts the robot back)",
            )  # fmt: skip
    finally:
        if ours:
            remote.call("setJointTargetVelocity", right, 0.0)
            remote.call("setJointTargetVelocity", left, 0.0)
            remote.call("stopSimulation")  # resets every stepping level, puts the robot back
            _wait(remote, lambda s: s == SIM.simulation_stopped, settings.call_timeout)
        remote.call("setStepping", False)
        if restore_prop:
            remote.call("setModelProperty", base, prop)


def _stepping(remote: Remote, released: bool) -> Check:
    """``released``: the doctor started the simulation, and its stop releases every level."""
    dt = float(remote.call("getSimulationTimeStep"))
    t0 = float(remote.call("getSimulationTime"))
    for _ in range(STEPPING_STEPS):
        if not remote.step():
            return Check(
                FAIL, "stepping", held_message(remote.endpoint, remote.call_timeout, released)
            )
    advanced = (float(remote.call("getSimulationTime")) - t0) / dt
    name = "stepping"
    if abs(advanced - STEPPING_STEPS) > 0.01:
        return Check(
            FAIL, name,
            f"{STEPPING_STEPS} sim.step calls advanced the simulation {advanced:.2f} steps: "
            "another client or script steps it too, or it runs unsynchronised; close the other "
            "clients and try again",
        )  # fmt: skip
    return Check(
        PASS,
        name,
        f"synchronous: {STEPPING_STEPS} sim.step calls, {STEPPING_STEPS} steps of {dt:g} s",
    )


def release_stepping(settings: CoppeliaSimSettings) -> Check:
    """End the stepping of every client of the CoppeliaSim at ``settings.host:port``:
    ``sim.stopSimulation``, whose wrapper in the ZMQ remote API add-on sets every
    client's stepping level to 0 (the stop button does not), then wait until stopped.

    For a simulation held by a client that holds a level and does not step (a program
    stopped with Ctrl-C while stepping). The simulation stops: CoppeliaSim puts the
    scene back as it was at the start.

    Raises
    ------
    BackendError
        CoppeliaSim cannot be reached, or does not stop within ``settings.call_timeout``.
    """
    remote = Remote(settings.host, settings.port, settings.connect_timeout, settings.call_timeout)
    try:
        state = int(remote.call("getSimulationState"))
        seconds = float(remote.call("getSimulationTime"))
        remote.call("stopSimulation")
        _wait(remote, lambda s: s == SIM.simulation_stopped, settings.call_timeout)
    finally:
        remote.close()
    was = (
        "it was stopped already"
        if state == SIM.simulation_stopped
        else f"the simulation, at t = {seconds:.2f} s, is now stopped"
    )
    return Check(
        PASS, "release",
        f"sim.stopSimulation released every client's stepping level at {remote.endpoint}; {was}",
    )  # fmt: skip


def _wheels(remote: Remote, base: int, left: int, right: int) -> Check:
    dt = float(remote.call("getSimulationTimeStep"))
    before = planar_pose(remote.call("getObjectMatrix", base, SIM.handle_world))
    commanded = WHEEL_TEST_RAD_S
    remote.call("setJointTargetVelocity", right, commanded[0])
    remote.call("setJointTargetVelocity", left, commanded[1])
    for _ in range(max(1, round(WHEEL_TEST_S / dt))):
        if not remote.step():
            return Check(FAIL, "wheel test", "sim.step did not return (see the stepping check)")
    measured = (
        float(remote.call("getJointVelocity", right)),
        float(remote.call("getJointVelocity", left)),
    )
    after = planar_pose(remote.call("getObjectMatrix", base, SIM.handle_world))
    c, s = math.cos(before.yaw), math.sin(before.yaw)
    forward = (after.x - before.x) * c + (after.y - before.y) * s
    turned_deg = math.degrees(wrap_angle(after.yaw - before.yaw))
    shown = (
        f"right {commanded[0]:g}, left {commanded[1]:g} rad/s for {WHEEL_TEST_S:g} s: measured "
        f"{measured[0]:.2f}, {measured[1]:.2f} rad/s; {forward:+.3f} m forward, "
        f"turned {turned_deg:+.1f}°"
    )
    name = "wheel test"
    if any(
        abs(m - c) > WHEEL_SPEED_TOLERANCE * c for m, c in zip(measured, commanded, strict=True)
    ):
        return Check(
            FAIL, name,
            f"{shown}: the motor joints do not follow their target velocity (velocity mode with "
            "the motor enabled? its maximum velocity? a script setting the motors?)",
        )  # fmt: skip
    if forward <= 0.0 or turned_deg <= 0.0:
        return Check(
            FAIL, name,
            f"{shown}: expected forward and turning left (right wheel faster): motors swapped "
            "(--left-motor/--right-motor), or the base's x axis not forward?",
        )  # fmt: skip
    return Check(PASS, name, shown)


def _wait(remote: Remote, done: Callable[[int], bool], timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while not done(int(remote.call("getSimulationState"))):
        if time.monotonic() > deadline:
            raise BackendError(
                f"CoppeliaSim at {remote.endpoint} did not start or stop its simulation within "
                f"{timeout:g} s",
                reason="backend-error",
            )
        time.sleep(0.01)  # waiting for CoppeliaSim's own main loop, not pacing
