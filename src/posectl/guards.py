"""Extreme values and settings that make a run meaningless: the bounds every number
is checked against, and the warnings for tolerances and options that cannot do what
they say (docs/results.md, "Bounds").

Numbers are bounded where they are read, so that the arithmetic of a run stays
finite: every coordinate of a pose and every positive setting (gains, tolerances,
times, speeds) lies within :data:`LIMIT`. No numpy or matplotlib warning is then
left to reach the user.
"""

from __future__ import annotations

import contextlib
import math
import warnings
from collections.abc import Iterator, Mapping, Sequence
from typing import TYPE_CHECKING, Any

from .limits import LIMIT, MAX_STEPS, pose_out_of_range

if TYPE_CHECKING:
    from .config import Config

__all__ = [
    "LIMIT",
    "MAX_STEPS",
    "POSITION_RESOLUTION_M",
    "check_step_budget",
    "distance_warnings",
    "pose_out_of_range",
    "quiet_numerics",
    "resolution_warnings",
    "unused_option_warnings",
]

POSITION_RESOLUTION_M = {"kinematic": 1e-7, "mujoco": 1e-4, "coppeliasim": 1e-4}
"""The smallest e_tol each backend was measured to reach on the default case
(docs/results.md): kinematic reaches 1e-7 m and ends "diverged" at 1e-9 m (45 nm
closest); MuJoCo reaches 1e-4 m and ends "diverged" from 1e-5 m (wheel slip of the
contact model). CoppeliaSim's is taken as MuJoCo's (both are physics engines)."""


def check_step_budget(config: Config, period_s: float | None, where: str = "") -> None:
    """Refuse a run whose time limit needs more control steps than ``[run] max_steps``
    (ConfigError naming both and the way out); ``period_s`` is the backend's control
    period (``backends.control_period``), None where the scene decides."""
    from .errors import ConfigError

    dt = period_s or 0.05  # CoppeliaSim: the scene's step, 50 ms by default
    steps = math.ceil(config.run.time_limit / dt - 1e-9)
    cap = config.run.max_steps
    if steps <= cap:
        return
    raise ConfigError(
        f"{where}time limit {config.run.time_limit:g} s at a control period of {dt:g} s is "
        f"{steps:,} control steps, more than the {cap:,} allowed ([run] max_steps); shorten "
        f"--time-limit, lengthen the period, or give --max-steps {steps}"
    )


def resolution_warnings(config: Config) -> list[str]:
    """A warning for an e_tol below what the chosen backend resolves (measured,
    :data:`POSITION_RESOLUTION_M`): the run would end "diverged" close to the goal."""
    floor = POSITION_RESOLUTION_M.get(config.run.backend, 0.0)
    e_tol = config.control.e_tol
    if e_tol >= floor:
        return []
    return [
        f"e_tol = {e_tol:g} m is below what the {config.run.backend} backend resolves "
        f"(about {floor:g} m, measured): the run will likely end 'diverged' close to the "
        "goal instead of reaching it"
    ]


def distance_warnings(config: Config) -> list[str]:
    """A warning for an e_tol not smaller than the distance from the start to the goal:
    the start already counts as reached (on CoppeliaSim only when the robot is placed
    at the start; otherwise it starts where it stands)."""
    if config.run.backend == "coppeliasim" and not config.coppeliasim.place_robot:
        return []
    sx, sy, _ = config.run.start
    gx, gy, _ = config.run.goal
    distance = math.hypot(gx - sx, gy - sy)
    e_tol = config.control.e_tol
    if distance == 0.0 or e_tol < distance:
        return []
    return [
        f"e_tol = {e_tol:g} m is not smaller than the distance to the goal "
        f"({distance:.3g} m): the start already counts as reached, only the heading is turned"
    ]


_BACKEND_SECTIONS = {"coppeliasim": "coppeliasim"}
"""Sections whose settings only the backend of the same name reads."""


def unused_option_warnings(
    backend: str, given: Mapping[str, Any], options: Sequence[tuple[str, str, str]]
) -> list[str]:
    """Warnings for command-line options given that the chosen backend does not use.

    ``given`` maps option parameter names to the values typed (None: not given);
    ``options`` are (flag, parameter, section) of every configuration option.
    """
    warnings = []
    for flag, param, section in options:
        owner = _BACKEND_SECTIONS.get(section)
        if owner is not None and owner != backend and given.get(param) is not None:
            warnings.append(f"{flag} is only used on the {owner} backend; ignored on {backend}")
    return warnings


@contextlib.contextmanager
def quiet_numerics() -> Iterator[None]:
    """No numpy or matplotlib warning reaches the user of the command line: numbers are
    bounded where they are read (:data:`LIMIT`), and what a warning would say is then
    noise on the terminal (a library caller keeps seeing them)."""
    import numpy as np

    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")
        yield
