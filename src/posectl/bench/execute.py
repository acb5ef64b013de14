"""Running a suite under each setting: one run per (setting, case), in parallel.

Every run builds its own backend from its configuration (``make_backend``, as
``posectl run`` does) and goes through :func:`posectl.jobs.run`, so the bench works
the same on every backend and no run can leak state into the next. Runs are
spread over worker processes (:class:`concurrent.futures.ProcessPoolExecutor`);
results are put back in (setting, case) order, so everything but the wall-clock
figures is the same whatever the number of jobs.

A setting whose simulator lives outside this process (``Backend.in_process`` is
False, as for CoppeliaSim: one scene that every run shares) runs its cases one
after the other in this process. Every case starts at its own start pose on every
backend: on CoppeliaSim the robot is placed there (``[coppeliasim] place_robot``)
and put back where it stood after the run.
"""

from __future__ import annotations

import contextlib
import os
import signal
import time
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..backends import make_backend
from ..cases import Case
from ..config import Config
from ..crash import InWorker, raise_internal
from ..distributed import WORKER_WAIT_S
from ..errors import PosectlError
from ..guards import quiet_numerics
from ..jobs import run
from ..record.trace import Trace
from .hygiene import die_with_parent, pool_context
from .metrics import CaseResult, measure, measure_trace
from .report import unique_safe_names
from .settings import BenchSetting
from .suites import Suite
from .timing import TimedBackend

__all__ = [
    "BenchResult",
    "CaseResult",
    "CaseTask",
    "available_cores",
    "capped_jobs",
    "case_config",
    "default_jobs",
    "run_bench",
    "run_case",
]


@dataclass(frozen=True)
class CaseTask:
    """One run to do: a case under a setting.

    Attributes
    ----------
    index : int
        Position of the result: ``setting_index * len(cases) + case_index``.
    setting : str
        The setting's label.
    case : Case
        Start and goal.
    config : Config
        The setting's configuration with the case's start and goal.
    trace_dir : Path or None
        The folder to write the run's ``summary.json`` and ``trace.csv`` into
        (``TRACES/SETTING/CASE``, names unique after :func:`safe_name`), or None.
    """

    index: int
    setting: str
    case: Case
    config: Config
    trace_dir: Path | None = None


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


def available_cores() -> int:
    """The number of CPUs this process may use."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return max(1, os.cpu_count() or 1)


def default_jobs() -> int:
    """The number of worker processes by default: one per CPU this process may use."""
    return available_cores()


def capped_jobs(jobs: int | None) -> tuple[int, str]:
    """The worker processes to start for ``jobs`` asked (None: the default), at most one
    per CPU (each worker holds ~50 MB and a CPU-bound run), and a note when capped."""
    cores = available_cores()
    if jobs is None or jobs <= cores:
        return jobs or cores, ""
    return cores, f"--jobs {jobs}: capped at {cores}, the number of CPUs this process may use"


def case_config(config: Config, case: Case) -> Config:
    """``config`` driving from the case's start to its goal.

    The run starts at the case's start on every backend: CoppeliaSim's robot is
    placed there (``[coppeliasim] place_robot``). The bench never paces to the wall
    clock: it measures simulated time.
    """
    return config.updated(
        {
            "run": {"start": list(case.start), "goal": list(case.goal), "realtime": False},
            "coppeliasim": {"place_robot": True},
        }
    )


def _wheel_speed_limit(config: Config) -> float:
    """The wheel speed of the physical reference: the normalization's limit, or the
    motors' own if lower, rad/s."""
    return min(config.control.phi_norm, config.robot.max_wheel_speed)


def run_case(task: CaseTask) -> CaseResult:
    """Run one case (in a worker process or here) and measure it.

    A backend that cannot be built (a simulator that went away) makes a result
    with the error's reason, so that one bad run does not lose the others. An
    internal error (a bug, :mod:`posectl.crash`) that ended the run is raised, the
    wheels stopped: the bench ends on it as on Ctrl-C.
    """
    config = task.config
    try:
        backend = TimedBackend(make_backend(config))
    except PosectlError as failure:
        return _failed(task, getattr(failure, "reason", "error"), str(failure))
    try:
        result = run(config, backend=backend)
    finally:
        backend.close()
    raise_internal(result.exception)
    metrics = measure(result, _wheel_speed_limit(config), backend.compute_time_us)
    files: tuple[Path, ...] = ()
    missing: tuple[tuple[Path, str], ...] = ()
    if task.trace_dir is not None:
        from ..jobs import summary_of
        from ..record.files import write_run
        from ..record.outdir import ResultFiles

        written = ResultFiles(task.trace_dir)
        write_run(written, summary_of(result, config), result.trace)
        files, missing = tuple(written.written), tuple(written.missing.items())
    x, y, _ = result.trace.true_pose()
    path = np.column_stack([x, y]).reshape(-1, 2)
    return CaseResult(
        task.setting, task.case, metrics, path, result.start, result.goal, files, missing
    )


def _failed(task: CaseTask, reason: str, detail: str) -> CaseResult:
    start, goal = task.case.start_pose, task.case.goal_pose
    metrics = measure_trace(
        Trace(),
        task.config.robot.description(),
        start=start,
        goal=goal,
        final=start,
        reason=reason,
        detail=detail,
        end_time_s=0.0,
        steps=0,
        wheel_speed_rad_s=_wheel_speed_limit(task.config),
    )
    return CaseResult(task.setting, task.case, metrics, np.array([[start.x, start.y]]), start, goal)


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
    worker_wait_s: float = WORKER_WAIT_S,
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
    worker_wait_s : float or None
        With ``client``: seconds to wait for a worker when the cluster has none, then
        :class:`~posectl.distributed.ClusterLost`.

    Raises
    ------
    ConfigError, BackendError
        A setting whose backend cannot be built (checked before any run).
    KeyboardInterrupt
        A run was interrupted (Ctrl-C), or the cluster lost
        (:class:`~posectl.distributed.ClusterLost`); runs not started are cancelled.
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

        run_on_cluster(client, run_case, pooled, lambda t, r: finished(r, t), window=2 * workers,
                       worker_wait_s=worker_wait_s)  # fmt: skip
    elif pooled:
        _run_pooled(pooled, workers, finished)
    pooled_indices = {task.index for task in pooled}
    for task in tasks:
        if task.index not in pooled_indices:
            finished(run_case(task), task)
    complete = tuple(result for result in results if result is not None)
    wall_time = time.perf_counter() - wall_start
    return BenchResult(suite, tuple(settings), complete, workers, wall_time, external)


_QUIET = contextlib.ExitStack()


def _start_worker() -> None:
    """Ctrl-C reaches the workers too (the whole process group gets it): an idle
    worker ignores it, instead of dying with a traceback. A worker dies with its
    parent (the forkserver, which dies with the bench): a killed bench leaves no
    worker behind."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    die_with_parent()
    _QUIET.enter_context(quiet_numerics())  # for the worker's life


def _run_in_worker(task: CaseTask) -> CaseResult:
    """:func:`run_case` in a worker: Ctrl-C during the run ends it as ``interrupted``
    (the loop stops the wheels and reports), like a run in this process."""
    signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        return run_case(task)
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)


_IN_WORKER = InWorker(_run_in_worker, "bench worker process")


def _run_pooled(
    tasks: Sequence[CaseTask], workers: int, finished: Callable[[CaseResult, CaseTask], None]
) -> None:
    executor = ProcessPoolExecutor(
        max_workers=workers, mp_context=pool_context(__name__), initializer=_start_worker
    )
    try:
        futures: dict[Future[CaseResult], CaseTask] = {
            executor.submit(_IN_WORKER, task): task for task in tasks
        }
        for future in as_completed(futures):
            finished(future.result(), futures[future])
    finally:
        # Waiting here matters: an executor left to the garbage collector does not
        # cancel its pending runs, and the interpreter would then wait for them all.
        # The runs still going end at once on Ctrl-C (reason interrupted).
        executor.shutdown(wait=True, cancel_futures=True)
