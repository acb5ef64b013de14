"""A narrow, typed connection to CoppeliaSim's ZMQ remote API (protocol 2).

It wraps the unchanged PyPI client ``coppeliasim-zmqremoteapi-client`` (which has
no type hints and no receive timeout) and adds what a controller needs from it:

- a bounded wait: the client's REQ socket gets ``RCVTIMEO``, so that nothing
  listening, or a CoppeliaSim that died, ends in a clear :class:`BackendError`
  instead of a call that blocks forever; ``LINGER`` is 0 so that closing never
  hangs on a request that was never delivered;
- one-line errors for the usual failures: no answer, an old CoppeliaSim that speaks
  protocol 1, a function the server does not offer, an error raised by the server;
- a count of round trips (messages sent and answered), for the performance figures;
- Ctrl-C deferred to the end of the call in progress: a REQ socket interrupted
  between its request and its reply cannot be used again, so the first Ctrl-C lets
  the exchange finish and is raised right after it (a second one raises at once).

Every value sent is converted to a plain ``int``/``float``/``str``/``list`` first:
the client's CBOR encoder refuses numpy integers, and CoppeliaSim reads a float
handle as the world frame without saying so.
"""

from __future__ import annotations

import logging
import math
import numbers
import signal
import socket
import threading
import time
import uuid
from collections.abc import Callable, Mapping, Sequence
from types import FrameType
from typing import Any

import cbor2
import zmq
from coppeliasim_zmqremoteapi_client import RemoteAPIClient

from ...errors import BackendError
from .versions import SUPPORTED, Version

__all__ = ["SIM", "Remote", "RemoteError", "plain"]

log = logging.getLogger(__name__)


class SIM:
    """The ``sim`` constants posectl uses (values from CoppeliaRobotics/zmqRemoteApi,
    ``clients/cpp/RemoteAPIObjects.h``; they are stable across 4.6 to 4.10)."""

    handle_world = -1
    handle_all = -2
    handle_scene = -12
    handle_app = -13
    handleflag_addmultiple = 0x1000000
    object_shape_type = 0
    object_joint_type = 1
    drawing_linestrip = 8
    drawing_cyclic = 4096
    modelproperty_scripts_inactive = 512
    modelproperty_not_model = 0xF000
    stringparam_modeldefaultdir = 133
    jointfloatparam_maxvel = 2036
    primitiveshape_cuboid = 3
    primitiveshape_cylinder = 5
    shapeintparam_static = 3003
    shapeintparam_respondable = 3004
    colorcomponent_ambient_diffuse = 0
    simulation_stopped = 0
    simulation_paused = 8
    simulation_advancing = 16
    simulation_advancing_running = 17
    simulation_advancing_lastbeforepause = 19
    simulation_advancing_abouttostop = 21
    simulation_advancing_lastbeforestop = 22
    intparam_stop_request_counter = 29
    intparam_program_full_version = 39


SERVER_IDLE_TIMEOUT_S = 60
"""Idle time after which CoppeliaSim forgets this client (sent with the first request).

The client's default is 600 s; a client that vanished while it held a stepping
level keeps a running simulation waiting that long, so posectl asks for less. The
loop talks to CoppeliaSim every control step, also while the simulation is paused."""

STOCK_CLIENT_IDLE_TIMEOUT_S = 600
"""What the stock Python client asks for (``self.timeout = 10*60``, sent with its first
request only), and the add-on's default for a client that sent none."""


def held_message(endpoint: str, call_timeout_s: float, released: bool) -> str:
    """What to say when ``sim.step`` did not return within ``call_timeout_s`` although
    CoppeliaSim kept answering: another client holds a stepping level and does not step.

    ``released``: posectl stops the simulation it started, and that stop
    (``sim.stopSimulation``) resets every client's stepping level.
    """
    text = (
        f"the simulation of CoppeliaSim at {endpoint} did not advance within "
        f"{call_timeout_s:g} s although CoppeliaSim answers: another client "
        "holds a stepping level without stepping (a program stopped with Ctrl-C while "
        "stepping leaves one behind; the stop button does not release it)"
    )
    if released:
        return (
            text + "; posectl stopped the simulation it had started, which released every "
            "client's stepping level (sim.stopSimulation): run again"
        )
    return (
        text + "; close that program, or run posectl doctor --release (it stops the simulation "
        "with sim.stopSimulation, which releases every client's level); else CoppeliaSim "
        f"forgets that client {STOCK_CLIENT_IDLE_TIMEOUT_S // 60} min after its last message "
        f"(the stock client's idle time; {SERVER_IDLE_TIMEOUT_S} s for posectl's own)"
    )


class RemoteError(BackendError):
    """CoppeliaSim answered a call with an error (``{err: ...}``).

    Attributes
    ----------
    func : str
        The function called, without the ``sim.`` prefix.
    server_message : str
        CoppeliaSim's message, on one line.
    """

    def __init__(self, func: str, server_message: str) -> None:
        super().__init__(f"CoppeliaSim refused sim.{func}: {server_message}")
        self.func = func
        self.server_message = server_message


def plain(value: Any) -> Any:
    """``value`` with every number a built-in ``int``/``float`` and every sequence a list.

    numpy scalars and arrays, and tuples, are converted; ``bool``, ``str`` and
    ``None`` pass through.
    """
    if value is None or isinstance(value, bool | str):
        return value
    if isinstance(value, Mapping):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, numbers.Integral):  # numpy integers register here too
        return int(value)
    if isinstance(value, numbers.Real):
        return float(value)
    if hasattr(value, "tolist"):  # numpy arrays and numpy booleans
        return plain(value.tolist())
    if isinstance(value, Sequence):
        return [plain(v) for v in value]
    raise TypeError(f"cannot send {type(value).__name__} to CoppeliaSim")


def _one_line(message: str) -> str:
    """CoppeliaSim's message on one line (it escapes newlines as ``_=NL=_``)."""
    text = message.replace("_=NL=_", " ").replace("_=TB=_", " ").replace("\n", " ")
    return " ".join(text.split())


class Remote:
    """One connection to CoppeliaSim, with ``sim`` required.

    Parameters
    ----------
    host : str
        Host name or address of the machine running CoppeliaSim.
    port : int
        The ZMQ remote API port (CoppeliaSim's default 23000).
    connect_timeout : float
        Seconds to wait for the first answer.
    call_timeout : float
        Seconds one later call may take before the connection counts as lost.

    Raises
    ------
    BackendError
        Nothing answered within ``connect_timeout`` (reason ``connection-failed``),
        or CoppeliaSim is too old (protocol 1, reason ``protocol-mismatch``).
    """

    def __init__(self, host: str, port: int, connect_timeout: float, call_timeout: float) -> None:
        self.host, self.port = host, port
        self.endpoint = f"tcp://{host}:{port}"
        self.connect_timeout = connect_timeout
        self.call_timeout = call_timeout
        self._trips_before = 0  # round trips of earlier clients (see reopen)
        self.requests = 0  # requests posectl made; the other round trips are _*wait*_ replies
        self.version: Version | None = None  # the server's, read at connect
        self._broken = ""  # why the socket cannot be used any more, or ""
        self._in_call = False
        self._interrupted = False
        self._sigint_installed = False
        self._previous_sigint: Any = None
        self._client: Any = None
        self._sim: Any = None
        self._orphans: list[str] = []  # uuids of broken clients, not yet ended on the server
        self._open(connect_timeout)
        self._install_sigint()

    # -- connection ---------------------------------------------------------------------

    def _probe(self, timeout: float) -> None:
        """Fail at once, naming the cause, when the host is unknown or nothing listens.

        One TCP connection, closed at once (the ZMQ socket would retry in silence, so
        that both would only show as no answer after ``timeout``)."""
        try:
            # IPv4, as the client's ZMQ socket connects (ZMQ_IPV6 is off): a "localhost"
            # that resolves to ::1 first must not be probed there.
            addresses = socket.getaddrinfo(
                self.host, self.port, family=socket.AF_INET, type=socket.SOCK_STREAM
            )
        except (socket.gaierror, UnicodeError) as exc:
            raise BackendError(
                f"cannot find the host {self.host!r} of CoppeliaSim (name lookup failed: "
                f"{getattr(exc, 'strerror', None) or exc}); check --host",
                reason="connection-failed",
            ) from None
        family, kind, proto, _, address = addresses[0]
        try:
            with socket.socket(family, kind, proto) as probe:
                probe.settimeout(timeout)
                probe.connect(address)
        except ConnectionRefusedError:
            raise BackendError(
                f"nothing listens at {self.endpoint} (connection refused): start CoppeliaSim "
                "4.6 or later (its ZMQ remote API server add-on starts with it, on port 23000 "
                "by default), or give its --host and --port",
                reason="connection-failed",
            ) from None
        except TimeoutError:
            raise BackendError(
                f"no answer from {self.host} within {timeout:g} s when connecting to "
                f"{self.endpoint} (a firewall, or the machine is off?); check --host and --port",
                reason="connection-failed",
            ) from None
        except OSError as exc:
            raise BackendError(
                f"cannot connect to CoppeliaSim at {self.endpoint}: {exc.strerror or exc}; "
                "check --host and --port",
                reason="connection-failed",
            ) from None

    def _open(self, timeout: float) -> None:
        started = time.monotonic()
        self._probe(timeout)
        timeout = max(0.001, timeout - (time.monotonic() - started))
        try:
            client = RemoteAPIClient(self.host, self.port)
        except zmq.ZMQError as exc:
            raise BackendError(
                f"cannot connect to CoppeliaSim at {self.endpoint}: {exc}; check --host and --port",
                reason="connection-failed",
            ) from None
        client.socket.setsockopt(zmq.LINGER, 0)
        client.socket.setsockopt(zmq.RCVTIMEO, _millis(timeout))
        client.timeout = SERVER_IDLE_TIMEOUT_S
        if hasattr(client, "initialTimeout"):
            # Newer clients (after 2.0.4) wait 5 s for the first reply on their own and
            # turn the timeout into a plain Exception; posectl's timeout applies instead.
            client.initialTimeout = 0
        self._client = client
        self._broken = ""
        try:
            self._sim = client.require("sim")
            self.requests += 2  # zmqRemoteApi.require and zmqRemoteApi.info
        except zmq.Again:
            self._discard("no answer")
            raise BackendError(
                f"CoppeliaSim at {self.endpoint} accepts connections but did not answer within "
                f"{timeout:g} s: is its simulation paused (CoppeliaSim 4.6 answers nothing while "
                "paused) or is it busy? Resume it; or is another program listening on this port?",
                reason="connection-failed",
            ) from None
        except KeyError:
            # The client read a reply with neither 'ret', 'err' nor 'func': the
            # {success, error} shape of protocol 1 (CoppeliaSim 4.5.1 and earlier).
            self._discard("protocol 1")
            raise BackendError(
                f"CoppeliaSim at {self.endpoint} speaks ZMQ remote API protocol 1 "
                "(CoppeliaSim 4.5.1 or older); posectl needs protocol 2: CoppeliaSim 4.6 or later",
                reason="protocol-mismatch",
            ) from None
        except Exception as exc:
            self._discard("failed")
            raise BackendError(
                f"CoppeliaSim at {self.endpoint} refused to load its sim API: "
                + _one_line(str(exc)),
                reason="connection-failed",
            ) from None
        client.socket.setsockopt(zmq.RCVTIMEO, _millis(self.call_timeout))
        if self.version is None:
            self.version = self._read_version()

    def _read_version(self) -> Version | None:
        """The server's version, with a warning for a release with a known defect or newer
        than those posectl was checked against. None when it cannot be read.

        ``sim.getInt32Param(sim.intparam_program_full_version)`` up to 4.10; from 4.8 that
        function is deprecated, and the property API gives the same number
        (``sim.getIntProperty(sim.handle_app, 'productVersionNb')``)."""
        value = self.int_param("intparam_program_full_version", SIM.intparam_program_full_version)
        if value is None and self.has("getIntProperty"):
            app = getattr(self._sim, "handle_app", SIM.handle_app)
            try:
                value = self.call("getIntProperty", app, "productVersionNb")
            except RemoteError:
                value = None
        if not isinstance(value, int) or isinstance(value, bool):
            return None
        version = Version(value)
        for warning in version.warnings():
            log.warning(
                "posectl: warning: CoppeliaSim %s at %s: %s", version, self.endpoint, warning
            )
        return version

    def int_param(self, name: str, fallback: int) -> int | None:
        """``sim.getInt32Param(sim.<name>)`` (the constant's value from the server's listing,
        else ``fallback``); None where the function is gone or refuses the parameter."""
        if not self.has("getInt32Param"):
            return None
        try:
            value = self.call("getInt32Param", getattr(self._sim, name, fallback))
        except RemoteError:
            return None
        return value if isinstance(value, int) and not isinstance(value, bool) else None

    def _end(self, client: Any, client_uuid: str) -> bool:
        """Tell the server that client ``client_uuid`` is gone (``_*end*_``), through ``client``'s
        socket: it forgets that client at once, with its stepping level, even inside a
        ``sim.step`` (the message is read before any client's call is resumed)."""
        try:
            client.socket.send(cbor2.dumps({"func": "_*end*_", "args": [], "uuid": client_uuid}))
            client.socket.recv()
        except zmq.ZMQError:
            return False
        return True

    def _discard(self, why: str) -> None:
        """Close the client's socket and context without waiting (LINGER 0).

        A socket that still works first ends the client on the server (``_*end*_``); a
        broken one's uuid is kept, to be ended through the next connection."""
        client, self._client, self._sim = self._client, None, None
        self._broken = why
        if client is not None:
            self._trips_before += int(getattr(client, "sendCnt", 0))
            if why != "closed" and not self._end(client, client.uuid):
                self._orphans.append(client.uuid)
            client.context.destroy(linger=0)

    def reopen(self, timeout: float) -> bool:
        """A new connection after this one broke; False when nothing answered.

        Used only to make the robot safe (wheels at zero, simulation stopped) after a
        lost connection or an interrupted call. CoppeliaSim sees a new client.
        """
        if self._client is not None and not self._broken:
            return True
        self._discard(self._broken or "reopened")
        try:
            self._open(timeout)
        except BackendError:
            return False
        self._end_orphans()
        return True

    def _end_orphans(self) -> None:
        """End the clients whose sockets broke: otherwise the server keeps their stepping
        levels, and a simulation posectl attached to waits for them until it forgets them
        (60 s without a message; 600 s before CoppeliaSim 4.6.0-rev10)."""
        while self._orphans and self._client is not None:
            if not self._end(self._client, self._orphans[0]):
                self._discard("no answer")
                return
            self._orphans.pop(0)

    @property
    def usable(self) -> bool:
        """True while calls can be made on this connection."""
        return self._client is not None and not self._broken

    @property
    def round_trips(self) -> int:
        """Messages sent to CoppeliaSim and answered so far (each a request and a reply),
        including the ``_*executed*_`` exchanges of ``sim.step``."""
        current = int(getattr(self._client, "sendCnt", 0)) if self._client is not None else 0
        return self._trips_before + current

    def close(self) -> None:
        """End this client on the server (``_*end*_``) and release the socket; safe to call
        more than once."""
        if self._client is not None and not self._broken:
            self._end_orphans()
            client = self._client
            if client is not None:
                client.socket.setsockopt(zmq.RCVTIMEO, _millis(min(self.call_timeout, 2.0)))
                if self._end(client, client.uuid):
                    self._trips_before += 1
                    self._broken = "closed"
        self._discard("closed")
        self._restore_sigint()

    # -- calls ----------------------------------------------------------------------------

    def has(self, func: str) -> bool:
        """True when CoppeliaSim's ``sim`` module offers ``func``."""
        return self._sim is not None and hasattr(self._sim, func)

    def call(self, func: str, *args: Any) -> Any:
        """Call ``sim.<func>(*args)`` and return its result (None, a value or a tuple).

        Raises
        ------
        RemoteError
            CoppeliaSim raised an error.
        BackendError
            The connection is lost (reason ``connection-lost``) or ``func`` does not
            exist in this CoppeliaSim.
        """
        if self._broken or self._sim is None:
            raise BackendError(
                f"the connection to CoppeliaSim at {self.endpoint} is lost ({self._broken})",
                reason="connection-lost",
            )
        try:
            method = getattr(self._sim, func)
        except AttributeError:
            raise BackendError(self._missing(func), reason="backend-error") from None
        sent = [plain(a) for a in args]
        return self._exchange(func, lambda: method(*sent))

    def _missing(self, func: str) -> str:
        """The message for a function that this CoppeliaSim's ``sim`` does not list."""
        version = self.version
        where = f"at {self.endpoint} has no function sim.{func}"
        if version is None:
            return (
                f"CoppeliaSim {where} and its version cannot be read: posectl supports {SUPPORTED}"
            )
        if version.newer_than_tested:
            return (
                f"CoppeliaSim {version} {where}: it is newer than the releases posectl was "
                f"checked against ({SUPPORTED}); use one of those"
            )
        return f"CoppeliaSim {version} {where}: posectl supports {SUPPORTED}"

    def take_stepping(self) -> None:
        """Hold exactly one stepping level, counted from the current step.

        ``sim.setStepping(True)`` nests, and only the change from level 0 to 1 sets the
        step the client waits for (``desiredStep``) to the current one. A level kept over
        a stop button (which keeps levels but restarts the step count at 0) would let the
        next simulation run free until it passed the old count: then the level is taken
        back to 0 and raised to 1 again."""
        previous = int(self.call("setStepping", True))
        if previous == 0:
            return
        for _ in range(previous + 1):
            self.call("setStepping", False)
        self.call("setStepping", True)

    def step(self) -> bool:
        """``sim.step``, with the ``_*wait*_`` / ``_*executed*_`` exchange driven here and
        bounded: True once the step returned.

        False when the server went on answering ``_*wait*_`` for ``call_timeout`` without
        the step returning: the simulation is held (another client that holds a stepping
        level does not step, or, before CoppeliaSim 4.6.0-rev10, the stop button was
        pressed during the step, which that release's ``sim.step`` never returns from).
        The exchange is then abandoned by ending this client on the server
        (``_*end*_``, read before the step is resumed): the connection stays usable,
        as a new client without a stepping level.

        Raises as :meth:`call` does.
        """
        if self._broken or self._sim is None or not self.has("step"):
            self.call("step")  # raises the error that says why
        return bool(self._exchange("step", self._bounded_step))

    def _bounded_step(self) -> bool:
        client = self._client
        sent: dict[str, Any] = {"func": "sim.step", "args": []}
        client._send(dict(sent))
        deadline = time.monotonic() + self.call_timeout
        reply = client._recv()
        while isinstance(reply, dict) and "func" in reply:
            if reply["func"] == "_*repeat*_":
                # The server was busy with another client's callback: send the same again.
                client._send(dict(sent))
            elif reply["func"] == "_*wait*_" and time.monotonic() > deadline:
                if not self._end(client, client.uuid):
                    raise zmq.Again()  # no answer to the end either: the connection is lost
                self._trips_before += 1
                self._renew(client)
                return False
            else:
                # _*wait*_, or a callback the add-on forwards (a queued sysCall_ext call,
                # {func, args}): posectl offers no callbacks and answers it as the stock
                # client answers one it does not know, done with nothing returned.
                sent = {"func": "_*executed*_", "args": []}
                client._send(dict(sent))
            reply = client._recv()
        if isinstance(reply, dict) and "err" in reply:
            raise Exception(reply["err"])  # as the client's own call raises it
        if not isinstance(reply, dict) or "ret" not in reply:
            raise KeyError("ret")
        return True

    def _renew(self, client: Any) -> None:
        """Give ``client`` a new identity after it was ended on the server (``_*end*_``).

        The add-on creates a client at the first request of an unknown uuid, with the
        ``timeout`` of that request or 600 s; the stock client sends ``ver``, ``lang`` and
        ``timeout`` with its first request only (``sendCnt == 1``). A new uuid and a
        restarted count make the next request that first one again."""
        self._trips_before += int(client.sendCnt)
        client.sendCnt = 0
        client.uuid = str(uuid.uuid4())

    def _exchange(self, func: str, action: Callable[[], Any]) -> Any:
        """Run one call's exchange (``action``), counting it and turning its failures into
        one-line errors; Ctrl-C is held until the exchange is complete."""
        self.requests += 1
        self._in_call = True
        try:
            return action()
        except zmq.Again:
            self._discard("no answer")
            why = "was CoppeliaSim closed?"
            if self.version is not None and not self.version.answers_while_paused:
                why = f"CoppeliaSim {self.version} answers nothing while paused: paused, or closed?"
            raise BackendError(
                f"lost the connection to CoppeliaSim at {self.endpoint}: no answer to sim.{func} "
                f"within {self.call_timeout:g} s ({why})",
                reason="connection-lost",
            ) from None
        except zmq.ZMQError as exc:
            self._discard(str(exc))
            raise BackendError(
                f"lost the connection to CoppeliaSim at {self.endpoint}: {exc}",
                reason="connection-lost",
            ) from None
        except KeyError:
            self._discard("unexpected reply")
            raise BackendError(
                f"CoppeliaSim at {self.endpoint} answered sim.{func} in an unknown format "
                "(protocol 1?); posectl needs CoppeliaSim 4.6 or later",
                reason="protocol-mismatch",
            ) from None
        except Exception as exc:
            raise RemoteError(func, _one_line(str(exc))) from None
        except BaseException:
            # KeyboardInterrupt/SystemExit between request and reply: the REQ socket
            # now waits for a reply that nobody will read; it cannot be used again.
            self._discard("interrupted during a call")
            raise
        finally:
            self._in_call = False
            if self._interrupted:
                self._interrupted = False
                raise KeyboardInterrupt

    # -- Ctrl-C ---------------------------------------------------------------------------

    def _install_sigint(self) -> None:
        if threading.current_thread() is not threading.main_thread():
            return  # signal handlers can only be set from the main thread
        self._previous_sigint = signal.getsignal(signal.SIGINT)
        if self._previous_sigint is signal.SIG_IGN:
            return  # Ctrl-C is ignored in this process: leave it so
        signal.signal(signal.SIGINT, self._on_sigint)
        self._sigint_installed = True

    def _restore_sigint(self) -> None:
        if not self._sigint_installed:
            return
        if threading.current_thread() is threading.main_thread():
            # None: a handler not set from Python; the default is the closest equivalent.
            signal.signal(signal.SIGINT, self._previous_sigint or signal.default_int_handler)
        self._sigint_installed = False

    def _on_sigint(self, signum: int, frame: FrameType | None) -> None:
        if self._in_call and not self._interrupted:
            self._interrupted = True  # raised when the exchange in progress is complete
            return
        previous = self._previous_sigint
        if callable(previous):
            previous(signum, frame)
        else:
            raise KeyboardInterrupt


def _millis(seconds: float) -> int:
    return max(1, math.ceil(seconds * 1000.0))
