"""How a run's goal was judged and which controller ran, in words: what the summary,
the figure and the animation say next to the errors, so that a reached run never
reads as a failure.

Each law says which goal check it has (:attr:`posectl.control.laws.Law.goal_region`).
The lecture law's is the handout's square and a heading tolerance: reached
when |e_x| <= e_tol and |e_y| <= e_tol and |e_gamma| <= yaw_tol (the other laws',
docs/controllers.md, is a circle: the distance within e_tol). A square admits more
than e_tol of Euclidean distance: up to sqrt(2) e_tol at its corner, and with the
latched tolerance (once inside, held to e_tol + hysteresis) up to
sqrt(2) (e_tol + hysteresis). A position error of 23 mm with e_tol 20 mm is inside.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ..config import ControlSettings
from ..control.plugins import known_law
from ..record.summary import RunSummary

__all__ = ["GoalCheck", "controller_label", "millimetres"]


def controller_label(summary: RunSummary) -> str:
    """How reports name the controller of a run: a law with variants by the summary's
    field that tells them apart (the lecture law by its formulation), any other by
    its law (:attr:`posectl.control.laws.Law.variant`)."""
    law = known_law(summary.law)
    if law is not None and law.variant:
        return f"{law.variant} {summary.to_dict().get(law.variant, '?')}"
    return f"law {summary.law}"


def millimetres(metres: float) -> str:
    """A length for people: ``23.1 mm`` below a metre, ``1.25 m`` from one up."""
    return f"{metres * 1000:.1f} mm" if abs(metres) < 1.0 else f"{metres:.2f} m"


@dataclass(frozen=True)
class GoalCheck:
    """The goal check a run was judged by (from its configuration).

    Attributes
    ----------
    e_tol_m : float
        Half-width of the tolerance square, metres.
    yaw_tol_deg : float
        Heading tolerance, degrees.
    tolerance : str
        ``square`` (the handout's, each step) or ``latched``.
    hysteresis_m : float
        Band past e_tol that a latched square holds once inside, metres.
    law : str
        The controller (``[control] law``): judged by its law's goal region, the
        square (the lecture's) or the circle of radius e_tol (a law not known here:
        the circle).
    """

    e_tol_m: float
    yaw_tol_deg: float
    tolerance: str
    hysteresis_m: float
    law: str = ControlSettings.law

    @property
    def circle(self) -> bool:
        """True where the run was judged by the distance (a law whose goal region is
        the circle)."""
        law = known_law(self.law)
        return law is None or law.goal_region == "circle"

    @classmethod
    def of(cls, summary: RunSummary | Mapping[str, Any]) -> GoalCheck:
        """The check of a run's summary, or of a ``summary.json`` content (the defaults
        where it has none)."""
        defaults = ControlSettings()
        config = summary.get("config") if isinstance(summary, Mapping) else summary.config
        control = config.get("control") if isinstance(config, Mapping) else None
        control = control if isinstance(control, Mapping) else {}

        def number(key: str) -> float:
            try:
                return float(control[key])
            except (KeyError, TypeError, ValueError):
                return float(getattr(defaults, key))

        tolerance = control.get("tolerance")
        return cls(
            e_tol_m=number("e_tol"),
            yaw_tol_deg=number("yaw_tol"),
            tolerance=tolerance if tolerance in ("square", "latched") else defaults.tolerance,
            hysteresis_m=number("hysteresis"),
            law=str(control.get("law", defaults.law)),
        )

    @property
    def held_m(self) -> float:
        """Half-width of the square a robot inside is held to, metres (the circle's
        radius for the other laws)."""
        if self.circle:
            return self.e_tol_m
        return self.e_tol_m + (self.hysteresis_m if self.tolerance == "latched" else 0.0)

    @property
    def position_bound_m(self) -> float:
        """The farthest a reached robot can be from the goal, metres: the square's corner
        (the circle's radius for the other laws)."""
        return self.held_m if self.circle else math.sqrt(2.0) * self.held_m

    def rule(self) -> str:
        """The check in one line, with its numbers."""
        e_tol = f"{self.e_tol_m * 1000:g} mm"
        if self.circle:
            return (
                f"within e_tol of the goal (distance ≤ {e_tol}) and within yaw_tol "
                f"(|e_γ| ≤ {self.yaw_tol_deg:g}°)"
            )
        latched = ""
        if self.tolerance == "latched" and self.hysteresis_m > 0:
            latched = f", latched ≤ {self.held_m * 1000:g} mm once inside"
        return (
            f"inside the e_tol square (|e_x|, |e_y| ≤ {e_tol}{latched}) and within yaw_tol "
            f"(|e_γ| ≤ {self.yaw_tol_deg:g}°)"
        )

    def bound_formula(self) -> str:
        """``√2·e_tol`` or ``√2·(e_tol + hysteresis)`` (``e_tol`` for the circle)."""
        if self.circle:
            return "e_tol"
        if self.tolerance == "latched" and self.hysteresis_m > 0:
            return "√2·(e_tol + hysteresis)"
        return "√2·e_tol"

    def position_text(self, error_m: float, reached: bool) -> str:
        """The position error with the bound it was held to."""
        shape = "circle" if self.circle else "square's corner"
        text = (
            f"{millimetres(error_m)} (bound {millimetres(self.position_bound_m)} = "
            f"{self.bound_formula()}: the {shape})"
        )
        if reached and error_m > self.position_bound_m * (1 + 1e-9):
            text += "; judged on the localized pose, which drifted from the truth"
        return text

    def heading_text(self, error_deg: float) -> str:
        """The heading error with its bound."""
        return f"{error_deg:.2f}° (bound yaw_tol {self.yaw_tol_deg:g}°)"
