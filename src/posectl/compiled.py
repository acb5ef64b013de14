"""The compiled executor: N robots' runs on the kinematic plant, compiled by numba.

The second executor of the one composition that :func:`posectl.loop.drive_batch` runs
on arrays (any backend): each control step is the controller's kernel (its
:class:`~posectl.control.contract.KernelForm`), the end decision
(:func:`~posectl.control.checks.run_end`, after
:func:`~posectl.control.checks.progress_start`), the metric row
(:func:`~posectl.record.metric_row.metrics_row`) and the plant's step
(:func:`~posectl.backends.kinematic.plant_step`). The executor only schedules the
robots, one after the other, each from its start to its end with its own parameters,
and calls those kernels; nothing per step is stored, so memory is a few hundred bytes
per run. The results equal ``drive_batch`` on a
:class:`~posectl.backends.kinematic.KinematicBackend` (to rounding: tests check 1e-9).

The executor of a form is a numba-compiled closure over the form's kernel and its
constants (the parameters the same for every robot: the compiler folds them into the
kernel and drops the branches they rule out). numba caches it on disk beside this
module (its cache is keyed by the closure's values), so a process compiles a form
once (seconds) and later processes load it. numba is the ``fast`` extra; without it
:func:`numba_ready` is False and callers take ``drive_batch``.
"""

from __future__ import annotations

import functools
import importlib.util
from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from .backends.kinematic import KinematicBackend
from .config import Config
from .control.checks import DIVERGE_MARGIN_M, END_CODES, ProgressChecker
from .control.plugins import resolve_law
from .geometry import distance_m, end_errors
from .record.metric_row import (
    METRIC_NAMES,
    metrics_result,
    metrics_row,
    metrics_start,
    mode_codes,
)

if TYPE_CHECKING:
    from .control.contract import KernelForm

__all__ = [
    "OUTPUTS",
    "REASONS",
    "SETTINGS",
    "end_details",
    "executor_ready",
    "loop_settings",
    "numba_ready",
    "run_robots",
    "trace_metrics",
]

OUTPUTS = ("steps", "reason", "end_time_s", "x", "y", "yaw", *METRIC_NAMES,
           "grew", "best_m", "since_s")  # fmt: skip
"""The columns of the executor's output, per robot: its steps, end (``reason`` by its
code, time s, pose m, m, rad), metrics, and the progress check's state at the end
(whether a divergence grew past the limit, else stalled; the closest distance m; the
law's seconds since it improved)."""

REASONS = END_CODES
"""End reasons by the executor's code (0: still running, never returned)."""

SETTINGS = ("dt_s", "time_limit_s", "diverge_factor", "stall_time_s", "diverge_margin_m",
            "wheel_radius_m", "half_track_m", "wheel_accel_limit_rad_s2")  # fmt: skip
"""The per-robot settings of the executor itself, in order (the progress check's, the
plant's)."""


@functools.cache
def numba_ready() -> bool:
    """True when numba is installed (the ``fast`` extra): the compiled executor runs."""
    return importlib.util.find_spec("numba") is not None


_EXECUTORS: dict[tuple[Any, ...], Callable[..., None]] = {}


def _split(form: KernelForm, constants: Mapping[str, float]) -> tuple[int, tuple[float, ...]]:
    """How many of the form's parameters each robot's row gives, and the constants
    after them: the longest tail of ``form.params`` named in ``constants`` (the
    constants before it are read from the rows)."""
    free = len(form.params)
    while free > 0 and form.params[free - 1] in constants:
        free -= 1
    return free, tuple(float(constants[name]) for name in form.params[free:])


def run_robots(
    form: KernelForm,
    starts: NDArray[np.float64],
    goals: NDArray[np.float64],
    params: NDArray[np.float64],
    settings: NDArray[np.float64],
    constants: Mapping[str, float] | None = None,
) -> NDArray[np.float64]:
    """Run N robots to their ends; (N, len(:data:`OUTPUTS`)) results.

    Parameters
    ----------
    form : KernelForm
        The controller.
    starts, goals : ndarray, shape (N, 3)
        Poses, m, m, rad.
    params : ndarray, shape (N, len(form.params))
        Each robot's parameters, in ``form.params`` order.
    settings : ndarray, shape (N, len(SETTINGS))
        Each robot's executor settings, in :data:`SETTINGS` order.
    constants : mapping of str to float, or None
        Parameters the same for every robot (their ``params`` columns are then not
        read), compiled in where they end ``form.params``.
    """
    constants = dict(constants or {})
    n = len(starts)
    params = np.array(params, dtype=float).reshape(n, len(form.params))
    for k, name in enumerate(form.params):
        if name in constants:
            params[:, k] = constants[name]
    free, folded = _split(form, constants)
    key = (form.kernel, form.state, free, folded, form.modes, form.paused_modes, form.stopped)
    if key not in _EXECUTORS:
        from ._executor import executor

        _EXECUTORS[key] = executor(
            form.kernel, tuple(float(v) for v in form.state), free, folded,
            mode_codes(form.modes), tuple(m in form.paused_modes for m in form.modes),
            form.modes.index(form.stopped),
        )  # fmt: skip
    out = np.zeros((n, len(OUTPUTS)))
    _EXECUTORS[key](
        np.ascontiguousarray(starts, dtype=float),
        np.ascontiguousarray(goals, dtype=float),
        np.ascontiguousarray(params[:, :free]),
        np.ascontiguousarray(settings, dtype=float),
        out,
    )
    return out


def _fold(
    t: Any, x: Any, y: Any, yaw: Any, phi_r_n: Any, phi_l_n: Any, modes: Any,
    wheel_radius: float, half_track: float,
) -> tuple[Any, ...]:  # fmt: skip
    """:func:`metrics_result` after every row, in order."""
    state = metrics_start(0.0)
    for k in range(len(t)):
        state = metrics_row(state, t[k], x[k], y[k], yaw[k], phi_r_n[k], phi_l_n[k],
                            modes[k], wheel_radius, half_track)  # fmt: skip
    return metrics_result(state)


_compiled_fold: list[Any] = []


def trace_metrics(
    t: NDArray[np.float64], x: NDArray[np.float64], y: NDArray[np.float64],
    yaw: NDArray[np.float64], phi_r_n: NDArray[np.float64], phi_l_n: NDArray[np.float64],
    modes: NDArray[np.float64], wheel_radius: float, half_track: float,
) -> dict[str, float]:  # fmt: skip
    """The metrics of a recorded trace's rows (``t`` s, the ground-truth pose m, m, rad,
    the normalized wheel speeds sent rad/s, the rows' mode codes), ``{name: value}``
    by :data:`METRIC_NAMES`: :func:`metrics_row` folded over the rows, compiled by numba
    where it is installed (the ``fast`` extra), else in Python."""
    fold: Callable[..., tuple[Any, ...]] = _fold
    if numba_ready():
        if not _compiled_fold:
            from ._executor import folded

            _compiled_fold.append(folded(_fold))
        fold = _compiled_fold[0]
    columns = [
        np.ascontiguousarray(c, dtype=float) for c in (t, x, y, yaw, phi_r_n, phi_l_n, modes)
    ]
    values = fold(*columns, float(wheel_radius), float(half_track))
    return {name: float(v) for name, v in zip(METRIC_NAMES, values, strict=True)}


def executor_ready(config: Config) -> bool:
    """True when the compiled executor can run ``config``: numba installed (the ``fast``
    extra), a law with a kernel (every built-in law has its kernel's form,
    :attr:`posectl.control.laws.Law.form`; a controller of one's own has none) on the
    kinematic backend without localization noise (the executor simulates the
    kinematic plant, its wheel acceleration limit included; other runs go through
    ``drive_batch`` or one by one through ``posectl run``)."""
    k = config.kinematic
    return (
        numba_ready()
        and config.run.backend == KinematicBackend.name
        and k.noise_xy == 0.0
        and k.noise_yaw == 0.0
        and resolve_law(config.control.law, "[control] law").form is not None
    )


def loop_settings(configs: Sequence[Config]) -> NDArray[np.float64]:
    """Each run's settings of the executor itself, shape (N, len(:data:`SETTINGS`)), in
    :data:`SETTINGS` order, from the runs' configurations."""

    def values(section: str, key: str) -> NDArray[np.float64]:
        return np.array([getattr(getattr(c, section), key) for c in configs], dtype=float)

    return np.column_stack([
        values("kinematic", "dt"), values("run", "time_limit"),
        values("run", "diverge_factor"), values("run", "stall_time"),
        np.full(len(configs), DIVERGE_MARGIN_M),
        values("robot", "wheel_radius"), values("robot", "half_track"),
        values("kinematic", "wheel_accel_limit"),
    ])  # fmt: skip


def end_details(
    table: NDArray[np.float64],
    starts: NDArray[np.float64],
    goals: NDArray[np.float64],
    configs: Sequence[Config],
) -> list[str]:
    """Each run's end sentence, as :func:`posectl.loop.drive_batch` says it, from the
    executor's results ``table`` (:func:`run_robots`) of runs from ``starts`` to
    ``goals`` (N, 3) under ``configs`` (one per run): empty for a run that reached, the
    time limit, or why the progress check ended it (its state at the end is in
    ``table``)."""
    out = {name: table[:, k] for k, name in enumerate(OUTPUTS)}
    codes = out["reason"].astype(np.int64)
    timeout, diverged = REASONS.index("timeout"), REASONS.index("diverged")
    details = [""] * len(table)
    for i in map(int, np.flatnonzero((codes == timeout) | (codes == diverged))):
        run = configs[i].run
        if codes[i] == timeout:
            details[i] = f"time limit {run.time_limit:g} s reached"
            continue
        checker = ProgressChecker(run.diverge_factor, run.stall_time)
        state = checker.reset(
            end_errors(starts[i : i + 1], goals[i : i + 1])[0]
        )  # as drive_batch's
        state.best, state.since = out["best_m"][i : i + 1], out["since_s"][i : i + 1]
        distance = float(distance_m(goals[i, 0] - out["x"][i], goals[i, 1] - out["y"][i]))
        details[i] = checker.why(state, bool(out["grew"][i]), distance, 0)
    return details
