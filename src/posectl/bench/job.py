"""The bench's library jobs: a suite run under each setting, one run per (setting, case)
(:func:`run_bench`), and the whole of ``posectl bench`` (:func:`bench_to_folder`).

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

import contextlib
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..backends import make_backend
from ..config import Config
from ..distributed import SCHEDULER_TIMEOUT_S, WORKER_WAIT_S
from ..evaluate.batch import compiled_results, compiled_runs_ready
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

if TYPE_CHECKING:
    from ..record.outdir import OutputFolder, ResultFiles
    from .aggregate import SettingAggregate
    from .grading import Grade

__all__ = [
    "BenchFolder",
    "BenchResult",
    "ProgressCallback",
    "bench_to_folder",
    "check_settings",
    "run_bench",
    "setting_warnings",
]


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
    worker_wait_s: float = WORKER_WAIT_S,
    paths: bool = True,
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
    worker_wait_s : float
        With ``client``: seconds to wait for a worker when the cluster has none, then
        :class:`~posectl.distributed.ClusterLost` (a KeyboardInterrupt).
    paths : bool
        Keep each run's ground-truth path (:attr:`CaseResult.path`, for the figures).
        Without paths (and without ``trace_dir``), the cases of a setting on the
        kinematic backend run here, all at once, in the compiled executor where numba
        is installed (:mod:`posectl.evaluate.batch`: the same metrics to rounding, the
        path of shape (0, 2)); with them, each case is a run of its own.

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
    compiled = (
        ()
        if paths or trace_dir is not None
        else tuple(
            setting.label
            for s, setting in enumerate(settings)
            if cases
            and setting.label not in external
            and compiled_runs_ready(tasks[s * len(cases)].config)
        )
    )
    pooled = [task for task in tasks if task.setting not in (*external, *compiled)]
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

    for s, setting in enumerate(settings):
        if setting.label in compiled:
            ran = compiled_results(setting.label, cases, setting.config)
            for c, result in enumerate(ran):
                finished(result, tasks[s * len(cases) + c])
    if pooled and client is not None:
        from ..distributed import run_on_cluster

        run_on_cluster(client, run_case, pooled, lambda t, r: finished(r, t), window=2 * workers,
                       worker_wait_s=worker_wait_s)  # fmt: skip
    elif pooled:
        run_pooled(pooled, workers, finished)
    pooled_indices = {task.index for task in pooled}
    for task in tasks:
        if task.index not in pooled_indices and task.setting not in compiled:
            finished(run_case(task), task)
    complete = tuple(result for result in results if result is not None)
    wall_time = time.perf_counter() - wall_start
    return BenchResult(suite, tuple(settings), complete, workers, wall_time, external)


def check_settings(settings: Sequence[BenchSetting]) -> None:
    """Refuse (ConfigError) a setting whose runs would take too many steps, as
    ``posectl run`` refuses one run (:func:`posectl.guards.check_step_budget`)."""
    from ..backends import control_period
    from ..guards import check_step_budget

    for setting in settings:
        check_step_budget(
            setting.config, control_period(setting.config), f"setting {setting.label!r}: "
        )


def setting_warnings(settings: Sequence[BenchSetting]) -> list[str]:
    """What a bench of ``settings`` should be warned of (after :func:`check_settings`):
    settings that are the same configuration, and each setting's gain check
    (:func:`posectl.jobs.config_warnings`)."""
    from ..backends import control_period
    from ..jobs import config_warnings
    from .settings import identical_settings

    check_settings(settings)
    warnings = [
        f"settings {first!r} and {second!r} are the same configuration"
        for first, second in identical_settings(settings)
    ]
    for setting in settings:
        for message in config_warnings(setting.config, control_period(setting.config)):
            warnings.append(f"setting {setting.label!r}: {message}")
    return warnings


@dataclass(frozen=True)
class BenchFolder:
    """What :func:`bench_to_folder` did.

    Attributes
    ----------
    bench : BenchResult
        The runs.
    aggregates : list of SettingAggregate
        Per setting, in the settings' order.
    folder : Path
        The results folder.
    files : ResultFiles
        What was written there, and what could not be (:meth:`check` raises for it).
    card : list of Grade
        The report card's lines, best first, when controllers were graded; [] otherwise.
    broken : str
        The line that says how many runs ended with ``controller-error`` and where their
        tracebacks are (:func:`posectl.crash.broken_runs`); "" when none did.
    """

    bench: BenchResult
    aggregates: list[SettingAggregate]
    folder: Path
    files: ResultFiles
    card: list[Grade] = field(default_factory=list)
    broken: str = ""

    @property
    def exit_status(self) -> int:
        """``posectl bench``'s exit status: 0 every run reached its goal, 1 some did not,
        2 a file could not be written."""
        if self.files.missing:
            return 2
        return 0 if all(a.reached == a.cases for a in self.aggregates) else 1

    def check(self) -> None:
        """Raise the one-line :class:`~posectl.record.outdir.WriteError` when a file
        could not be written (the others are)."""
        self.files.check()

    def _repr_html_(self) -> str:
        return self.bench._repr_html_()


def bench_to_folder(
    suite: Suite,
    settings: Sequence[BenchSetting],
    out: OutputFolder | Path | str | None = None,
    *,
    overwrite: bool = False,
    jobs: int | None = None,
    scheduler: str | None = None,
    scheduler_timeout_s: float = SCHEDULER_TIMEOUT_S,
    worker_wait_s: float = WORKER_WAIT_S,
    traces: bool = False,
    plots: bool = True,
    graded: Sequence[str] = (),
    on_result: ProgressCallback | None = None,
) -> BenchFolder:
    """Do what ``posectl bench`` does: check the settings, claim the results folder, run
    every case under every setting (SIGTERM ends it as Ctrl-C does), write the files
    (docs/bench.md), each whole or not at all.

    Parameters
    ----------
    suite, settings
        The cases and the settings to compare (labels unique).
    out : OutputFolder, Path, str or None
        The results folder: one the caller holds (:meth:`OutputFolder.claim`), or a
        path claimed here before any run (default: a new timestamped folder under
        ``runs/bench/``).
    overwrite : bool
        With a path: replace an earlier posectl result there.
    jobs : int or None
        Worker processes (:func:`run_bench`).
    scheduler : str or None
        Send the runs to the Dask scheduler at this address (``tcp://host:8786``).
    scheduler_timeout_s, worker_wait_s : float
        With ``scheduler``: seconds to reach it and hear its handshake, and to wait for
        a worker when it has none (then the bench ends as on Ctrl-C,
        :class:`~posectl.distributed.ClusterLost`); :mod:`posectl.distributed`.
    traces : bool
        Also keep every run's ``summary.json`` and ``trace.csv`` under ``runs/``.
    plots : bool
        Draw the figures. Without them no path is kept, and the kinematic backend runs
        each setting's cases in the compiled executor (:func:`run_bench`'s ``paths``).
    graded : sequence of str
        The labels of the settings graded (``--law``; the others are references): write
        the report card (:func:`posectl.bench.grading.write_report_card`) too.
    on_result : callable or None
        Progress callback, see :data:`ProgressCallback`.

    Raises
    ------
    ConfigError, BackendError
        A bad setting or folder, a simulator that is not there (before any run).
    KeyboardInterrupt
        Ctrl-C or SIGTERM: the traces that finished are kept and listed.

    A file that cannot be written is recorded in ``BenchFolder.files`` (the others are
    written); :meth:`BenchFolder.check` raises for it.
    """
    from ..crash import broken_runs, reported_in
    from ..errors import sigterm_as_interrupt
    from ..record.outdir import OutputFolder
    from .aggregate import aggregate_bench
    from .grading import write_report_card
    from .report import write_bench

    check_settings(settings)
    if not isinstance(out, OutputFolder):
        # claimed (checked, locked) before any run: nothing runs for nothing
        with (
            OutputFolder.claim(out, kind="bench", overwrite=overwrite) as folder,
            reported_in(folder),
        ):
            return bench_to_folder(suite, settings, folder, jobs=jobs, scheduler=scheduler,
                                   scheduler_timeout_s=scheduler_timeout_s,
                                   worker_wait_s=worker_wait_s, traces=traces, plots=plots,
                                   graded=graded, on_result=on_result)  # fmt: skip
    folder = out
    if traces:
        folder.prepare()  # the workers write the traces: the earlier result goes first
    from ..distributed import connect, quiet_logs

    logs = quiet_logs() if scheduler is not None else contextlib.nullcontext()

    def finished(result: CaseResult, done: int, total: int) -> None:
        # listed as they come: an interrupted bench leaves its traces listed
        folder.record(result.files)
        for path, cause in result.missing:
            folder.fail(path, cause)
        if on_result is not None:
            on_result(result, done, total)

    with logs:  # Dask's own log lines: posectl says what they mean in one line
        # before any run: a cluster that does not answer is one line
        client = None if scheduler is None else connect(scheduler, scheduler_timeout_s)
        try:  # SIGTERM ends the bench as Ctrl-C does (its workers ended, exit 130)
            with sigterm_as_interrupt():
                bench = run_bench(suite, settings, jobs=jobs,
                                  trace_dir=folder.folder / "runs" if traces else None,
                                  on_result=finished, client=client,
                                  worker_wait_s=worker_wait_s, paths=plots)  # fmt: skip
        finally:
            if client is not None:
                client.close()
    aggregates = aggregate_bench(bench)
    figures: list[Path] = []
    if plots:
        from .plots import write_figures  # a figure that fails is recorded as missing

        figures = write_figures(folder, bench)
    card: list[Grade] = []
    if graded:
        card = write_report_card(folder, bench, aggregates, graded, figures=figures)
    else:
        write_bench(folder, bench, aggregates, figures=figures)
    errors = [(f"{r.setting} / {r.case.name}", r.error) for r in bench.results if r.error]
    # the other runs went on; the tracebacks go to a report in the folder, not the terminal
    broken = broken_runs(errors, len(errors), folder) if errors else ""
    return BenchFolder(bench, aggregates, folder.folder, folder, card, broken)
