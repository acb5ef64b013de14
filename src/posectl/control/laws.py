"""The controllers by name: what ``--law NAME`` selects, its gains and its gain check.

Each :class:`Law` builds a :class:`~posectl.control.contract.Controller` from the run's
:class:`~posectl.control.common.ControlSetup` and its gains (a frozen, validated
dataclass whose fields carry their unit and help, read by the configuration as the
``[control.NAME]`` section), and says why given gains fall outside the law's safe range.
``posectl run``, ``bench`` and ``sweep`` all look laws up here.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, fields
from typing import Any

from .common import ControlSetup
from .contract import Controller
from .fastest import FastestController, FastestGains, fastest_warnings
from .graceful import GracefulController, GracefulGains, graceful_warnings
from .polar import PolarController, PolarGains, polar_warnings
from .rtr import RtrController, RtrGains, rtr_warnings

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
    """

    name: str
    summary: str
    gains: type
    build: Callable[[ControlSetup, Any], Controller]
    warnings: Callable[[Any, ControlSetup], list[str]]


LAWS: dict[str, Law] = {
    law.name: law
    for law in (
        Law(
            "polar",
            "Astolfi / Siegwart polar law, direction chosen once, final turn on the spot",
            PolarGains,
            PolarController,
            polar_warnings,
        ),
        Law(
            "graceful",
            "Park & Kuipers' smooth law as Nav2's graceful controller runs it",
            GracefulGains,
            GracefulController,
            graceful_warnings,
        ),
        Law(
            "rtr",
            "rotate-translate-rotate closed on the pose, trapezoidal wheel profiles",
            RtrGains,
            RtrController,
            rtr_warnings,
        ),
        Law(
            "fastest",
            "rotate-translate-rotate at the plant's wheel limits, blended: near time-optimal",
            FastestGains,
            FastestController,
            fastest_warnings,
        ),
    )
}
"""The controllers beyond the lecture law, by name."""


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
