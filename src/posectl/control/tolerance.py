"""When is the robot "inside" the position tolerance? The regime decision.

The handout's rule is a square of half-width e_tol around the goal, decided afresh
at every step (:class:`SquareTolerance`). On a physics simulator the robot drifts a
few millimetres while it turns in place, can leave the square and switch translation
back on, which turns it towards the bearing and back again (chattering).
:class:`LatchedTolerance` keeps the rotate regime once entered, until the error grows
past the square plus a hysteresis band.

A policy is stateless itself: its state (one bool per robot, "was inside at the last
step") is passed in and the new state returned, as the kernels' rules ask.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from ..kernels import jitable

__all__ = [
    "LatchedTolerance",
    "PositionTolerance",
    "SquareTolerance",
    "latched_inside",
    "square_inside",
]


@jitable
def square_inside(e_x: Any, e_y: Any, e_tol: Any) -> Any:
    """The handout's literal rule: |e_x| <= e_tol and |e_y| <= e_tol (metres)."""
    return (np.abs(e_x) <= e_tol) & (np.abs(e_y) <= e_tol)


@jitable
def latched_inside(e_x: Any, e_y: Any, latched: Any, e_tol: Any, hysteresis: Any) -> Any:
    """Enter on the handout's square; once in (``latched``), stay until |e_x| or |e_y|
    exceeds e_tol + hysteresis (metres). Returns the new state, which is the regime."""
    bound = e_tol + hysteresis * latched  # select(latched, e_tol + hysteresis, e_tol)
    return (np.abs(e_x) <= bound) & (np.abs(e_y) <= bound)


class PositionTolerance(Protocol):
    """Decides, once per control step, which robots are within the position tolerance."""

    def inside(self, e_x: Any, e_y: Any, state: Any) -> Any:
        """True (rotate regime) or False (translate regime) per robot; this is also the
        state passed to the next call."""
        ...


@dataclass(frozen=True, slots=True)
class SquareTolerance:
    """The handout's literal square of half-width ``e_tol`` (metres), decided afresh;
    the state is not used."""

    e_tol: Any

    def inside(self, e_x: Any, e_y: Any, state: Any) -> Any:
        return square_inside(e_x, e_y, self.e_tol)


@dataclass(frozen=True, slots=True)
class LatchedTolerance:
    """The square of ``e_tol``, held until the error leaves e_tol + ``hysteresis``
    (metres)."""

    e_tol: Any
    hysteresis: Any

    def inside(self, e_x: Any, e_y: Any, state: Any) -> Any:
        return latched_inside(e_x, e_y, state, self.e_tol, self.hysteresis)
