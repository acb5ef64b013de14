"""Tasks on an existing Dask cluster (``--scheduler ADDRESS`` of sweep and bench).

The cluster's workers need posectl installed (the same version: tasks are plain
pickled functions and data of this package). Tasks are submitted in a window of at
most ``window`` in flight, so that a sweep of a million runs never holds all of its
chunks at once; results come back as they finish, in any order. Needs the
``posectl[dask]`` extra (``dask.distributed``).

What can go wrong with a cluster, and what is done about it:

- Connecting is bounded by ``timeout_s`` (``--scheduler-timeout``, 5 s). Dask's own
  connect waits for the scheduler's handshake without a timeout, and reads the
  handshake's length from the first 8 bytes it gets, so a server that accepts and
  stays silent hangs it and one that answers junk makes it allocate exabytes.
  :func:`connect` therefore first hears the handshake itself, with a deadline and a
  bounded read, and hands the address to ``Client`` only when it is one.
- A worker that dies: the scheduler runs its tasks again on the other workers, up to
  ``distributed.scheduler.allowed-failures`` deaths per task (the scheduler's
  setting, 3 by default); a task that outlives more ends the job (:class:`ClusterLost`).
  ``retries=`` of ``submit`` is left at 0: it reruns a task that *raised*, and a
  posectl task raises only for a bug or a bad setting, which would raise again.
- No worker left: the job waits ``worker_wait_s`` (``--worker-wait``, 30 s) for one,
  then ends as on Ctrl-C with the line ``no Dask worker for N s`` (:class:`ClusterLost`),
  keeping what finished.
"""

from __future__ import annotations

import logging
import socket
import struct
import time
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from typing import Any, TypeVar

from .crash import InWorker
from .errors import ConfigError
from .schema import Setting

__all__ = [
    "SCHEDULER_TIMEOUT",
    "SCHEDULER_TIMEOUT_S",
    "WORKER_WAIT",
    "WORKER_WAIT_S",
    "ClusterLost",
    "check_address",
    "connect",
    "quiet_logs",
    "run_on_cluster",
    "workers_of",
]

T = TypeVar("T")
R = TypeVar("R")

log = logging.getLogger(__name__)

SCHEDULER_TIMEOUT_S = 5.0
"""Default of ``--scheduler-timeout``, s."""

WORKER_WAIT_S = 30.0
"""Default of ``--worker-wait``, s."""

SCHEDULER_TIMEOUT = Setting(
    "float", "s", "Seconds to reach the scheduler and hear its Dask handshake; else one "
    "line and exit 2, before any run.", minimum=0.0, exclusive=True, maximum=3600.0,
)  # fmt: skip
"""``--scheduler-timeout``: what it accepts and its help."""

WORKER_WAIT = Setting(
    "float", "s", "With --scheduler: when the cluster has no worker left, wait this long for "
    "one, then stop as on Ctrl-C (what finished is written, exit 130).",
    minimum=0.0, exclusive=True, maximum=86400.0,
)  # fmt: skip
"""``--worker-wait``: what it accepts and its help."""

_HEADER = struct.Struct("Q")
"""The length prefix of a Dask message on TCP (``distributed.comm.tcp``)."""

_HANDSHAKE_MAX_BYTES = 65536
"""A Dask handshake is a msgpack map of about 60 bytes (compression, python,
pickle-protocol); a length prefix above this is not one."""

_POLL_S = 1.0
"""Seconds between two looks at the cluster's workers while no task finishes."""


class ClusterLost(KeyboardInterrupt):
    """The cluster can no longer run the tasks (no worker for the wait, a task whose
    workers all died): the job ends as on Ctrl-C, keeping what finished; the message is
    the line printed (``no Dask worker for 30 s``)."""


def connect(address: str, timeout_s: float = SCHEDULER_TIMEOUT_S) -> Any:
    """A ``dask.distributed.Client`` of the scheduler at ``address`` (``tcp://host:8786``
    or ``host:8786``), or a one-line ConfigError within about ``timeout_s`` seconds.

    A refused connection is tried again until the time is up (a scheduler that is
    starting); a server that stays silent or answers something other than a Dask
    handshake is refused without waiting for more. Other schemes Dask knows
    (``inproc://`` of a cluster in this process, ``tls://``, ``ws://``, ``ucx://``) go to
    ``Client`` unchecked: their handshake is not plain bytes on a socket.
    """
    timeout_s = SCHEDULER_TIMEOUT.check(timeout_s, "--scheduler-timeout")
    tcp = check_address(address)
    from distributed import Client

    if tcp is not None:
        _hear_handshake(address, *tcp, time.monotonic() + timeout_s, timeout_s)
    try:
        return Client(address, timeout=timeout_s)
    except Exception as exc:  # any failure here is the far end's (the address is checked)
        message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ConfigError(
            f"--scheduler {address!r}: no Dask scheduler answered ({message}); expected "
            "the address of a running scheduler, e.g. tcp://host:8786"
        ) from None


def check_address(address: str) -> tuple[str, int] | None:
    """Host and port of the ``tcp://`` scheduler address ``address`` (None for another
    scheme Dask knows), or a one-line ConfigError: not such an address, or
    dask.distributed not installed."""
    try:
        from distributed.comm.addressing import parse_address, parse_host_port
        from distributed.comm.registry import get_backend
    except ImportError:
        raise ConfigError(
            f"--scheduler {address!r}: dask.distributed is not installed; "
            "pip install 'posectl[dask]'"
        ) from None

    expected = "expected tcp://host:port, e.g. tcp://127.0.0.1:8786"
    try:
        scheme, location = parse_address(address)
        get_backend(scheme)
        if scheme != "tcp":
            return None
        host, port = parse_host_port(location)
    except (TypeError, ValueError) as exc:
        problem = "its port is not a number" if "int()" in str(exc) else str(exc)
        raise ConfigError(f"--scheduler {address!r}: {problem}; {expected}") from None
    if not host or not 0 < port < 65536:
        raise ConfigError(f"--scheduler {address!r}: no host or port; {expected}")
    return host, port


def _hear_handshake(address: str, host: str, port: int, deadline: float, timeout_s: float) -> None:
    """Return when the server at ``host:port`` sends a Dask handshake before ``deadline``
    (a monotonic time); a one-line ConfigError otherwise. Reads at most
    :data:`_HANDSHAKE_MAX_BYTES` bytes."""

    def refuse(what: str) -> ConfigError:
        return ConfigError(
            f"--scheduler {address!r}: {what}; expected the address of a running Dask "
            "scheduler, e.g. tcp://host:8786"
        )

    connection = _open(address, host, port, deadline, timeout_s)
    with connection:
        header = _receive(connection, _HEADER.size, deadline)
        if header is None:
            raise refuse(
                f"accepted the connection but sent no Dask handshake in {timeout_s:g} s "
                "(--scheduler-timeout): not a Dask scheduler, or a stalled one"
            )
        if not header:
            raise refuse("closed the connection without a Dask handshake")
        if len(header) < _HEADER.size:
            raise refuse(f"sent {header!r}, not a Dask handshake (not a Dask scheduler)")
        (size,) = _HEADER.unpack(header)
        if not 0 < size <= _HANDSHAKE_MAX_BYTES:
            raise refuse(f"answered {header!r}, not a Dask handshake (not a Dask scheduler)")
        body = _receive(connection, size, deadline)
    if body is None or len(body) < size:
        raise refuse("sent a cut Dask handshake (not a Dask scheduler, or it hung up)")
    if not _is_handshake(body):
        raise refuse(f"answered {header!r}…, not a Dask handshake (not a Dask scheduler)")


def _open(address: str, host: str, port: int, deadline: float, timeout_s: float) -> socket.socket:
    """A TCP connection to ``host:port``, tried again while it is refused until
    ``deadline``; a one-line ConfigError otherwise."""
    delay_s = 0.01
    while True:
        try:
            left_s = max(deadline - time.monotonic(), 1e-3)  # the last try after a refusal
            return socket.create_connection((host, port), timeout=left_s)
        except socket.gaierror as exc:
            raise ConfigError(
                f"--scheduler {address!r}: unknown host {host!r} ({exc.strerror}); expected "
                "the address of a running Dask scheduler, e.g. tcp://host:8786"
            ) from None
        except ConnectionRefusedError:
            left_s = deadline - time.monotonic()
            if left_s > 0:
                time.sleep(min(delay_s, left_s))  # a scheduler starting: Dask tries again too
                delay_s = min(2 * delay_s, 0.5)
                continue
            cause = "connection refused"
        except TimeoutError:
            cause = "no answer"
        except OSError as exc:
            cause = exc.strerror or type(exc).__name__
        raise ConfigError(
            f"--scheduler {address!r}: no Dask scheduler answered in {timeout_s:g} s ({cause}); "
            "expected the address of a running scheduler, e.g. tcp://host:8786"
        )


def _receive(connection: socket.socket, size: int, deadline: float) -> bytes | None:
    """Up to ``size`` bytes from ``connection``: fewer when it closes first, None when
    nothing came before ``deadline``; what came so far when the time is up with some."""
    got = bytearray()
    while len(got) < size:
        left_s = deadline - time.monotonic()
        if left_s <= 0:
            return bytes(got) if got else None
        connection.settimeout(left_s)
        try:
            chunk = connection.recv(size - len(got))
        except TimeoutError:
            return bytes(got) if got else None
        except OSError:
            break
        if not chunk:
            break
        got += chunk
    return bytes(got)


def _is_handshake(body: bytes) -> bool:
    """True when ``body`` (after the length prefix) is Dask's handshake: frames whose
    first is a msgpack map with ``python`` and ``pickle-protocol``."""
    import msgpack
    from distributed.protocol.utils import unpack_frames

    if len(body) < _HEADER.size:
        return False
    (frames,) = _HEADER.unpack_from(body)
    if not 0 < frames <= len(body) // _HEADER.size - 1:
        return False
    try:
        first = unpack_frames(body)[0]
        message = msgpack.unpackb(first, use_list=False)
    except Exception:  # junk: whatever msgpack makes of it
        return False
    return isinstance(message, dict) and {"python", "pickle-protocol"} <= message.keys()


def workers_of(client: Any) -> int:
    """Worker threads the cluster has now (at least 1)."""
    return max(1, int(sum(client.nthreads().values())))


def run_on_cluster(
    client: Any,
    function: Callable[[T], R],
    items: Iterable[T],
    on_result: Callable[[T, R], None],
    *,
    window: int,
    worker_wait_s: float = WORKER_WAIT_S,
) -> None:
    """``function(item)`` for every item as a task on the cluster of ``client``;
    ``on_result(item, result)`` here as each finishes.

    At most ``window`` tasks are in flight. An exception (Ctrl-C here, or a task that
    failed, which is re-raised) cancels the tasks not yet finished. A task's internal
    error comes back as an :class:`~posectl.crash.InternalError` with the task's own
    traceback and versions. A worker that dies has its tasks run again on the others
    (by the scheduler, see the module's description); with no worker for
    ``worker_wait_s`` seconds, or a task whose workers all died, :class:`ClusterLost`.
    """
    # Dask's FutureCancelledError derives from it; older Dask raises it itself
    from concurrent.futures import CancelledError

    from distributed import KilledWorker, wait

    worker_wait_s = WORKER_WAIT.check(worker_wait_s, "--worker-wait")
    task = InWorker(function, f"Dask task {getattr(function, '__name__', 'posectl')}")
    pending = iter(items)
    submitted: dict[Any, T] = {}
    address = client.scheduler.address
    alone_since: float | None = None  # when the cluster was first seen without a worker

    def submit() -> None:
        item = next(pending, None)
        if item is not None:
            submitted[client.submit(task, item, pure=False)] = item

    for _ in range(max(1, window)):
        submit()
    try:
        while submitted:
            try:
                finished = wait(
                    list(submitted),
                    timeout=min(_POLL_S, worker_wait_s),
                    return_when="FIRST_COMPLETED",
                ).done
            except TimeoutError:
                finished = set()
            except CancelledError as cancelled:
                raise _cancelled(cancelled, address) from None
            if finished or _has_workers(client, address):
                alone_since = None
            elif alone_since is None:
                alone_since = time.monotonic()
                log.warning(
                    "posectl: warning: no Dask worker at %s; waiting up to %g s for one "
                    "(--worker-wait)", address, worker_wait_s,
                )  # fmt: skip
            elif time.monotonic() - alone_since >= worker_wait_s:
                raise ClusterLost(f"no Dask worker for {worker_wait_s:g} s at {address}")
            for future in finished:
                item = submitted.pop(future)
                try:
                    result = future.result()
                except CancelledError as cancelled:
                    raise _cancelled(cancelled, address) from None
                except KilledWorker as killed:
                    deaths = killed.allowed_failures + 1
                    raise ClusterLost(
                        f"Dask task {killed.task} was running on {deaths} "
                        f"worker{'s' if deaths > 1 else ''} that died (the scheduler's "
                        f"distributed.scheduler.allowed-failures is {killed.allowed_failures}) "
                        f"at {address}"
                    ) from None
                future.release()
                on_result(item, result)
                submit()
    finally:
        if submitted:
            client.cancel(list(submitted))


def _has_workers(client: Any, address: str) -> bool:
    """True when the cluster has a worker now; :class:`ClusterLost` when the scheduler
    cannot be asked."""
    try:
        return bool(client.nthreads())
    except OSError:  # distributed's CommClosedError too
        raise ClusterLost(f"lost the Dask scheduler at {address}") from None


def _scheduler_lost(address: str, timeout_s: float = 1.0) -> bool:
    """Whether the scheduler at ``address`` is gone (what older Dask, which gives no
    reason for a cancel, leaves to be asked): a ``tcp://`` one that refuses a connection
    or gives none in ``timeout_s`` s. Other schemes: not known, False."""
    try:
        host_port = check_address(address)
    except ConfigError:
        return False
    if host_port is None:
        return False
    try:
        socket.create_connection(host_port, timeout=timeout_s).close()
    except OSError:  # refused, timed out, unreachable
        return True
    return False


def _cancelled(cancelled: Exception, address: str) -> ClusterLost:
    """The line of tasks Dask cancelled (not posectl): the scheduler lost, mostly."""
    reasons = {group.reason for group in getattr(cancelled, "error_groups", ())}
    reasons |= {getattr(cancelled, "reason", "")} - {""}
    if "scheduler-connection-lost" in reasons or (not reasons and _scheduler_lost(address)):
        return ClusterLost(f"lost the Dask scheduler at {address}")
    said = f" ({', '.join(sorted(reasons))})" if reasons else ""  # older Dask gives none
    return ClusterLost(f"Dask cancelled the tasks at {address}{said}")


@contextmanager
def quiet_logs() -> Iterator[None]:
    """Inside, dask.distributed's own log lines are not printed in this process (a lost
    scheduler is logged with a traceback): posectl says what they mean, in one line."""
    import distributed  # noqa: F401  (its handlers are set up on import)

    handlers = logging.getLogger("distributed").handlers
    for handler in handlers:
        handler.addFilter(_silent)
    try:
        yield
    finally:
        for handler in handlers:
            handler.removeFilter(_silent)


def _silent(record: logging.LogRecord) -> bool:
    return False
