"""The stand-in CoppeliaSim speaks protocol 2 as CoppeliaSim does, through the real client.

These pin the facts the backend relies on (from the client's code and the server
add-on), so that a stand-in drifting from CoppeliaSim fails here first.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator
from typing import Any

import cbor2
import numpy as np
import pytest
import zmq
from coppeliasim_zmqremoteapi_client import RemoteAPIClient

from posectl.backends.kinematic import integrate_arc
from posectl.geometry import Pose
from posectl.testing.coppeliasim import P3DX_MODEL_FILE, Standin


@pytest.fixture
def standin() -> Iterator[Standin]:
    with Standin() as server:
        yield server


def _client(server: Standin) -> Any:
    client = RemoteAPIClient("127.0.0.1", server.port)
    client.socket.setsockopt(zmq.LINGER, 0)
    client.socket.setsockopt(zmq.RCVTIMEO, 5000)  # a broken stand-in fails, not hangs
    return client


def _raw(server: Standin, request: dict[str, Any]) -> Any:
    """One request on a socket of our own, and the decoded reply."""
    context = zmq.Context()
    sock = context.socket(zmq.REQ)
    sock.setsockopt(zmq.LINGER, 0)
    sock.setsockopt(zmq.RCVTIMEO, 5000)
    sock.connect(server.endpoint)
    try:
        sock.send(cbor2.dumps(request))
        return cbor2.loads(sock.recv())
    finally:
        context.destroy(linger=0)


class _Raw:
    """Requests of one client uuid on a socket of our own, with the decoded replies."""

    def __init__(self, server: Standin, uuid: str) -> None:
        self.uuid, self.first = uuid, True
        self.context = zmq.Context()
        self.sock = self.context.socket(zmq.REQ)
        self.sock.setsockopt(zmq.LINGER, 0)
        self.sock.setsockopt(zmq.RCVTIMEO, 5000)
        self.sock.connect(server.endpoint)
        self.ask("zmqRemoteApi.require", "sim")

    def ask(self, func: str, *args: Any) -> Any:
        request: dict[str, Any] = {"func": func, "args": list(args), "uuid": self.uuid}
        if self.first:
            request.update(ver=2, lang="python", timeout=60)
            self.first = False
        self.sock.send(cbor2.dumps(request))
        return cbor2.loads(self.sock.recv())

    def __enter__(self) -> _Raw:
        return self

    def __exit__(self, *exc: object) -> None:
        self.context.destroy(linger=0)


def _wait_for(condition: Any, timeout: float = 30.0) -> None:
    """Poll ``condition`` until it holds (a signal, not a fixed sleep); fail after ``timeout``."""
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError("the condition did not come true")
        time.sleep(0.01)


def _until(sim: Any, state: int) -> None:
    """Poll the simulation state (a bounded number of times) until it is ``state``."""
    for _ in range(10):
        if sim.getSimulationState() == state:
            return
    raise AssertionError(f"the simulation state did not become {state}")


def _running(sim: Any) -> None:
    sim.startSimulation()
    _until(sim, sim.simulation_advancing_running)


def test_require_lists_only_what_is_implemented(standin: Standin) -> None:
    client = _client(standin)
    sim = client.require("sim")
    assert standin.calls["zmqRemoteApi.require"] == 1
    assert standin.calls["zmqRemoteApi.info"] == 1
    assert callable(sim.getObjectMatrix) and sim.handle_world == -1
    assert not hasattr(sim, "saveScene")  # the client raises AttributeError for it
    with pytest.raises(Exception, match=r"^No such function: sim\.saveScene$"):
        client.call("sim.saveScene", ["/tmp/x.ttt"])


def test_errors_carry_coppeliasims_texts(standin: Standin) -> None:
    sim = _client(standin).require("sim")
    with pytest.raises(Exception, match=r"^\d+: in sim.getObject: object does not exist, or alias"):
        sim.getObject("/NoSuchThing")
    assert sim.getObject("/NoSuchThing", {"noError": True}) == -1
    with pytest.raises(Exception, match="object is not a joint"):
        sim.setJointTargetVelocity(sim.getObject("/PioneerP3DX"), 1.0)


def test_a_request_without_uuid_gets_the_protocol_1_reply(standin: Standin) -> None:
    reply = _raw(standin, {"func": "sim.getSimulationTime", "args": []})
    assert reply == {
        "success": False,
        "error": "The client ZeroMQ remote API version does not match CoppeliaSim's version",
    }


def test_a_protocol_1_server_breaks_the_2_0_4_client_with_key_error() -> None:
    with Standin(protocol=1) as server:
        reply = _raw(server, {"func": "zmqRemoteApi.require", "args": ["sim"], "uuid": "u"})
        assert reply == {"success": False, "error": "No such function: zmqRemoteApi.require"}
        with pytest.raises(KeyError, match="ret"):
            _client(server).require("sim")


def test_step_is_a_wait_executed_exchange_advancing_exactly_one_step(standin: Standin) -> None:
    sim = _client(standin).require("sim")
    _running(sim)
    assert sim.setStepping(True) == 0
    assert sim.setStepping(True) == 1  # levels nest
    assert sim.setStepping(False) == 2
    t0 = sim.getSimulationTime()
    for _ in range(3):
        sim.step()
    assert sim.getSimulationTime() == pytest.approx(t0 + 3 * 0.05)
    assert standin.calls["_*executed*_"] >= 3  # at least one _*wait*_ per step
    # Through a socket of our own: sim.step answers _*wait*_, each _*executed*_ gets
    # _*wait*_ again until the step advanced, then ret. (A step waits for every client
    # that holds a stepping level: the first one lets go of its level, but only once
    # the other holds one: with no level held a running simulation runs on by itself.)
    with _Raw(standin, "raw") as raw:
        assert raw.ask("sim.setStepping", True) == {"ret": [0]}
        assert sim.setStepping(False) == 1
        assert raw.ask("sim.step") == {"func": "_*wait*_", "args": []}
        reply = raw.ask("_*executed*_")
        while reply == {"func": "_*wait*_", "args": []}:
            reply = raw.ask("_*executed*_")
        assert reply == {"ret": []}
    assert sim.getSimulationTime() == pytest.approx(t0 + 4 * 0.05)


def test_the_wait_is_repeated_until_the_step_advanced() -> None:
    # The add-on keeps reading its queue for msgQueueTimeout_running (2 ms) once a
    # message came: every _*executed*_ in that time gets _*wait*_ again.
    with Standin(queue_window_s=1.0) as server:
        sim = _client(server).require("sim")
        sim.setStepping(True)
        _running(sim)
        before = server.calls["_*executed*_"]
        sim.step()
        assert server.calls["_*executed*_"] - before >= 2
        assert server.total_steps == 1


def test_stepping_levels_are_per_client_and_an_idle_client_is_forgotten() -> None:
    with Standin(running=True, idle_timeout_s=2.0) as server:
        holder = _client(server).require("sim")
        assert holder.setStepping(True) == 0
        other = _client(server).require("sim")
        assert other.setStepping(True) == 0  # its own level, not the holder's
        assert other.setStepping(False) == 1
        steps = server.total_steps
        for _ in range(5):  # the holder never steps: the simulation waits for it
            other.getSimulationTime()
            holder.getSimulationTime()  # (it talks, so it is not idle: not forgotten yet)
        assert server.total_steps == steps
        # Forgotten after its idle time without a message: the simulation runs on by itself.
        _wait_for(lambda: server.total_steps > steps)
        assert holder.setStepping(True) == 0  # a forgotten client starts afresh


def test_end_forgets_a_client_and_its_stepping_level_at_once() -> None:
    with Standin(running=True) as server, _Raw(server, "old") as raw:
        assert raw.ask("sim.setStepping", True) == {"ret": [0]}
        assert raw.ask("sim.step") == {"func": "_*wait*_", "args": []}
        assert server.stepping_levels() == [1]
        # _*end*_ with that uuid, from another socket, in the middle of its sim.step:
        with _Raw(server, "old") as other:
            assert other.ask("_*end*_") == {}
        assert server.stepping_levels() == []
        steps = server.total_steps
        _wait_for(lambda: server.total_steps > steps)


def test_stop_simulation_resets_the_stepping_of_every_client() -> None:
    with Standin() as server:
        first, second = _client(server).require("sim"), _client(server).require("sim")
        first.setStepping(True)
        second.setStepping(True)
        _running(second)
        second.stopSimulation()
        _until(second, second.simulation_stopped)
        assert first.setStepping(True) == 0 and second.setStepping(True) == 0


def test_reports_its_version_and_refuses_what_it_is_told_to() -> None:
    with Standin(version=4_060_005, refuse={"addDrawingObjectItem"}) as server:
        sim = _client(server).require("sim")
        assert sim.getInt32Param(sim.intparam_program_full_version) == 4_060_005
        assert sim.getInt32Param(sim.intparam_program_revision) == 5
        drawing = sim.addDrawingObject(sim.drawing_linestrip, 3, 0, -1, 100, [1, 0, 0])
        with pytest.raises(Exception, match=r"in sim\.addDrawingObjectItem: refused"):
            sim.addDrawingObjectItem(drawing, [0.0, 0.0, 0.0])


def test_a_4_6_server_says_nothing_while_paused() -> None:
    with Standin(version=4_060_018, running=True) as server:
        client = _client(server)
        sim = client.require("sim")
        server.user_pause()
        client.socket.setsockopt(zmq.RCVTIMEO, 300)
        with pytest.raises(zmq.Again):
            sim.getSimulationTime()
        server.user_resume()
        client.socket.setsockopt(zmq.RCVTIMEO, 5000)
        assert "ret" in client._recv()  # the answer comes once it is resumed


@pytest.mark.parametrize(("version", "hangs"), [(4_060_005, True), (4_060_010, False)])
def test_before_4_6_0_rev10_a_step_across_the_stop_button_never_returns(
    version: int, hangs: bool
) -> None:
    wait = {"func": "_*wait*_", "args": []}
    with Standin(version=version) as server, _Raw(server, "c") as raw:
        raw.ask("sim.setStepping", True)
        raw.ask("sim.startSimulation")
        while raw.ask("sim.getSimulationState") != {"ret": [17]}:
            pass
        for _ in range(5):
            reply = raw.ask("sim.step")
            while reply == wait:
                reply = raw.ask("_*executed*_")
        assert raw.ask("sim.step") == wait
        server.user_stop()  # the stop button, while the client is inside sim.step
        replies = [raw.ask("_*executed*_") for _ in range(20)]
        assert server.state == 0
        # 4.6.0-rev0..8 wait for the step count the client asked for (6) to come back;
        # from rev10 the step returns once the step count changed (to 0 by the stop).
        assert all(r == wait for r in replies) is hangs


def test_the_unique_alias_shortcut_finds_a_legacy_motor() -> None:
    with Standin(legacy_names=True) as server:
        sim = _client(server).require("sim")
        motor = sim.getObject("/Pioneer_p3dx_leftMotor")
        assert sim.getObjectAlias(motor, 2) == "/Pioneer_p3dx/Pioneer_p3dx_leftMotor"


def test_step_returns_at_once_when_the_simulation_is_stopped(standin: Standin) -> None:
    sim = _client(standin).require("sim")
    sim.setStepping(True)
    sim.step()
    assert sim.getSimulationTime() == 0.0 and standin.total_steps == 0


def test_stop_simulation_resets_stepping_but_the_stop_button_does_not(standin: Standin) -> None:
    sim = _client(standin).require("sim")
    sim.setStepping(True)
    _running(sim)
    sim.step()
    standin.user_stop()
    sim.step()  # the last pass before the stop is a step: it waits for the stepping client
    _until(sim, sim.simulation_stopped)
    assert sim.setStepping(True) == 1  # the stop button kept the level
    _running(sim)
    sim.stopSimulation()
    _until(sim, sim.simulation_stopped)
    assert sim.setStepping(True) == 0  # sim.stopSimulation reset it


def test_start_and_stop_take_effect_later_and_stop_restores_poses(standin: Standin) -> None:
    sim = _client(standin).require("sim")
    base = sim.getObject("/PioneerP3DX")
    sim.setModelProperty(base, sim.modelproperty_scripts_inactive)
    sim.setStepping(True)
    sim.startSimulation()
    assert sim.getSimulationState() == sim.simulation_stopped  # not yet
    assert sim.getSimulationState() == sim.simulation_advancing_running
    right, left = sim.getObject("/PioneerP3DX/rightMotor"), sim.getObject("/PioneerP3DX/leftMotor")
    sim.setJointTargetVelocity(right, 5.0)
    sim.setJointTargetVelocity(left, 5.0)
    for _ in range(10):
        sim.step()
    assert sim.getObjectPosition(base, -1)[0] > 0.2
    sim.stopSimulation()
    assert sim.getSimulationState() == 22  # last before stop
    _until(sim, 0)
    assert sim.getObjectPosition(base, -1)[0] == pytest.approx(0.0, abs=1e-12)
    assert sim.getSimulationTime() == 0.0


def test_the_robot_moves_along_exact_arcs(standin: Standin) -> None:
    sim = _client(standin).require("sim")
    base = sim.getObject("/PioneerP3DX")
    sim.setModelProperty(base, sim.getModelProperty(base) | sim.modelproperty_scripts_inactive)
    sim.setStepping(True)
    _running(sim)
    phi_r, phi_l = 6.0, 2.0
    sim.setJointTargetVelocity(sim.getObject("/PioneerP3DX/rightMotor"), phi_r)
    sim.setJointTargetVelocity(sim.getObject("/PioneerP3DX/leftMotor"), phi_l)
    for _ in range(20):
        sim.step()
    v, omega = 0.0975 * (phi_r + phi_l) / 2, 0.0975 * (phi_r - phi_l) / (2 * 0.1655)
    expected = integrate_arc(Pose(0.0, 0.0, 0.0), v, omega, 20 * 0.05)
    m = sim.getObjectMatrix(base, sim.handle_world)
    assert (m[3], m[7], math.atan2(m[4], m[0])) == pytest.approx(
        (expected.x, expected.y, expected.yaw), abs=1e-9
    )
    assert sim.getJointVelocity(sim.getObject("/PioneerP3DX/rightMotor")) == phi_r


def test_the_stock_script_overrides_the_motors_unless_scripts_are_inactive(
    standin: Standin,
) -> None:
    sim = _client(standin).require("sim")
    right = sim.getObject("/PioneerP3DX/rightMotor")
    sim.setStepping(True)
    _running(sim)
    sim.setJointTargetVelocity(right, -3.0)
    sim.step()
    assert sim.getJointTargetVelocity(right) == 2.0  # Braitenberg's v0
    base = sim.getObject("/PioneerP3DX")
    sim.setModelProperty(base, sim.getModelProperty(base) | sim.modelproperty_scripts_inactive)
    sim.setJointTargetVelocity(right, -3.0)
    sim.step()
    assert sim.getJointTargetVelocity(right) == -3.0


def test_both_argument_orders_and_a_float_frame_means_the_world(standin: Standin) -> None:
    sim = _client(standin).require("sim")
    dummy = sim.createDummy(0.05)
    sim.setObjectPosition(dummy, [1.0, 2.0, 0.5], sim.handle_world)
    assert sim.getObjectPosition(dummy, -1) == [1.0, 2.0, 0.5]
    sim.setObjectPosition(dummy, sim.handle_world, [3.0, 4.0, 0.5])  # the older order
    assert sim.getObjectPosition(dummy, -1) == [3.0, 4.0, 0.5]
    sim.setObjectOrientation(dummy, [0.0, 0.0, 1.0], -1)
    assert sim.getObjectOrientation(dummy, -1) == pytest.approx([0.0, 0.0, 1.0])
    base = sim.getObject("/PioneerP3DX")
    relative = sim.getObjectPosition(dummy, base)
    assert sim.getObjectPosition(dummy, float(base)) != relative  # silently the world frame
    assert sim.getObjectPosition(dummy, float(base)) == [3.0, 4.0, 0.5]


def test_object_pose_is_x_y_z_qx_qy_qz_qw_in_either_order(standin: Standin) -> None:
    """sim.setObjectPose as coppeliaSimLib's _simSetObjectPose (4.6+) reads it: a table
    second means (handle, pose, relative = world), else the older (handle, relative, pose);
    the quaternion comes last, w at the end, and is normalised."""
    sim = _client(standin).require("sim")
    dummy = sim.createDummy(0.05)
    half = math.sqrt(0.5)
    sim.setObjectPose(dummy, [1.0, 2.0, 0.5, 0.0, 0.0, half, half])  # 90 degrees about z
    m = sim.getObjectMatrix(dummy, sim.handle_world)
    assert (m[3], m[7], m[11]) == pytest.approx((1.0, 2.0, 0.5))
    assert (m[0], m[4]) == pytest.approx((0.0, 1.0), abs=1e-12)  # x axis along world y
    assert sim.getObjectPose(dummy, -1) == pytest.approx([1.0, 2.0, 0.5, 0.0, 0.0, half, half])
    sim.setObjectPose(dummy, sim.handle_world, [3.0, 0.0, 0.0, 0.0, 0.0, 0.0, 2.0])  # older
    assert sim.getObjectPose(dummy, -1) == pytest.approx([3.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0])


def test_a_pose_set_while_stopped_is_the_one_a_stop_restores(standin: Standin) -> None:
    """CoppeliaSim memorises each object's pose when the simulation starts and puts it
    back when it ends (CSceneObject::initializeInitialValues / simulationEnded)."""
    sim = _client(standin).require("sim")
    base = sim.getObject("/PioneerP3DX")
    sim.setModelProperty(base, sim.modelproperty_scripts_inactive)
    placed = [0.5, -0.5, sim.getObjectPosition(base, -1)[2], 0.0, 0.0, 0.0, 1.0]
    sim.setObjectPose(base, placed, sim.handle_world)
    assert standin.robot_pose() == pytest.approx(Pose(0.5, -0.5, 0.0))  # the model moved
    motor = sim.getObjectPosition(sim.getObject("/PioneerP3DX/leftMotor"), -1)
    assert motor[:2] == pytest.approx([0.5, -0.5 + 0.1655])  # with its children
    sim.setStepping(True)
    _running(sim)
    sim.setJointTargetVelocity(sim.getObject("/PioneerP3DX/rightMotor"), 5.0)
    for _ in range(5):
        sim.step()
    assert standin.robot_pose().distance_to(Pose(0.5, -0.5, 0.0)) > 0.01
    sim.stopSimulation()
    _until(sim, sim.simulation_stopped)
    assert sim.getObjectPose(base, -1) == pytest.approx(placed, abs=1e-12)


def test_numpy_integers_do_not_encode_in_the_client(standin: Standin) -> None:
    sim = _client(standin).require("sim")
    with pytest.raises(Exception, match="illegal argument"):
        sim.getObjectPosition(np.int64(sim.getObject("/PioneerP3DX")), -1)


def test_p3dx_paths_new_and_legacy() -> None:
    with Standin() as server:
        paths = server.paths()
        assert {"/PioneerP3DX", "/PioneerP3DX/leftMotor", "/PioneerP3DX/rightMotor"} <= set(paths)
        assert "/PioneerP3DX/ultrasonicSensor[15]" in paths
    with Standin(legacy_names=True) as server:
        sim = _client(server).require("sim")
        assert sim.getObject("/PioneerP3DX", {"noError": True}) == -1
        assert sim.getObject("/Pioneer_p3dx_leftMotor") >= 0  # a unique alias, short path
        assert "/Pioneer_p3dx/Pioneer_p3dx_leftMotor" in server.paths()


def test_load_model_twice_makes_a_second_copy(standin: Standin) -> None:
    sim = _client(standin).require("sim")
    folder = sim.getStringParam(sim.stringparam_modeldefaultdir)
    handle = sim.loadModel(folder + "/robots/mobile/pioneer p3dx.ttm")
    assert folder + "/robots/mobile/pioneer p3dx.ttm" == P3DX_MODEL_FILE
    assert sim.getObjectAlias(handle, 2) == "/PioneerP3DX[1]"
    assert sim.getObject("/PioneerP3DX[1]") == handle
    with pytest.raises(Exception, match="file not found"):
        sim.loadModel(folder + "/robots/mobile/pioneer p3dx")  # the extension is required


def test_drawing_objects(standin: Standin) -> None:
    sim = _client(standin).require("sim")
    handle = sim.addDrawingObject(sim.drawing_linestrip, 2, 0, -1, 100, [1, 0, 0])
    sim.addDrawingObjectItem(handle | sim.handleflag_addmultiple, [0, 0, 0, 1, 0, 0, 2, 0, 0])
    assert len(standin.world.drawings[handle].items) == 3
    sim.removeDrawingObject(handle)
    assert standin.drawing_count == 0


@pytest.mark.parametrize(("version", "idle_s"), [(4_060_008, 600.0), (4_060_010, 60.0)])
def test_the_idle_time_a_client_asks_for_is_honoured_from_4_6_0_rev10(
    version: int, idle_s: float
) -> None:
    with Standin(version=version) as server, _Raw(server, "c"):  # it asks for 60 s
        assert server.clients["c"].timeout_s == idle_s


@pytest.mark.parametrize(("version", "with_pose"), [(4_070_002, False), (4_080_000, True)])
def test_get_shape_bb_gives_the_size_alone_before_4_8(version: int, with_pose: bool) -> None:
    with Standin(version=version) as server:
        sim = _client(server).require("sim")
        wheel = sim.getObject("/PioneerP3DX/leftMotor/leftWheel")
        box = sim.getShapeBB(wheel)
        size = box[0] if with_pose else box
        assert isinstance(box, tuple) is with_pose
        assert size == pytest.approx([0.195, 0.195, 0.047])


def test_the_property_api_gives_the_version_from_4_8_and_absent_functions_are_unlisted() -> None:
    with Standin(version=4_070_000) as old:
        assert not hasattr(_client(old).require("sim"), "getIntProperty")
    with Standin(version=4_110_000, absent={"getInt32Param"}) as server:
        sim = _client(server).require("sim")
        assert not hasattr(sim, "getInt32Param")
        assert sim.getIntProperty(sim.handle_app, "productVersionNb") == 4_110_000


def test_the_stop_button_waits_for_a_client_that_holds_a_level_until_stop_simulation() -> None:
    """The last pass before a stop is a step: a level held without stepping holds the stop
    too; only sim.stopSimulation (its wrapper resets every level) lets it through."""
    with Standin(running=True) as server:
        holder = _client(server).require("sim")
        holder.setStepping(True)  # and never steps
        other = _client(server).require("sim")
        server.user_stop()
        for _ in range(20):
            assert other.getSimulationState() == 22  # last before stop, for good
        other.stopSimulation()
        _until(other, other.simulation_stopped)
        assert holder.setStepping(True) == 0  # released


def test_a_queued_callback_comes_before_the_reply_and_others_are_told_to_repeat() -> None:
    with Standin(running=True) as server, _Raw(server, "a") as a, _Raw(server, "b") as b:
        server.queue_callback("onButton", [7])
        assert a.ask("sim.getSimulationTime") == {"func": "onButton", "args": [7]}
        # Until "a" answers, the add-on reads no other client's request:
        assert b.ask("sim.getSimulationTime") == {"func": "_*repeat*_", "args": []}
        assert a.ask("_*executed*_", "done") == {"ret": [server.world.time]}
        assert server.callback_answers == [["done"]]
        # "b" had one queued too; then its request is answered.
        assert b.ask("sim.getSimulationTime") == {"func": "onButton", "args": [7]}
        assert b.ask("_*executed*_")["ret"] == [server.world.time]


def test_a_callback_inside_sim_step_comes_before_a_wait() -> None:
    wait = {"func": "_*wait*_", "args": []}
    with Standin(running=True, queue_window_s=60.0) as server, _Raw(server, "c") as raw:
        raw.ask("sim.setStepping", True)
        assert raw.ask("sim.step") == wait
        server.queue_callback("onTimer")
        assert raw.ask("_*executed*_") == {"func": "onTimer", "args": []}
        assert raw.ask("_*executed*_") == wait  # the callback answered: the step goes on
        assert server.callback_answers == [[]]


def test_the_stock_client_answers_a_callback_by_itself() -> None:
    with Standin(running=True) as server:
        sim = _client(server).require("sim")
        sim.setStepping(True)
        server.queue_callback("noSuchPythonFunction", [1, 2])
        sim.step()
        assert server.callback_answers and server.protocol_violations == 0


def test_a_pause_takes_effect_between_steps_and_a_paused_step_returns_at_once() -> None:
    wait = {"func": "_*wait*_", "args": []}
    with Standin(running=True, queue_window_s=0.0) as server, _Raw(server, "c") as raw:
        raw.ask("sim.setStepping", True)
        assert raw.ask("sim.step") == wait
        server.user_pause()  # pressed during the step: the step is still made
        assert server.state == 17
        reply = raw.ask("_*executed*_")
        while reply == wait:
            reply = raw.ask("_*executed*_")
        assert reply == {"ret": []} and server.state == 8
        steps = server.total_steps
        assert raw.ask("sim.step") == wait  # paused: one _*wait*_, then at once
        assert raw.ask("_*executed*_") == {"ret": []} and server.total_steps == steps
    with Standin(paused=True) as paused:
        assert _client(paused).require("sim").getSimulationState() == 8
