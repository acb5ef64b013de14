"""Tasks on an existing Dask cluster (``--scheduler ADDRESS`` of sweep and bench).

The cluster's workers need posectl installed (the same version: tasks are plain
pickled functions and data of this package). Tasks are submitted in a window of at
most ``window`` in flight, so that a sweep of a million runs never holds all of its
chunks at once; results come back as they finish, in any order. Needs the
``posectl[dask]`` extra (``dask.distributed``).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any, TypeVar

from .crash import InWorker
from .errors import ConfigError

__all__ = ["connect", "run_on_cluster"]

T = TypeVar("T")
R = TypeVar("R")


def connect(address: str, timeout_s: float = 5.0) -> Any:
    """A ``dask.distributed.Client`` of the scheduler at ``address``
    (``tcp://host:8786``), or a one-line ConfigError."""
    try:
        from distributed import Client
    except ImportError:
        raise ConfigError(
            f"--scheduler {address!r}: dask.distributed is not installed; "
            "pip install 'posectl[dask]'"
        ) from None
    try:
        return Client(address, timeout=timeout_s)
    except (OSError, TimeoutError, ValueError) as exc:
        message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ConfigError(
            f"--scheduler {address!r}: no Dask scheduler answered ({message}); expected "
            "the address of a running scheduler, e.g. tcp://host:8786"
        ) from None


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
) -> None:
    """``function(item)`` for every item as a task on the cluster of ``client``;
    ``on_result(item, result)`` here as each finishes.

    At most ``window`` tasks are in flight. An exception (Ctrl-C here, or a task that
    failed, which is re-raised) cancels the tasks not yet finished. A task's internal
    error comes back as an :class:`~posectl.crash.InternalError` with the task's own
    traceback and versions.
    """
    from distributed import as_completed

    task = InWorker(function, f"Dask task {getattr(function, '__name__', 'posectl')}")
    pending = iter(items)
    submitted: dict[Any, T] = {}

    def submit() -> Any:
        item = next(pending, None)
        if item is None:
            return None
        future = client.submit(task, item, pure=False)
        submitted[future] = item
        return future

    first = [f for f in (submit() for _ in range(max(1, window))) if f is not None]
    flow = as_completed(first)
    try:
        for future in flow:
            item = submitted.pop(future)
            result = future.result()
            future.release()
            on_result(item, result)
            following = submit()
            if following is not None:
                flow.add(following)
    finally:
        if submitted:
            client.cancel(list(submitted))
