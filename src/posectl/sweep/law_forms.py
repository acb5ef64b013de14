"""Every controller as the vectorized engine runs it: its step kernel's form, and its
per-robot parameter columns built from each run's configuration.

The kernels are the controllers' own: :func:`~posectl.sweep.lecture_form.lecture_step`
chains the lecture's parts; :func:`~posectl.control.polar.polar_step`,
:func:`~posectl.control.graceful.graceful_step` and :func:`~posectl.control.rtr.rtr_step`
are the very functions the polar, graceful, rtr and fastest controllers call in
``posectl run`` (fastest is rtr_step with other parameters), and their parameters come
from the same functions (``polar_params``, ... ``fastest_params``) applied to the same
:func:`~posectl.jobs.control_setup` a single run builds. A law's state (direction,
phase, latches, the wheel speeds sent last) is the form's state tuple.

tests/test_sweep_laws.py checks every metric of every run against single runs.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..config import Config
from ..control.fastest import fastest_params
from ..control.graceful import (
    GRACEFUL_PARAMS,
    GRACEFUL_START,
    GracefulController,
    graceful_params,
    graceful_step,
)
from ..control.laws import LAWS
from ..control.polar import POLAR_PARAMS, POLAR_START, PolarController, polar_params, polar_step
from ..control.rtr import RTR_PARAMS, RTR_START, RtrController, rtr_params, rtr_step
from .form import KernelForm
from .groups import Batch
from .lecture_form import LECTURE_FORM

__all__ = ["LAW_ARRAYS", "LAW_FORMS", "LawForm", "law_name", "lecture_columns"]

Columns = tuple[NDArray[np.float64], dict[str, float]]


@dataclass(frozen=True)
class LawForm:
    """One law in the engine.

    Attributes
    ----------
    form : KernelForm
        How the loop calls the law's step kernel.
    columns : callable
        ``columns(batch)`` -> (params of shape (N, len(form.params)) in ``form.params``
        order, constants): each run's parameters, and those the same for every run
        that the loop compiles in (``{name: value}``, may be empty).
    """

    form: KernelForm
    columns: Callable[[Batch], Columns]


def law_name(config: Config) -> str:
    """The ``[control] law`` of ``config``."""
    return str(getattr(config.control, "law", "lecture"))


def lecture_columns(batch: Batch) -> Columns:
    """The lecture law's parameters (:data:`~posectl.sweep.lecture_form.LECTURE_PARAMS`);
    formulation, projection and tolerance, the same in a batch, compiled in."""
    c = batch.config.control
    n = len(batch.cases)
    flags = {
        "pinv": float(c.formulation == "pinv"),
        "heading": float(c.projection == "heading"),
        "latched": float(c.tolerance == "latched"),
    }
    params = np.column_stack([
        batch.values("control", "k1"), batch.values("control", "k2"),
        batch.values("control", "k3"), batch.values("control", "e_tol"),
        batch.values("control", "hysteresis"),
        np.radians(batch.values("control", "yaw_tol")),
        batch.values("control", "phi_norm"),
        batch.values("robot", "wheel_radius"), batch.values("robot", "half_track"),
        np.full(n, flags["pinv"]), np.full(n, flags["heading"]), np.full(n, flags["latched"]),
    ])  # fmt: skip
    return params, flags


def _law_columns(params_of: Callable[[Any, Any], tuple[float, ...]]) -> Callable[[Batch], Columns]:
    """The columns of a law whose controller takes its kernel's parameters from
    ``params_of(setup, gains)``: each run's :func:`~posectl.jobs.control_setup` (as
    ``posectl run`` builds it for the kinematic backend) and ``[control.NAME]`` gains."""

    def columns(batch: Batch) -> Columns:
        from ..jobs import control_setup

        known: dict[int, tuple[float, ...]] = {}  # the runs of a point share one Config
        rows = []
        for config in batch.configs:
            if id(config) not in known:
                setup = control_setup(config, config.robot.description())
                known[id(config)] = params_of(setup, config.gains())
            rows.append(known[id(config)])
        return np.array(rows, dtype=float), {}

    return columns


POLAR_FORM = KernelForm(
    polar_step, state=POLAR_START, params=POLAR_PARAMS, extra=5,
    modes=PolarController.modes, resting=PolarController.turning_modes,
)  # fmt: skip
GRACEFUL_FORM = KernelForm(
    graceful_step, state=GRACEFUL_START, params=GRACEFUL_PARAMS, extra=4,
    modes=GracefulController.modes, resting=GracefulController.turning_modes,
)  # fmt: skip
RTR_FORM = KernelForm(
    rtr_step, state=RTR_START, params=RTR_PARAMS, extra=4,
    modes=RtrController.modes, resting=RtrController.turning_modes,
)  # fmt: skip
"""rtr's and fastest's form (one kernel; fastest differs in its parameters only)."""

LAW_FORMS: dict[str, LawForm] = {
    "lecture": LawForm(LECTURE_FORM, lecture_columns),
    "polar": LawForm(POLAR_FORM, _law_columns(polar_params)),
    "graceful": LawForm(GRACEFUL_FORM, _law_columns(graceful_params)),
    "rtr": LawForm(RTR_FORM, _law_columns(rtr_params)),
    "fastest": LawForm(RTR_FORM, _law_columns(fastest_params)),
}
"""The laws the engine runs, by ``--law`` name."""

LAW_ARRAYS = tuple(
    (f"control.{name}", f.name) for name, law in LAWS.items() for f in fields(law.gains)
)
"""Every law's gains ((section, key)): per-robot values in a batch (their runs need not
be grouped apart; the columns read each run's own)."""
