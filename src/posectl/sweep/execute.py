"""Running a sweep's chunks: here, on local worker processes, or on a Dask cluster.

Wherever a chunk runs, its result is the same (a chunk is self-contained and every
engine is deterministic); the :class:`~posectl.sweep.sink.ResultSink` puts results
back in run order. Chunks are handed out a few at a time (at most two per worker in
flight), so that memory is bounded by the chunks in flight. Ctrl-C stops handing out
chunks, ends the workers, and leaves the sink with every chunk that finished; an
internal error (a bug, :mod:`posectl.crash`) here or in a worker does the same, and
is kept in :attr:`SweepRun.error` for the caller to raise once the results are written.
"""

from __future__ import annotations

import signal
import time
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from typing import Any

from ..crash import InWorker, is_internal
from ..distributed import SCHEDULER_TIMEOUT_S, WORKER_WAIT_S
from ..evaluate.hygiene import die_with_parent, pool_context
from ..evaluate.runs import capped_jobs
from .chunks import ChunkResult, run_chunk
from .plan import Chunk, SweepPlan
from .sink import ResultSink

__all__ = ["SweepRun", "execute_sweep"]

ChunkCallback = Callable[[ChunkResult], None]


@dataclass(frozen=True)
class SweepRun:
    """How a sweep ran.

    Attributes
    ----------
    where : str
        ``this process``, ``N local processes`` or ``Dask cluster ADDRESS (N threads)``.
    workers : int
        Processes (or cluster threads) used.
    wall_time_s : float
        Wall-clock time of the runs, s.
    stopped_by : str
        ``interrupted`` (Ctrl-C), ``terminated (SIGTERM)`` or the line of a lost Dask
        cluster (``no Dask worker for 30 s at ADDRESS``,
        :class:`~posectl.distributed.ClusterLost`) when that ended it before every chunk
        finished; else empty.
    error : Exception or None
        The internal error that ended it before every chunk finished
        (:func:`posectl.crash.is_internal`; from a worker, an
        :class:`~posectl.crash.InternalError`), or None.
    """

    where: str
    workers: int
    wall_time_s: float
    stopped_by: str = ""
    error: Exception | None = field(default=None, compare=False)

    @property
    def interrupted(self) -> bool:
        """Ctrl-C or SIGTERM ended it before every chunk finished."""
        return bool(self.stopped_by)

    @property
    def complete(self) -> bool:
        """Every chunk finished: neither an interrupt nor an internal error ended it."""
        return not self.stopped_by and self.error is None


def _ignore_interrupt() -> None:
    """Ctrl-C and a SIGTERM to the process group reach the workers too: they leave
    both to this process, which ends them (SIGKILL); a worker dies with its parent
    (the forkserver, which dies with the sweep), so a killed sweep leaves none behind."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    die_with_parent()


def execute_sweep(
    plan: SweepPlan,
    sink: ResultSink,
    *,
    jobs: int | None = None,
    scheduler: str | None = None,
    client: Any = None,
    scheduler_timeout_s: float = SCHEDULER_TIMEOUT_S,
    worker_wait_s: float = WORKER_WAIT_S,
    on_chunk: ChunkCallback | None = None,
) -> SweepRun:
    """Run every chunk of ``plan`` into ``sink``.

    Parameters
    ----------
    plan : SweepPlan
        The runs.
    sink : ResultSink
        Where results go (in any order).
    jobs : int or None
        Local worker processes (at most one per CPU); None for one per CPU, 1 for
        this process alone.
        Not used with ``scheduler``.
    scheduler : str or None
        Address of a running Dask scheduler to send the chunks to.
    client : distributed.Client or None
        A client of that scheduler already connected (:func:`posectl.distributed.connect`),
        closed here when the sweep ends.
    scheduler_timeout_s : float
        Seconds to connect to ``scheduler`` when ``client`` is None.
    worker_wait_s : float
        Seconds to wait for a worker when the cluster has none; then the sweep ends as
        on Ctrl-C (:class:`~posectl.distributed.ClusterLost`, its line in ``stopped_by``).
    on_chunk : callable or None
        Called here after each chunk is in the sink (progress).
    """
    began = time.perf_counter()

    def take(result: ChunkResult) -> None:
        sink.add(result)
        if on_chunk is not None:
            on_chunk(result)

    stopped_by, error = "", None
    if scheduler is not None:
        from ..distributed import connect, run_on_cluster, workers_of

        client = client or connect(scheduler, scheduler_timeout_s)
        workers = workers_of(client)
        where = f"Dask cluster {scheduler} ({workers} thread{'' if workers == 1 else 's'})"
    else:
        workers = max(1, min(capped_jobs(jobs)[0], plan.chunk_count))  # at most one per CPU
        where = "this process" if workers == 1 else f"{workers} local processes"
    try:
        if scheduler is not None:
            try:
                run_on_cluster(client, run_chunk, plan.chunks(), lambda _, r: take(r),
                               window=2 * workers, worker_wait_s=worker_wait_s)  # fmt: skip
            finally:
                client.close()
        elif workers == 1:
            for chunk in plan.chunks():
                take(run_chunk(chunk))
        else:
            _run_local(plan, workers, take)
    except KeyboardInterrupt as stop:  # Ctrl-C, SIGTERM (errors.Terminated), ClusterLost
        stopped_by = str(stop) or "interrupted"
    except Exception as failure:  # a bug: the sweep ends as on Ctrl-C, the caller raises it
        if not is_internal(failure):
            raise
        error = failure
    return SweepRun(where, workers, time.perf_counter() - began, stopped_by, error)


_IN_WORKER = InWorker(run_chunk, "sweep worker process")


def _run_local(plan: SweepPlan, workers: int, take: ChunkCallback) -> None:
    executor = ProcessPoolExecutor(
        max_workers=workers,
        mp_context=pool_context(run_chunk.__module__),
        initializer=_ignore_interrupt,
    )
    chunks = plan.chunks()
    running: set[Future[ChunkResult]] = set()

    def submit() -> None:
        chunk: Chunk | None = next(chunks, None)
        if chunk is not None:
            running.add(executor.submit(_IN_WORKER, chunk))

    try:
        for _ in range(2 * workers):
            submit()
        while running:
            finished, _ = wait(running, return_when=FIRST_COMPLETED)
            running -= finished
            failed = [future for future in finished if future.exception() is not None]
            for future in finished - set(failed):  # kept before a failure goes up
                take(future.result())
                submit()
            if failed:
                failed[0].result()  # raises the chunk's exception
    except BaseException:
        # Ctrl-C, SIGTERM (or a failed chunk): end the workers now rather than after
        # their chunks (they ignore SIGTERM).
        for process in list(getattr(executor, "_processes", {}).values()):
            process.kill()
        executor.shutdown(wait=False, cancel_futures=True)
        raise
    executor.shutdown(wait=True)
