"""The bench's library job: a suite run under each setting, one run per (setting, case).

Every run goes through the evaluation floor's :func:`posectl.evaluate.runs.run_case`
(its own backend, :func:`posectl.jobs.run`), spread over its worker pool; results are
put back in (setting, case) order, so everything but the wall-clock figures is the same
whatever the number of jobs.

A setting whose simulator lives outside this process (``Backend.in_process`` is
False, as for CoppeliaSim: one scene that every run shares) runs its cases one
after the other in this process. Every case starts at its own start pose on every
backend: on CoppeliaSim the robot is placed there (``[coppeliasim] place_robot``)
and put back where it stood after the run.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..backends import make_backend
from ..config import Config
from ..evaluate.metrics import CaseResult
from ..evaluate.runs import (
    CaseTask,
    case_config,
    default_jobs,
    run_case,
    run_pooled,
    unique_safe_names,
)
from ..evaluate.suites import Suite
from .settings import BenchSetting

__all__ = ["BenchResult", "ProgressCallback", "run_bench"]


@dataclass(frozen=True)
class BenchResult:
    """A suite run under each setting.

    Attributes
    ----------
    suite : Suite
        The cases.
    settings : tuple of BenchSetting
        The settings, in the order given.
    results : tuple of CaseResult
        Setting by setting, each in the suite's case order.
    jobs : int
        Worker processes used (1: all in this process).
    wall_time_s : float
        Wall-clock duration of the whole bench, s.
    external : tuple of str
        Labels of the settings whose simulator lives outside this process: their
        cases ran one at a time here, on the one scene (each with the robot placed
        at the case's start, and put back after).
    """

    suite: Suite
    settings: tuple[BenchSetting, ...]
    results: tuple[CaseResult, ...]
    jobs: int
    wall_time_s: float
    external: tuple[str, ...] = ()

    def of(self, label: str) -> list[CaseResult]:
        """The results of the setting labelled ``label``, in case order."""
        return [result for result in self.results if result.setting == label]

    def _repr_html_(self) -> str:
        """How a notebook shows the bench: every setting's numbers side by side and the
        histograms (:func:`posectl.bench.plots.bench_html`)."""
        from .plots import bench_html

        return bench_html(self)


ProgressCallback = Callable[[CaseResult, int, int], None]
"""Called with (the result just finished, results done, results in all)."""


def _external(config: Config) -> bool:
    """True when the setting's simulator lives outside this process: it is then driven
    one run at a time (one scene, one robot). Building the backend once here, with a
    case's configuration, also makes a simulator that is missing, or a CoppeliaSim
    whose simulation runs (the robot cannot be placed), fail at once with its
    one-line error, before any run starts."""
    backend = make_backend(config)
    try:
        return not backend.in_process
    finally:
        backend.close()


def run_bench(
    suite: Suite,
    settings: Sequence[BenchSetting],
    *,
    jobs: int | None = None,
    trace_dir: Path | None = None,
    on_result: ProgressCallback | None = None,
    client: Any = None,
) -> BenchResult:
    """Run every case of ``suite`` under every setting.

    Parameters
    ----------
    suite : Suite
        The cases.
    settings : sequence of BenchSetting
        The settings to compare (labels unique).
    jobs : int or None
        Worker processes; None for one per CPU, 1 to run everything in this process.
    trace_dir : Path or None
        Where to keep each run's ``summary.json`` and ``trace.csv``, or None.
    on_result : callable or None
        Progress callback, see :data:`ProgressCallback`.
    client : distributed.Client or None
        A client of a Dask cluster (:func:`posectl.distributed.connect`): the runs
        of embedded simulators are sent there as tasks instead of to local processes.

    Raises
    ------
    ConfigError, BackendError
        A setting whose backend cannot be built (checked before any run).
    KeyboardInterrupt
        A run was interrupted (Ctrl-C); runs not started are cancelled.
    Exception
        An internal error (:mod:`posectl.crash`; from a worker, an
        :class:`~posectl.crash.InternalError`); runs not started are cancelled.
    """
    wall_start = time.perf_counter()
    cases = suite.cases
    setting_dirs = unique_safe_names([setting.label for setting in settings])
    case_dirs = unique_safe_names([case.name for case in cases])
    tasks = [
        CaseTask(
            s * len(cases) + c, setting.label, case, case_config(setting.config, case),
            None if trace_dir is None else trace_dir / setting_dirs[s] / case_dirs[c],
        )
        for s, setting in enumerate(settings)
        for c, case in enumerate(cases)
    ]  # fmt: skip
    external = tuple(
        setting.label
        for s, setting in enumerate(settings)
        if cases and _external(tasks[s * len(cases)].config)
    )
    pooled = [task for task in tasks if task.setting not in external]
    if client is not None:
        from ..distributed import workers_of

        workers = workers_of(client)
    else:
        workers = min(jobs or default_jobs(), len(pooled))
    if workers <= 1 and client is None:
        pooled, workers = [], 1
    results: list[CaseResult | None] = [None] * len(tasks)
    done = 0

    def finished(result: CaseResult, task: CaseTask) -> None:
        nonlocal done
        results[task.index] = result
        done += 1
        if on_result is not None:
            on_result(result, done, len(tasks))
        if result.metrics.reason == "interrupted":  # its detail: interrupted, or SIGTERM's
            raise KeyboardInterrupt(result.metrics.detail)

    if pooled and client is not None:
        from ..distributed import run_on_cluster

        run_on_cluster(client, run_case, pooled, lambda t, r: finished(r, t), window=2 * workers)
    elif pooled:
        run_pooled(pooled, workers, finished)
    pooled_indices = {task.index for task in pooled}
    for task in tasks:
        if task.index not in pooled_indices:
            finished(run_case(task), task)
    complete = tuple(result for result in results if result is not None)
    wall_time = time.perf_counter() - wall_start
    return BenchResult(suite, tuple(settings), complete, workers, wall_time, external)
