"""The controllers by name: what ``--law NAME`` selects, its gains, its gain check and
its kernel's form.

Each :class:`Law` builds a :class:`~posectl.control.contract.Controller` from the run's
:class:`~posectl.control.common.ControlSetup` and its gains (a frozen dataclass, read
by the configuration from the law's section: ``[control]`` itself for the lecture law,
``[control.NAME]`` for the others, whose fields carry their unit and help), says why
given gains fall outside the law's safe range, and gives its step kernel's
:class:`~posectl.control.contract.KernelForm` with that kernel's parameters from the
same setup and gains (floats, or arrays of shape (N,) for N robots: the controller's
and the compiled executor's one source). ``posectl run``, ``bench`` and ``sweep`` all
look laws up through :func:`posectl.control.plugins.resolve_law`, which takes these
names and the specs of controllers of one's own.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, fields
from typing import Any

from .common import ControlSetup
from .contract import Controller, KernelForm
from .fastest import FastestController, FastestGains, fastest_params, fastest_warnings
from .graceful import (
    GRACEFUL_FORM,
    GracefulController,
    GracefulGains,
    graceful_params,
    graceful_warnings,
)
from .lecture import (
    LECTURE_FORM,
    LectureController,
    LectureGains,
    lecture_params,
    lecture_warnings,
)
from .polar import POLAR_FORM, PolarController, PolarGains, polar_params, polar_warnings
from .rtr import RTR_FORM, RtrController, RtrGains, rtr_params, rtr_warnings

__all__ = ["LAWS", "Law", "build_law", "gains_from"]


@dataclass(frozen=True)
class Law:
    """One controller as the command line and the configuration know it.

    Attributes
    ----------
    name : str
        ``--law`` name and ``[control.NAME]`` section.
    summary : str
        One line for the help.
    gains : type
        Its gains dataclass (defaults are the documented ones).
    build : callable
        ``build(setup, gains)`` -> a Controller for N robots.
    warnings : callable
        ``warnings(gains, setup)`` -> sentences, one per reason the gains are unsafe.
    form : KernelForm or None
        How an executor calls its step kernel; None for a controller of one's own
        (:mod:`posectl.control.plugins`), which has none: its runs go through
        ``drive_batch``.
    params : callable or None
        ``params(setup, gains)`` -> the kernel's parameters in ``form.params`` order.
    section : str
        The configuration section of its gains: ``control.NAME`` (the default), or
        ``control`` for the law whose gains are the ``[control]`` settings themselves.
    goal_region : str
        The position tolerance that ends its runs: ``circle`` (the distance within
        e_tol) or ``square`` (|e_x| and |e_y| within e_tol, the handout's).
    variant : str
        The run summary's field that tells the law's variants apart in reports
        (``formulation``), or "" for none.
    spec : str
        What ``[control] law`` holds for it: the name (the default), or a plug-in's
        canonical spec (:func:`posectl.control.plugins.resolve_law`).
    """

    name: str
    summary: str
    gains: type
    build: Callable[[ControlSetup, Any], Controller]
    warnings: Callable[[Any, ControlSetup], list[str]]
    form: KernelForm | None
    params: Callable[[ControlSetup, Any], tuple[Any, ...]] | None
    section: str = ""
    goal_region: str = "circle"
    variant: str = ""
    spec: str = ""

    def __post_init__(self) -> None:
        if not self.section:
            object.__setattr__(self, "section", f"control.{self.name}")
        if not self.spec:
            object.__setattr__(self, "spec", self.name)


LAWS: dict[str, Law] = {
    law.name: law
    for law in (
        Law(
            "lecture",
            "the handout's pose control system (pose error, tolerance, law, generator, "
            "normalization)",
            LectureGains,
            LectureController,
            lecture_warnings,
            LECTURE_FORM,
            lecture_params,
            section="control",
            goal_region="square",
            variant="formulation",
        ),
        Law(
            "polar",
            "Astolfi / Siegwart polar law, direction chosen once, final turn on the spot",
            PolarGains,
            PolarController,
            polar_warnings,
            POLAR_FORM,
            polar_params,
        ),
        Law(
            "graceful",
            "Park & Kuipers' smooth law as Nav2's graceful controller runs it",
            GracefulGains,
            GracefulController,
            graceful_warnings,
            GRACEFUL_FORM,
            graceful_params,
        ),
        Law(
            "rtr",
            "rotate-translate-rotate closed on the pose, trapezoidal wheel profiles",
            RtrGains,
            RtrController,
            rtr_warnings,
            RTR_FORM,
            rtr_params,
        ),
        Law(
            "fastest",
            "rotate-translate-rotate at the plant's wheel limits, blended: near time-optimal",
            FastestGains,
            FastestController,
            fastest_warnings,
            RTR_FORM,
            fastest_params,
        ),
    )
}
"""Every controller by name; the first (the lecture's law) is the default."""


def gains_from(name: str, values: Mapping[str, Any] | None = None) -> Any:
    """The gains of law ``name`` with ``values`` ({gain: value}) over its defaults.

    Raises
    ------
    ValueError
        One line: an unknown gain, or a value outside its schema.
    """
    law = LAWS[name]
    values = dict(values or {})
    known = [f.name for f in fields(law.gains)]
    for key in values:
        if key not in known:
            raise ValueError(
                f"unknown gain {key!r} of law {name}; expected one of {', '.join(known)}"
            )
    return law.gains(**values)


def build_law(
    name: str, setup: ControlSetup, values: Mapping[str, Any] | None = None
) -> Controller:
    """The controller of law ``name`` on ``setup`` with gains ``values`` over the defaults."""
    return LAWS[name].build(setup, gains_from(name, values))
