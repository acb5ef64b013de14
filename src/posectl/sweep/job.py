"""The whole of ``posectl sweep`` as one library call: :func:`sweep_to_folder` checks the
plan's folder, claims it, runs every chunk (SIGTERM ends it as Ctrl-C does) and writes
every file (:mod:`posectl.sweep.run` describes them)."""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Sequence
from pathlib import Path

from ..distributed import SCHEDULER_TIMEOUT_S, WORKER_WAIT_S
from ..errors import ConfigError
from ..record.outdir import OutputFolder
from .plan import SweepPlan
from .run import SweepResult, check_disk, gain_check, predicted_regimes, write_outputs

__all__ = ["check_sweep", "sweep_to_folder"]


def check_sweep(
    plan: SweepPlan, out: OutputFolder | Path | str | None, trace_points: Sequence[int] = ()
) -> None:
    """Refuse (ConfigError), before any folder is claimed, a sweep whose runs files would
    not fit on the disk of ``out`` (default: under ``runs/``) or whose ``trace_points``
    are not points of the plan."""
    folder = out.folder if isinstance(out, OutputFolder) else Path(out or "runs")
    check_disk(folder, plan.size)
    for point in trace_points:
        if point >= len(plan.points):
            raise ConfigError(
                f"--traces {point}: no such point; expected 0 to {len(plan.points) - 1}"
            )


def sweep_to_folder(
    plan: SweepPlan,
    out: OutputFolder | Path | str | None = None,
    *,
    overwrite: bool = False,
    jobs: int | None = None,
    scheduler: str | None = None,
    scheduler_timeout_s: float = SCHEDULER_TIMEOUT_S,
    worker_wait_s: float = WORKER_WAIT_S,
    plots: bool = True,
    trace_points: Sequence[int] = (),
    command_line: str = "",
    on_progress: Callable[[int], None] | None = None,
) -> SweepResult:
    """Run ``plan`` and write every file into ``out``.

    Parameters
    ----------
    plan : SweepPlan
        What to run (:func:`posectl.sweep.plan_sweep`).
    out : OutputFolder, Path, str or None
        The results folder: one the caller holds (:meth:`OutputFolder.claim`), or a
        path checked (:func:`check_sweep`) and claimed here before any run (default: a
        new timestamped folder under ``runs/sweep/``).
    overwrite : bool
        With a path: replace an earlier posectl result there.
    jobs : int or None
        Local worker processes (at most one per CPU); None for one per CPU.
    scheduler : str or None
        Send the chunks to the Dask scheduler at this address (``tcp://host:8786``).
    scheduler_timeout_s, worker_wait_s : float
        With ``scheduler``: seconds to reach it and hear its handshake, and to wait for
        a worker when it has none (then the sweep ends as on Ctrl-C, its line in
        ``result.ran.stopped_by``); :mod:`posectl.distributed`.
    plots : bool
        Draw the figures.
    trace_points : sequence of int
        Points whose cases also get ``summary.json`` and ``trace.csv`` (a sweep that
        ended early writes none).
    command_line : str
        Recorded in ``sweep.json``.
    on_progress : callable or None
        Called with the runs done after each chunk.

    With a path, a file that cannot be written raises
    :class:`~posectl.record.outdir.WriteError` once the others are written, and an
    internal error (:mod:`posectl.crash`) that ended the sweep is raised once what
    finished is written; with a folder the caller holds, both are left to the caller
    (``folder.check()``, :func:`posectl.crash.raise_internal` of ``result.ran.error``).
    Ctrl-C or SIGTERM ends the sweep with what finished written
    (``result.ran.interrupted``).
    """
    from ..crash import broken_runs, raise_internal, reported_in
    from ..errors import sigterm_as_interrupt
    from .execute import execute_sweep
    from .sink import ResultSink, parquet_available

    if not isinstance(out, OutputFolder):
        check_sweep(plan, out, trace_points)
        with (
            OutputFolder.claim(out, kind="sweep", overwrite=overwrite) as folder,
            reported_in(folder),
        ):
            result = sweep_to_folder(plan, folder, jobs=jobs, scheduler=scheduler,
                                     scheduler_timeout_s=scheduler_timeout_s,
                                     worker_wait_s=worker_wait_s, plots=plots,
                                     trace_points=trace_points, command_line=command_line,
                                     on_progress=on_progress)  # fmt: skip
            folder.check()
            raise_internal(result.ran.error)
        return result
    folder = out
    from ..distributed import connect, quiet_logs

    with quiet_logs() if scheduler is not None else contextlib.nullcontext():
        # a cluster that does not answer is found before any run
        client = None if scheduler is None else connect(scheduler, scheduler_timeout_s)
        names = [case.name for case in plan.suite.cases]
        sink = ResultSink(folder, plan.axes, plan.points, names, parquet=parquet_available())
        try:
            with sigterm_as_interrupt():
                ran = execute_sweep(
                    plan, sink, jobs=jobs, scheduler=scheduler, client=client,
                    worker_wait_s=worker_wait_s,
                    on_chunk=None if on_progress is None else lambda _: on_progress(sink.done),
                )  # fmt: skip
        finally:
            aggregates = sink.finish()  # runs.csv renamed: what finished is kept
    checks = gain_check(plan)
    files = write_outputs(
        folder, plan, aggregates, ran, sink, command_line=command_line, plots=plots,
        trace_points=trace_points if ran.complete else (), checks=checks,
    )  # fmt: skip
    # the other runs went on; the tracebacks go to a report in the folder, not the terminal
    broken = broken_runs(sink.errors, sink.broken, folder) if sink.broken else ""
    return SweepResult(plan, aggregates, ran, sink.done, files, predicted_regimes(plan, checks),
                       sink.one_by_one, broken)  # fmt: skip
