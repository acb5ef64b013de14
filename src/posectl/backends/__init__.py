"""The simulators behind one contract (:class:`Backend`), by name.

Each backend module provides ``from_config(config) -> Backend``, a backend for as many
robots as it simulates (its ``max_robots``); modules are imported only when their
backend is asked for, so that a missing optional engine does not cost the others
anything.
"""

from __future__ import annotations

import importlib

from ..config import BACKEND_MODULES, Config
from ..errors import ConfigError
from .base import Backend, RunEnded, SingleRobotBackend

__all__ = [
    "BACKEND_MODULES",
    "Backend",
    "RunEnded",
    "SingleRobotBackend",
    "control_period",
    "make_backend",
]


def make_backend(config: Config) -> Backend:
    """The backend ``config.run.backend`` names, built from its settings (the number of
    robots is its :meth:`Backend.reset`'s)."""
    name = config.run.backend
    if name not in BACKEND_MODULES:
        raise ConfigError(
            f"backend {name!r}: unknown; expected one of {', '.join(BACKEND_MODULES)}"
        )
    module = importlib.import_module(BACKEND_MODULES[name])
    backend: Backend = module.from_config(config)
    return backend


def control_period(config: Config) -> float | None:
    """The control period the configured backend will use, seconds, when it is known
    before connecting (None: the simulator says, ``Backend.dt`` once connected)."""
    module = importlib.import_module(BACKEND_MODULES[config.run.backend])
    period: float | None = module.control_period(config)
    return period
