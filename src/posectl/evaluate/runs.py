"""One run of a case, measured, and the worker pool that runs many.

Every run builds its own backend from its configuration (``make_backend``, as
``posectl run`` does) and goes through :func:`posectl.jobs.run`, so a run works the
same on every backend and no run can leak state into the next. The bench
(:mod:`posectl.bench.job`) and the sweep's ``runs`` engine both run cases this way;
:func:`run_pooled` spreads them over worker processes
(:class:`concurrent.futures.ProcessPoolExecutor`, workers that die with their parent:
:mod:`.hygiene`).
"""

from __future__ import annotations

import contextlib
import os
import re
import signal
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..backends import make_backend
from ..cases import Case
from ..config import Config
from ..control.guard import ControllerError
from ..crash import InWorker, raise_internal
from ..errors import PosectlError
from ..guards import quiet_numerics
from ..jobs import run
from ..record.trace import Trace
from .hygiene import die_with_parent, pool_context
from .metrics import CaseResult, measure, measure_trace
from .timing import TimedBackend

__all__ = [
    "CaseResult",
    "CaseTask",
    "available_cores",
    "capped_jobs",
    "case_config",
    "default_jobs",
    "run_case",
    "run_pooled",
    "safe_name",
    "unique_safe_names",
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


def safe_name(text: str) -> str:
    """``text`` made safe as a file or folder name (letters, digits, ``._=+-``)."""
    return re.sub(r"[^A-Za-z0-9._=+-]+", "_", text).strip(".") or "_"


def unique_safe_names(texts: Sequence[str]) -> list[str]:
    """:func:`safe_name` of each text, made unique (compared case-blind, as some file
    systems do) by a suffix ``-2``, ``-3``, ...: cases ``a/b`` and ``a_b`` get folders
    ``a_b`` and ``a_b-2`` instead of one overwriting the other."""
    taken: set[str] = set()
    names = []
    for text in texts:
        name = base = safe_name(text)
        index = 1
        while name.lower() in taken:
            index += 1
            name = f"{base}-{index}"
        taken.add(name.lower())
        names.append(name)
    return names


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
    with the error's reason, so that one bad run does not lose the others; so does a
    controller that breaks (reason ``controller-error``, its error kept for the
    report). An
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
    broke = result.exception if isinstance(result.exception, ControllerError) else None
    return CaseResult(
        task.setting, task.case, metrics, path, result.start, result.goal, files, missing, broke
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


def run_pooled(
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
