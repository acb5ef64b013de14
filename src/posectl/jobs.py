"""Whole jobs from a :class:`~posectl.config.Config`: the library's main entry points.

* :func:`run`: one run on the configured backend (a :class:`~posectl.loop.RunResult`);
* :func:`run_to_folder`: what ``posectl run`` does (backend, SIGTERM, summary, files,
  figure, exit status) into a results folder;
* :func:`run_batch`: N robots at once, per-robot arrays (a
  :class:`~posectl.loop.BatchResult`)::

    import numpy as np
    from posectl import load_config, run_batch
    starts = np.zeros((1000, 3))
    goals = np.column_stack([np.linspace(-2, 2, 1000), np.ones(1000), np.zeros(1000)])
    batch = run_batch(load_config(overrides={"run": {"backend": "kinematic"}}), starts, goals)
    print(batch.reached.mean(), batch.time_s.max())
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .backends import Backend, control_period, make_backend
from .backends.base import as_poses
from .backends.kinematic import KinematicBackend
from .config import Config
from .control.checks import ProgressChecker
from .control.common import ControlSetup
from .control.contract import Controller, ControllerBase, KernelForm
from .control.guard import ControllerError, construction_error
from .control.laws import LAWS, Law
from .control.plugins import resolve_law
from .crash import is_internal, write_controller_report
from .errors import (
    EXIT_INTERNAL,
    EXIT_INTERRUPTED,
    EXIT_NOT_REACHED,
    EXIT_OK,
    EXIT_USAGE,
    ConfigError,
    PosectlError,
    sigterm_as_interrupt,
)
from .guards import resolution_warnings
from .loop import BatchResult, RunResult, StepCallback, drive, drive_batch
from .record.files import PLOT, TRACE, note_missing, write_run
from .record.outdir import OutputFolder
from .record.summary import RunSummary, summarize
from .robot import DiffDriveRobot
from .version import __version__

__all__ = [
    "FolderRun",
    "config_warnings",
    "control_parts",
    "control_setup",
    "kernel_params",
    "make_controller",
    "make_progress",
    "run",
    "run_batch",
    "run_to_folder",
    "summary_of",
]


def control_setup(
    config: Config, robot: DiffDriveRobot, plant: Backend | None = None, dt: float | None = None
) -> ControlSetup:
    """What a law takes from the run beside its gains: ``robot``, the control period
    (``plant.dt``, else ``dt``, else the configured backend's), the goal check of
    ``[control]`` (e_tol, yaw_tol), the wheel limit min(phi_norm, max_wheel_speed), and
    the plant's wheel acceleration and response lag (``plant``'s; without one, the
    kinematic backend's configured limit or none)."""
    c = config.control
    period = plant.dt if plant is not None else dt or control_period(config) or 0.05
    if plant is not None:
        accel, lag = plant.wheel_accel_limit_rad_s2, plant.response_lag_s
    else:
        kinematic = config.run.backend == KinematicBackend.name
        limit = config.kinematic.wheel_accel_limit if kinematic else 0.0
        accel, lag = (limit if limit > 0.0 else math.inf), 0.0
    return ControlSetup(
        robot,
        dt_s=period,
        e_tol_m=c.e_tol,
        yaw_tol_rad=math.radians(c.yaw_tol),
        wheel_speed_max_rad_s=min(c.phi_norm, robot.max_wheel_speed),
        wheel_accel_max_rad_s2=accel,
        response_lag_s=lag,
    )


def _per_robot(values: Sequence[Any]) -> Any:
    """The one value where all of ``values`` (one per robot) agree, else, for numbers, an
    array of shape (N,); for dataclasses, field by field."""
    first = values[0]
    if all(value == first for value in values[1:]):
        return first
    if hasattr(first, "__dataclass_fields__"):
        return replace(
            first,
            **{f.name: _per_robot([getattr(v, f.name) for v in values]) for f in fields(first)},
        )
    if isinstance(first, bool | str) or not isinstance(first, int | float):
        raise ConfigError(
            f"robots driven together must share {first!r}: got {sorted(set(map(str, values)))}"
        )
    return np.array(values, dtype=float)


def control_parts(
    configs: Config | Sequence[Config], robot: DiffDriveRobot, plant: Backend | None = None
) -> tuple[Law, ControlSetup, Any]:
    """The law, setup and gains of N robots' configurations (one, or one per robot): the
    one way a controller for N robots is built (:func:`make_controller`). What differs
    from robot to robot (gains, tolerances, the wheel limit) becomes an array of shape
    (N,); the law, its parts' names, the robot and the plant must be the same."""
    each = [configs] if isinstance(configs, Config) else list(configs)
    law = resolve_law(_per_robot([config.control.law for config in each]), "[control] law")
    setup = _per_robot([control_setup(config, robot, plant) for config in each])
    gains = _per_robot([config.gains() for config in each])
    return law, setup, gains


def make_controller(
    configs: Config | Sequence[Config], robot: DiffDriveRobot, plant: Backend | None = None
) -> Controller:
    """The pose controller of ``config.control`` (its ``law``) for ``robot``, or for N
    robots with one configuration each (:func:`control_parts`); a law that plans at the
    plant's limits takes them from ``plant`` (:func:`control_setup`)."""
    law, setup, gains = control_parts(configs, robot, plant)
    return law.build(setup, gains)


def kernel_params(
    configs: Sequence[Config],
) -> tuple[KernelForm, NDArray[np.float64], dict[str, float]]:
    """The kernel's form of N runs' law and its parameters for the compiled executor:
    shape (N, len(form.params)), each run's from its own configuration (its robot, the
    kinematic backend's control period: :func:`control_setup`, as ``posectl run``
    builds it), and the parameters named in ``form.compiled`` that every run shares,
    to compile in (``{name: value}``). ValueError for a law without a kernel (a
    plug-in: :func:`posectl.compiled.executor_ready` is False for it)."""
    law = resolve_law(_per_robot([config.control.law for config in configs]), "[control] law")
    form, of = law.form, law.params
    if form is None or of is None:
        raise ValueError(f"law {law.spec!r} has no compiled kernel; run it through drive_batch")
    known: dict[int, tuple[float, ...]] = {}  # the runs of a sweep's point share one Config
    rows = []
    for config in configs:
        if id(config) not in known:
            setup = control_setup(config, config.robot.description())
            known[id(config)] = of(setup, config.gains())
        rows.append(known[id(config)])
    params = np.array(rows, dtype=float).reshape(len(rows), len(form.params))
    constants = {}
    for name in form.compiled:
        column = params[:, form.params.index(name)]
        if len(column) and np.all(column == column[0]):
            constants[name] = float(column[0])
    return form, params, constants


def _built(config: Config, plant: Backend) -> Controller:
    """:func:`make_controller` for ``plant``; a controller of one's own whose construction
    raises is a one-line ConfigError (exit 2) naming its file and line, its traceback in
    a report (:func:`posectl.crash.write_controller_report`), not on the terminal."""
    try:
        return make_controller(config, plant.robot, plant)
    except Exception as exc:
        if is_internal(exc) and config.control.law not in LAWS:  # posectl's own: a bug
            error = construction_error(exc, config.control.law)
            report = write_controller_report([("", error)])
            said = f"; traceback in {report}" if report is not None else ""
            raise ConfigError(f"{error}{said}") from None
        raise


def make_progress(config: Config, controller: Controller | None = None) -> ProgressChecker | None:
    """The divergence detection of ``config.run`` (None when disabled); its stall clock
    pauses while ``controller`` turns on the spot (its ``paused_modes``)."""
    if config.run.diverge_factor <= 0.0 and config.run.stall_time <= 0.0:
        return None
    paused = (controller or ControllerBase).paused_modes
    return ProgressChecker(config.run.diverge_factor, config.run.stall_time, paused_modes=paused)


def config_warnings(config: Config, dt: float | None, plant: Backend | None = None) -> list[str]:
    """Why settings in ``config`` are outside the safe range, one sentence each, for a
    backend whose control period is ``dt`` seconds (``Backend.dt``, once connected;
    None when not known yet: the configured backend's); each law has its own gain
    check (``Law.warnings``), which uses the plant's limits where ``plant`` is given."""
    robot = config.robot.description() if plant is None else plant.robot
    warnings = resolve_law(config.control.law, "[control] law").warnings(
        config.gains(), control_setup(config, robot, plant, dt)
    )
    warnings += resolution_warnings(config)
    c = config.control
    if c.phi_norm > config.robot.max_wheel_speed:
        warnings.append(
            f"phi_norm = {c.phi_norm:g} rad/s is above the wheels' limit "
            f"{config.robot.max_wheel_speed:g} rad/s: the motors saturate one by one, "
            "which bends the path"
        )
    return warnings


def run(
    config: Config,
    *,
    backend: Backend | None = None,
    on_step: StepCallback | None = None,
    trace_file: Path | None = None,
) -> RunResult:
    """Drive from ``config.run.start`` to ``config.run.goal`` on the configured backend.

    Where the robot really starts is the backend's policy (CoppeliaSim: where it
    stands, unless ``[coppeliasim] place_robot``). The goal is the scene's goal object
    when the backend has one, else ``config.run.goal``.

    Parameters
    ----------
    config : Config
        The effective configuration.
    backend : Backend or None
        A backend to use instead of building the configured one (it is then not
        closed here).
    on_step : callable or None
        Progress callback, see :func:`posectl.loop.drive_batch`.
    trace_file : Path or None
        Stream the trace to this CSV file while the run goes (flat memory; the
        result's trace is then thinned), see :func:`posectl.loop.drive_batch`.
    """
    owned = backend is None
    plant = make_backend(config) if backend is None else backend
    try:
        controller = _built(config, plant)
        scene_goal = plant.scene_goal()
        result = drive(
            plant,
            controller,
            config.goal if scene_goal is None else None,
            start=config.start,
            time_limit=config.run.time_limit,
            progress=make_progress(config, controller),
            realtime=config.run.realtime,
            on_step=on_step,
            trace_file=trace_file,
        )
        result.config = config.to_dict()  # what it ran with, for its display
        return result
    finally:
        if owned:
            plant.close()


def run_batch(
    config: Config,
    starts: ArrayLike,
    goals: ArrayLike,
    *,
    traces: bool = False,
    backend: Backend | None = None,
) -> BatchResult:
    """Drive N robots at once from ``starts`` to ``goals`` (arrays of shape (N, 3):
    metres, metres, radians) with the controller and backend of ``config``.

    Returns per-robot arrays: ``reason``, ``reached``, ``time_s``, ``steps``,
    ``final`` (N, 3), ``position_error_m``, ``heading_error_rad``; with ``traces``
    each robot's trace (``BatchResult.run(i).trace``). Robot i's run is the run
    :func:`run` makes from ``starts[i]`` to ``goals[i]`` (the same code, N = 1; on
    MuJoCo the robots are stepped together, :mod:`posectl.backends.mujoco.backend`, and
    agree with single runs to about 1e-14 m). CoppeliaSim drives one robot.

    Without traces on the kinematic backend (no localization noise) and with numba
    installed (the ``fast`` extra), the robots run in the compiled executor
    (:mod:`posectl.compiled`): the same kernels, the same results to rounding.
    """
    start_poses, goal_poses = as_poses(starts, "starts"), as_poses(goals, "goals")
    if len(start_poses) != len(goal_poses):
        raise ConfigError(
            f"starts and goals: {len(start_poses)} starts but {len(goal_poses)} goals"
        )
    if backend is None and not traces and config.run.backend == KinematicBackend.name:
        compiled = _run_batch_compiled(config, start_poses, goal_poses)
        if compiled is not None:
            return compiled
    owned = backend is None
    plant = make_backend(config) if backend is None else backend
    try:
        if plant.max_robots is not None and len(start_poses) > plant.max_robots:
            raise ConfigError(
                f"the {plant.name} backend simulates {plant.max_robots} robot(s): got "
                f"{len(start_poses)} starts; use the kinematic or mujoco backend for batches"
            )
        controller = _built(config, plant)
        return drive_batch(
            plant,
            controller,
            goal_poses,
            starts=start_poses,
            time_limit=config.run.time_limit,
            progress=make_progress(config, controller),
            realtime=config.run.realtime,
            record=traces,
        )
    finally:
        if owned:
            plant.close()


def summary_of(result: RunResult, config: Config, warnings: list[str] | None = None) -> RunSummary:
    """The summary of ``result`` run with ``config``."""
    return summarize(
        result,
        formulation=config.control.formulation,
        config=config.to_dict(),
        version=__version__,
        warnings=warnings,
    )


@dataclass
class FolderRun:
    """What :func:`run_to_folder` did.

    Attributes
    ----------
    result : RunResult
        The run.
    summary : RunSummary
        Its summary, as written.
    folder : Path
        The results folder.
    files : list of Path
        The files written.
    missing : dict of str to str
        The files that could not be written, with the cause.
    report : Path or None
        The report of the controller that broke the run (reason ``controller-error``:
        its traceback, :func:`posectl.crash.write_controller_report`), else None.
    """

    result: RunResult
    summary: RunSummary
    folder: Path
    files: list[Path]
    missing: dict[str, str]
    report: Path | None = None

    def _repr_html_(self) -> str:
        """How a notebook shows the run: its summary as written and its figure."""
        from .views.notebook import run_html

        return run_html(self.result.trace, self.summary)

    @property
    def exit_status(self) -> int:
        """``posectl run``'s exit status for this run (see :data:`EXIT_OK`); a file that
        could not be written makes it 2, an internal error that ended it 3."""
        if self.missing:
            return EXIT_USAGE
        if self.result.reason == "interrupted":
            return EXIT_INTERRUPTED
        if isinstance(self.result.exception, PosectlError):  # a simulator, a controller
            return self.result.exception.exit_code
        if is_internal(self.result.exception):
            return EXIT_INTERNAL
        return EXIT_OK if self.result.reached else EXIT_NOT_REACHED


def run_to_folder(
    config: Config,
    out: OutputFolder | Path | str | None = None,
    *,
    overwrite: bool = False,
    strict: bool = False,
    notes: list[str] | None = None,
    before: Callable[[Backend, list[str]], None] | None = None,
    on_step: StepCallback | None = None,
    plot: bool = True,
    record: Sequence[str] = (),
) -> FolderRun:
    """Do what ``posectl run`` does: claim the results folder, connect the backend, check
    the gains against its control period, run (SIGTERM ends it like Ctrl-C), write
    ``trace.csv``, ``summary.json`` and ``plot.png`` into the folder, each whole or not
    at all (docs/results.md).

    Parameters
    ----------
    config : Config
        The effective configuration.
    out : OutputFolder, Path, str or None
        The results folder: one the caller holds (:meth:`OutputFolder.claim`), or a
        path claimed here, before anything else (default: a new timestamped folder
        under ``runs/``).
    overwrite : bool
        With a path: replace an earlier posectl result there.
    strict : bool
        Refuse (ConfigError) gains outside the law's safe range.
    notes : list of str or None
        Further warnings to record in the summary.
    before : callable or None
        Called with the connected backend and the warnings before the run starts.
    on_step : callable or None
        The loop's progress callback.
    plot : bool
        Draw ``plot.png``.
    record : sequence of str
        Also export the run in these formats (:data:`posectl.export.FORMATS`) into
        the folder, after the run (an interrupted one too).

    A file that cannot be written is recorded in ``FolderRun.missing`` and the
    summary's ``missing_files``; :attr:`FolderRun.exit_status` is then 2.
    """
    if not isinstance(out, OutputFolder):
        with OutputFolder.claim(out, kind="run", overwrite=overwrite) as folder:
            return run_to_folder(config, folder, strict=strict, notes=notes, before=before,
                                 on_step=on_step, plot=plot, record=record)  # fmt: skip
    folder = out
    backend = make_backend(config)  # connects: a simulator that is not there fails here
    try:
        warnings = config_warnings(config, backend.dt, backend)
        if warnings and strict:
            raise ConfigError(f"refused (--strict): {warnings[0]}")
        warnings += list(notes or [])
        if before is not None:
            before(backend, warnings)
        folder.prepare()  # an earlier result being replaced goes now
        with sigterm_as_interrupt():
            # the trace streams into the folder as the run goes: flat memory, and only
            # the last chunk is left to write when the run ends (SIGTERM, Ctrl-C)
            result = run(config, backend=backend, on_step=on_step,
                         trace_file=folder.folder / TRACE)  # fmt: skip
    finally:
        backend.close()
    summary = summary_of(result, config, warnings)
    write_run(folder, summary, result.trace)
    if plot:
        from .views.plot import plot_run

        if not folder.attempt(PLOT, lambda temp: plot_run(result.trace, summary, temp)):
            note_missing(folder, summary)
    for fmt in record:
        from .export import DEFAULT_NAMES, export_into

        if not export_into(folder, folder.folder, folder.folder / DEFAULT_NAMES[fmt], fmt):
            note_missing(folder, summary)
    report = None
    if isinstance(result.exception, ControllerError):  # its traceback: a file, not the terminal
        report = write_controller_report([("", result.exception)], folder)
    return FolderRun(result, summary, folder.folder, list(folder.written), folder.missing_names(),
                     report)  # fmt: skip


def _run_batch_compiled(
    config: Config, starts: NDArray[np.float64], goals: NDArray[np.float64]
) -> BatchResult | None:
    """:func:`posectl.run_batch` without traces on the compiled executor: the
    :class:`~posectl.loop.BatchResult` that ``drive_batch`` gives on the kinematic
    backend (to rounding), or None where the executor cannot run ``config``
    (:func:`~posectl.compiled.executor_ready`)."""
    import time

    from .backends.kinematic import from_config
    from .compiled import OUTPUTS, REASONS, end_details, executor_ready, loop_settings, run_robots

    if not executor_ready(config) or config.run.realtime:
        return None
    began = time.perf_counter()
    n = len(starts)
    # every robot has the configuration's columns: worked out once, repeated
    form, params, constants = kernel_params([config])
    settings = np.repeat(loop_settings([config]), n, axis=0)
    table = run_robots(form, starts, goals, np.repeat(params, n, axis=0), settings, constants)
    out = {name: table[:, k] for k, name in enumerate(OUTPUTS)}
    reasons = np.array(REASONS, dtype=object)[out["reason"].astype(np.int64)]
    final = np.column_stack([out["x"], out["y"], out["yaw"]])
    detail = end_details(table, starts, goals, [config] * n)
    plant = from_config(config)
    return BatchResult(
        reason=reasons.astype(str), detail=detail, time_s=out["end_time_s"],
        steps=out["steps"].astype(np.int64), start=starts, goal=goals, final=final,
        traces=None, backend=plant.name, backend_info=plant.info(), robot=plant.robot,
        wall_time_s=time.perf_counter() - began,
    )  # fmt: skip
