"""The test double's ZMQ remote API server (protocol 2): requests, clients, stepping."""

from __future__ import annotations

import inspect
import math
import socket
import threading
import time
from collections import Counter, deque
from collections.abc import Callable, Collection
from dataclasses import dataclass, field
from typing import Any

import cbor2
import zmq

from ...geometry import Pose
from .constants import (
    CONSTANTS,
    DEFAULT_VERSION,
    LUA_LINE,
    PAUSED,
    PROPERTY_API_SINCE,
    REFUSED,
    RUNNING,
    STOPPED,
    V1_MISMATCH,
    WRONG_TYPE,
    StandinError,
)
from .sim_api import SimApi
from .world import World


@dataclass
class _Client:
    """What the server add-on keeps per client uuid (``allClients[uuid]``)."""

    timeout_s: float  # idle time after which the client is forgotten
    idle_since: float  # monotonic time of the last reply sent to it
    level: int = 0  # stepping level (sim.setStepping nests)
    desired_step: int = 0  # the step the client waits for (``desiredStep``)
    in_step: bool = False  # inside sim.step: sent _*wait*_, takes the next request as executed
    step_from: int = 0  # the step count when sim.step began (``cs``)
    step_running: bool = False  # the simulation was running when sim.step began
    waits: int = 0  # _*wait*_ replies sent to this client
    # Queued sysCall_ext calls (``asyncFuncCalls``): (name, args), forwarded as callbacks
    callbacks: deque[tuple[str, list[Any]]] = field(default_factory=deque)
    # What to answer once the callback sent to this client is answered (_*executed*_)
    after_callback: Callable[[], Any] | None = None


SERVER_DEFAULT_IDLE_S = 600.0
"""The add-on forgets a client after 10 min without a message, or after the ``timeout`` of
its first request (honoured from CoppeliaSim 4.6.0-rev10)."""


_DIE = object()
_ORIGIN = Pose(0.0, 0.0, 0.0)


class Standin:
    """A stand-in CoppeliaSim serving the ZMQ remote API on loopback, in a thread.

    Parameters
    ----------
    port : int
        TCP port; 0 picks a free one (read :attr:`port` after :meth:`start`).
    protocol : int
        2 (CoppeliaSim 4.6+) or 1 (4.5.1 and earlier: ``{success, ret|error}`` replies,
        no ``zmqRemoteApi.require``).
    robot : bool
        Put a P3DX in the initial scene.
    robot_pose : Pose
        Pose of its wheel axle's midpoint (m, m, rad).
    legacy_names : bool
        Name the P3DX as scenes from before CoppeliaSim 4.3 do (``Pioneer_p3dx``,
        ``Pioneer_p3dx_leftMotor``, ...).
    goal : Pose or None
        Put a dummy ``/Goal`` at this pose.
    running : bool
        Start with the simulation running (it then advances on its own, at
        ``free_run_rate`` steps per second, while no client holds a stepping level).
    tilt_deg : (float, float)
        Roll and pitch of the floor under the robot, degrees.
    axle_offset : float
        Position of the wheel axle along the base object's x axis, m.
    dt, physics_dt : float
        Simulation step and physics step, s (CoppeliaSim's defaults 0.05 and 0.005).
    die_after_steps : int or None
        After that many simulation steps, vanish: the next request gets no reply and
        the socket closes.
    user_stop_after_steps : int or None
        After that many steps, stop the simulation as the user's stop button does
        (stepping levels are kept: only ``sim.stopSimulation`` resets them).
    version : int
        What ``sim.getInt32Param(sim.intparam_program_full_version)`` reports
        (major·10⁶ + minor·10⁴ + patch·100 + revision: 4090006 is 4.9.0-rev6). It
        selects the add-on's behaviour of that release: before 4.6.0-rev10 the
        ``timeout`` a client sends is ignored (600 s) and ``sim.step`` counts the
        steps a client asked for (``desiredStep + 1``), so after the stop button it
        waits until the simulation passes the old step count again; before 4.7.0 the
        server answers nothing while the simulation is paused.
    silent_while_paused : bool or None
        Answer nothing while paused (None: as ``version`` says).
    refuse : collection of str
        ``sim`` functions (without ``sim.``) answered with an error, as another
        server, or a scene that forbids them, would (``addDrawingObject``...).
    idle_timeout_s : float or None
        Forget every client after this many seconds without a message, whatever it
        asked for (for tests that cannot wait CoppeliaSim's minute).
    queue_window_s : float
        How long the add-on keeps reading its queue once a message came during a
        simulation step (``msgQueueTimeout_running``, 2 ms): a client in ``sim.step``
        gets ``_*wait*_`` again after each ``_*executed*_`` until that time is over
        and the step advances.
    stall_after_steps : int or None
        After that many steps, stop reading requests (a CoppeliaSim that hangs)
        until :meth:`end_stall`.
    paused : bool
        Start with the simulation running and paused (as the pause button leaves it).
    absent : collection of str
        ``sim`` functions (without ``sim.``) left out of the module's listing, as a
        release that removed them would (the client's ``sim`` then lacks them):
        ``getInt32Param``... of the block deprecated from 4.8. The property API
        (``getIntProperty``) is listed from 4.8 on.
    """

    def __init__(
        self,
        *,
        port: int = 0,
        protocol: int = 2,
        robot: bool = True,
        robot_pose: Pose = _ORIGIN,
        legacy_names: bool = False,
        goal: Pose | None = None,
        running: bool = False,
        tilt_deg: tuple[float, float] = (0.0, 0.0),
        axle_offset: float = 0.0,
        dt: float = 0.05,
        physics_dt: float = 0.005,
        free_run_rate: float = 20.0,
        die_after_steps: int | None = None,
        user_stop_after_steps: int | None = None,
        version: int = DEFAULT_VERSION,
        silent_while_paused: bool | None = None,
        refuse: Collection[str] = (),
        idle_timeout_s: float | None = None,
        queue_window_s: float = 0.002,
        stall_after_steps: int | None = None,
        paused: bool = False,
        absent: Collection[str] = (),
    ) -> None:
        if protocol not in (1, 2):
            raise ValueError(f"protocol must be 1 or 2, got {protocol!r}")
        self.version = version
        self.legacy_step = version < 4_060_010
        self.silent_while_paused = (
            version < 4_070_000 if silent_while_paused is None else silent_while_paused
        )
        self.idle_timeout_s = idle_timeout_s
        self.queue_window_s = queue_window_s
        self.stall_after_steps = stall_after_steps
        self._stall_over = threading.Event()
        self.requested_port = port
        self.port = port
        self.protocol = protocol
        self.lock = threading.RLock()
        self.world = World(
            robot=robot, robot_pose=robot_pose, legacy_names=legacy_names, goal=goal,
            tilt_deg=tilt_deg, axle_offset=axle_offset, dt=dt, physics_dt=physics_dt,
        )  # fmt: skip
        self.calls: Counter[str] = Counter()
        """Requests received, by function name (``_*executed*_`` included)."""
        self.requests = 0
        self.stepped_steps = 0  # steps made while the asking client held a stepping level
        self.clients: dict[str, _Client] = {}
        self.protocol_violations = 0
        self.sim_required = False
        self.die_after_steps = die_after_steps
        self.user_stop_after_steps = user_stop_after_steps
        self.free_run_rate = free_run_rate
        self.on_request: Callable[[str], None] | None = None
        """Called with each request's function name before it is handled (test hooks)."""
        self.world.version = version
        self.refuse = frozenset(refuse)
        self._api = SimApi(self.world, self.calls)
        self._functions = {
            name: function
            for name, function in self._api.functions().items()
            if name not in absent and (name != "getIntProperty" or version >= PROPERTY_API_SINCE)
        }
        self.callback_answers: list[list[Any]] = []
        """The ``args`` of each ``_*executed*_`` that answered a forwarded callback."""
        self._callback_to: _Client | None = None  # the client a callback waits for
        self._signatures = {name: inspect.signature(f) for name, f in self._functions.items()}
        self._thread: threading.Thread | None = None
        self._closing = threading.Event()
        self._ready = threading.Event()
        self._failure: BaseException | None = None
        self._free_run_since = time.monotonic()
        # The add-on's queue window: it reads requests for queue_window_s from the first
        # one that comes in a simulation step, then lets the step advance if no client
        # holding a stepping level still wants this step (handleQueue in sysCall_actuation).
        self._window_since: float | None = None
        if running or paused:
            self.world.request_start()
            self.world.pending = None
            self.world.state = PAUSED if paused else RUNNING

    # -- life -----------------------------------------------------------------------------

    @property
    def endpoint(self) -> str:
        return f"tcp://127.0.0.1:{self.port}"

    def start(self) -> Standin:
        """Bind and serve in a daemon thread; returns once the socket is listening."""
        self._thread = threading.Thread(target=self._serve, name="coppeliasim-standin", daemon=True)
        self._thread.start()
        self._ready.wait(10.0)
        if self._failure is not None:
            raise RuntimeError(f"stand-in CoppeliaSim could not start: {self._failure}")
        return self

    def close(self) -> None:
        """Stop serving and release the port."""
        self._closing.set()
        if self._thread is not None:
            self._thread.join(10.0)

    @property
    def alive(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def __enter__(self) -> Standin:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _serve(self) -> None:
        context = zmq.Context()
        sock = context.socket(zmq.REP)
        sock.setsockopt(zmq.LINGER, 0)
        try:
            if self.requested_port:
                sock.bind(f"tcp://127.0.0.1:{self.requested_port}")
            else:
                self.port = sock.bind_to_random_port("tcp://127.0.0.1")
        except zmq.ZMQError as exc:
            self._failure = exc
            self._ready.set()
            sock.close()
            context.term()
            return
        self._ready.set()
        try:
            while not self._closing.is_set():
                if self._silent():
                    # The add-on reads its queue only from its script's callbacks; a
                    # paused 4.6 or a hanging CoppeliaSim calls none: requests wait.
                    self._closing.wait(0.005)
                    continue
                if not sock.poll(5):
                    with self.lock:
                        self._forget_idle()
                        self._free_run()
                        self._advance_if_ready()
                    continue
                with self.lock:
                    if self._silent():  # paused (or stalled) while the request came
                        continue
                    raw = sock.recv()
                    reply = self._handle(raw)
                if reply is _DIE:
                    break
                sock.send(cbor2.dumps(reply))
        finally:
            sock.close(linger=0)
            context.term()

    # -- requests -------------------------------------------------------------------------

    def _handle(self, raw: bytes) -> Any:
        self.requests += 1
        w = self.world
        if self.die_after_steps is not None and w.total_steps >= self.die_after_steps:
            return _DIE
        self._forget_idle()
        self._free_run()
        w.tick(held=self._held())
        self._open_window()
        request = cbor2.loads(raw)
        if not isinstance(request, dict):
            return {"err": "malformed request"}
        func = str(request.get("func", ""))
        self.calls[func] += 1
        if self.on_request is not None:
            self.on_request(func)
        args = list(request.get("args") or [])
        count = request.get("argsL", len(args))
        args = (args + [None] * count)[:count] if isinstance(count, int) else args
        if self.protocol == 1:
            return self._handle_v1(func, args)
        uuid = request.get("uuid")
        if not uuid:
            # A protocol-1 client: what CoppeliaSim 4.6+ answers it.
            return {"success": False, "error": V1_MISMATCH}
        if func == "_*end*_":
            # Read before any client's coroutine is resumed: it ends a client even
            # inside sim.step, and its stepping level goes with it.
            ended = self.clients.pop(str(uuid), None)
            if ended is not None and ended is self._callback_to:
                self._callback_to = None
            return {}
        client = self._client(str(uuid), request)
        waiting_for = self._callback_to
        if waiting_for is not None and waiting_for is not client:
            # The add-on waits for one client's answer to a callback (callRemoteFunction,
            # inside an ext call): every other client is told to send its request again.
            return {"func": "_*repeat*_", "args": []}
        if client.after_callback is not None:
            if func != "_*executed*_":
                self.protocol_violations += 1
                return {"err": f"expected _*executed*_ after a callback, got {func}"}
            self.callback_answers.append(args)
            self._callback_to = None
            then, client.after_callback = client.after_callback, None
            return self._with_callbacks(client, then)
        if client.in_step:
            if func != "_*executed*_":
                self.protocol_violations += 1
            return self._step_reply(client)
        return self._with_callbacks(client, lambda: self._request(client, func, args))

    def _request(self, client: _Client, func: str, args: list[Any]) -> Any:
        """A request of a client that is neither in a step nor answering a callback."""
        w = self.world
        if func == "zmqRemoteApi.require":
            if args[:1] != ["sim"]:
                return {"err": f"{LUA_LINE}: module '{args[0] if args else ''}' not found"}
            self.sim_required = True
            return {"ret": []}
        if func == "zmqRemoteApi.info":
            if args[:1] != ["sim"]:
                return {"ret": [None]}
            return {"ret": [self._info()]}
        if not func.startswith("sim.") or not self.sim_required:
            return {"err": f"No such function: {func}"}
        name = func[4:]
        if name == "setStepping":
            previous = client.level
            if args and args[0]:
                if client.level == 0:
                    client.desired_step = w.steps
                client.level += 1
            elif client.level > 0:
                client.level -= 1
            return {"ret": [previous]}
        if name == "step":
            return self._begin_step(client)
        if name == "stopSimulation":
            for other in self.clients.values():
                # The add-on's wrapper, before the stop itself:
                other.level = 0
                other.desired_step = w.steps + 10
        return self._call(name, args, lambda ret: {"ret": ret}, lambda err: {"err": err})

    def _with_callbacks(self, client: _Client, then: Callable[[], Any]) -> Any:
        """The client's queued callbacks first, one per exchange (``{func, args}``, answered
        ``_*executed*_``), as the add-on forwards them at the start of each request and
        before each ``_*wait*_`` of a step; then the reply ``then`` makes."""
        if not client.callbacks:
            return then()
        name, args = client.callbacks.popleft()
        client.after_callback = then
        self._callback_to = client
        return {"func": name, "args": args}

    def _held(self) -> bool:
        """A client holds a stepping level and has not asked for the next step."""
        return any(
            c.level > 0 and c.desired_step <= self.world.steps for c in self.clients.values()
        )

    def _client(self, uuid: str, request: dict[str, Any]) -> _Client:
        client = self.clients.get(uuid)
        if client is not None:
            client.idle_since = time.monotonic()
        else:
            timeout = SERVER_DEFAULT_IDLE_S
            asked = request.get("timeout")
            if not self.legacy_step and isinstance(asked, int | float):
                timeout = float(asked)
            if self.idle_timeout_s is not None:
                timeout = self.idle_timeout_s
            client = _Client(timeout, time.monotonic(), desired_step=self.world.steps)
            self.clients[uuid] = client
        return client

    def _begin_step(self, client: _Client) -> Any:
        """``sim.step`` from a client, as the add-on's ``sim.step`` begins it."""
        w = self.world
        if self.legacy_step:
            # 4.6.0-rev0..rev8: the wait lasts while desiredStep > currentStep.
            if w.state == STOPPED:
                return {"ret": []}
            if client.level > 0:
                client.desired_step += 1
            if client.desired_step <= w.steps:
                return {"ret": []}
        else:
            client.step_running = w.state not in (STOPPED, PAUSED)
            if client.step_running and client.level > 0:
                client.desired_step = w.steps + 1
        client.step_from = w.steps
        client.in_step = True
        return self._wait(client)

    def _step_reply(self, client: _Client) -> Any:
        """The next request of a client inside ``sim.step`` (its ``_*executed*_``): the
        reply of ``sim.step`` once the step advanced, ``_*wait*_`` again until then."""
        w = self.world
        self._advance_if_ready()
        if self.legacy_step:
            done = client.desired_step <= w.steps
        else:
            done = not client.step_running or w.steps != client.step_from
        if not done:
            return self._with_callbacks(client, lambda: self._wait(client))
        client.in_step = False
        return {"ret": []}

    def _wait(self, client: _Client) -> Any:
        client.waits += 1
        return {"func": "_*wait*_", "args": []}

    def _advance_if_ready(self) -> None:
        """One simulation step, once every client holding a stepping level asked for it
        and the add-on's queue window is over (``sysCall_actuation``)."""
        w = self.world
        stepping = [c for c in self.clients.values() if c.level > 0]
        if not w.running or not stepping:
            return
        if any(c.desired_step <= w.steps for c in stepping):
            return
        since = self._window_since
        if since is not None and time.monotonic() - since < self.queue_window_s:
            return
        self._window_since = None
        w.advance()
        self.stepped_steps += 1
        self._inject_user_stop()

    def _open_window(self) -> None:
        """A request came: it opens a queue window, or, the window being over, first lets
        the step advance (if every stepping client wants it) and opens the next one."""
        now = time.monotonic()
        since = self._window_since
        if since is not None and now - since >= self.queue_window_s:
            self._advance_if_ready()
            if self._window_since is not None:
                self._window_since = now
        elif since is None:
            self._window_since = now

    def _forget_idle(self) -> None:
        now = time.monotonic()
        for uuid, client in list(self.clients.items()):
            if now - client.idle_since > client.timeout_s:
                del self.clients[uuid]
                if client is self._callback_to:
                    self._callback_to = None

    def _silent(self) -> bool:
        if self.silent_while_paused and self.world.state == PAUSED:
            return True
        limit = self.stall_after_steps
        return (
            limit is not None and self.world.total_steps >= limit and not self._stall_over.is_set()
        )

    def end_stall(self) -> None:
        """Answer again after ``stall_after_steps`` (the hanging CoppeliaSim recovers)."""
        self._stall_over.set()

    def _call(
        self, name: str, args: list[Any], ok: Callable[[list[Any]], Any], fail: Callable[[str], Any]
    ) -> Any:
        function = self._functions.get(name)
        if function is None:
            return fail(f"No such function: sim.{name}")
        if name in self.refuse:
            return fail(f"{LUA_LINE}: in sim.{name}: {REFUSED}")
        while args and args[-1] is None:  # Lua drops trailing nils: defaults apply
            args = args[:-1]
        try:
            self._signatures[name].bind(*args)
        except TypeError:  # too few or too many arguments
            return fail(f"{LUA_LINE}: in sim.{name}: {WRONG_TYPE}")
        try:
            return ok(list(function(*args)))
        except StandinError as exc:
            return fail(f"{LUA_LINE}: in sim.{name}: {exc}")
        except Exception as exc:  # a bug here must fail the test, not hang the client
            return fail(f"stand-in CoppeliaSim failed in sim.{name}: {type(exc).__name__}: {exc}")

    def _handle_v1(self, func: str, args: list[Any]) -> Any:
        """CoppeliaSim 4.5.1's server: no uuid, no require, ``{success, ret|error}``."""
        if func == "zmqRemoteApi.info" and args[:1] == ["sim"]:
            return {"success": True, "ret": [self._info()]}
        if not func.startswith("sim."):
            return {"success": False, "error": f"No such function: {func}"}
        return self._call(
            func[4:],
            args,
            lambda ret: {"success": True, "ret": ret},
            lambda err: {"success": False, "error": err},
        )

    def _info(self) -> dict[str, Any]:
        listing: dict[str, Any] = {name: {"func": {}} for name in self._functions}
        listing.update({name: {"func": {}} for name in ("setStepping", "step")})
        listing.update({name: {"const": value} for name, value in CONSTANTS.items()})
        return listing

    def _inject_user_stop(self) -> None:
        limit = self.user_stop_after_steps
        if limit is not None and self.world.total_steps >= limit and self.world.running:
            self.user_stop_after_steps = None
            self.world.request_stop()

    def _free_run(self) -> None:
        """A running simulation that no client steps advances on its own."""
        now = time.monotonic()
        w = self.world
        if not w.running or any(c.level > 0 for c in self.clients.values()):
            self._free_run_since = now
            return
        due = int((now - self._free_run_since) * self.free_run_rate)
        for _ in range(min(due, 100)):
            w.advance()
        if due:
            self._free_run_since = now

    # -- what tests look at -------------------------------------------------------------

    def user_stop(self) -> None:
        """Stop the simulation as the stop button does (stepping levels are kept)."""
        with self.lock:
            self.world.request_stop()

    def user_pause(self) -> None:
        """Pause the simulation as the pause button does: between two simulation steps,
        so once the step a client is in is made."""
        with self.lock:
            in_step = any(c.in_step and c.step_running for c in self.clients.values())
            self.world.request_pause(in_step=in_step)

    def queue_callback(self, name: str, args: list[Any] | None = None) -> None:
        """A ``sysCall_ext`` call for a function the add-on does not have (e.g. from a
        custom UI): queued for every connected client, which gets it as a callback
        (``{func: name, args}``) before the reply to its next request or the next
        ``_*wait*_`` of its step, and must answer ``_*executed*_``."""
        with self.lock:
            for client in self.clients.values():
                client.callbacks.append((name, list(args or [])))

    def user_resume(self) -> None:
        """Resume a paused simulation as the start button does."""
        with self.lock:
            self.world.pause_at_step_end = False
            if self.world.state == PAUSED:
                self.world.state = RUNNING

    def handle(self, path: str) -> int:
        """The handle at ``path`` (-1 when there is none)."""
        with self.lock:
            return self.world.find(path)

    def robot_pose(self, path: str = "/PioneerP3DX") -> Pose:
        """The true pose of the robot's wheel axle midpoint (m, m, rad)."""
        with self.lock:
            return self.world.robots[self.world.find(path)].pose

    def pose_at_stop(self, path: str = "/PioneerP3DX") -> Pose:
        """The robot's true pose just before the last stop (which puts it back at its start)."""
        with self.lock:
            return self.world.poses_at_stop[self.world.find(path)]

    def motor_targets(self, path: str = "/PioneerP3DX") -> tuple[float, float]:
        """(right, left) target velocities of the robot's motors, rad/s."""
        with self.lock:
            robot = self.world.robots[self.world.find(path)]
            objects = self.world.objects
            return (
                objects[robot.right].joint_target_velocity,
                objects[robot.left].joint_target_velocity,
            )

    def model_property(self, path: str = "/PioneerP3DX") -> int:
        with self.lock:
            return self.world.objects[self.world.find(path)].model_property

    def object_pose(self, path: str) -> Pose:
        """The planar pose of any object (x, y of its origin, yaw of its x axis)."""
        with self.lock:
            rotation, position = self.world.world(self.world.find(path))
            return Pose(float(position[0]), float(position[1]),
                        math.atan2(rotation[1, 0], rotation[0, 0]))  # fmt: skip

    def paths(self) -> list[str]:
        """Every object's full path, in scene order."""
        with self.lock:
            return [self.world.path(o.handle) for o in self.world.scene_order()]

    def stepping_levels(self) -> list[int]:
        with self.lock:
            return [c.level for c in self.clients.values()]

    @property
    def state(self) -> int:
        with self.lock:
            return self.world.state

    @property
    def drawing_count(self) -> int:
        with self.lock:
            return len(self.world.drawings)

    @property
    def script_overrides(self) -> int:
        with self.lock:
            return self.world.script_overrides

    @property
    def total_steps(self) -> int:
        with self.lock:
            return self.world.total_steps


def free_port() -> int:
    """A TCP port on loopback that nothing listens on (for the "CoppeliaSim absent" case)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.bind(("127.0.0.1", 0))
        port: int = probe.getsockname()[1]
    return port
