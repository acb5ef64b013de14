"""The simulators behind one contract (:class:`Backend`), by name.

Each backend module provides ``from_config(config) -> Backend``, and a backend that
simulates several robots together in its own way also ``batch_from_config(config,
robots) -> Backend`` (MuJoCo); modules are imported only when their backend is asked
for, so that a missing optional engine does not cost the others anything.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

from ..errors import ConfigError
from .base import Backend, RunEnded, SingleRobotBackend

if TYPE_CHECKING:
    from ..config import Config

__all__ = [
    "BACKEND_MODULES",
    "Backend",
    "RunEnded",
    "SingleRobotBackend",
    "control_period",
    "make_backend",
]

BACKEND_MODULES = {
    "mujoco": "posectl.backends.mujoco",
    "kinematic": "posectl.backends.kinematic",
    "coppeliasim": "posectl.backends.coppeliasim",
}
"""The backends by name (``--backend``; the first is the default) and their modules."""


def make_backend(config: Config, robots: int = 1) -> Backend:
    """The backend ``config.run.backend`` names, built from its settings, for ``robots``
    robots (more than one: the module's batch backend where it has one)."""
    name = config.run.backend
    if name not in BACKEND_MODULES:
        raise ConfigError(
            f"backend {name!r}: unknown; expected one of {', '.join(BACKEND_MODULES)}"
        )
    module = importlib.import_module(BACKEND_MODULES[name])
    if robots > 1 and hasattr(module, "batch_from_config"):
        batch: Backend = module.batch_from_config(config, robots)
        return batch
    backend: Backend = module.from_config(config)
    return backend


def control_period(config: Config) -> float | None:
    """The control period the configured backend will use, seconds, when it is known
    before connecting (None: the simulator says, ``Backend.dt`` once connected)."""
    module = importlib.import_module(BACKEND_MODULES[config.run.backend])
    period: float | None = module.control_period(config)
    return period
