"""The embedded physics backend: a Pioneer P3DX modelled in MuJoCo (the default).

The model ships with the package (``p3dx.xml``); the backend steps it at
``[mujoco] physics_dt`` and runs the controller every ``[mujoco] dt``. See
``docs/mujoco.md`` for the model's figures and what they cost.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ...errors import ConfigError
from .backend import (
    LOCALIZATIONS,
    MODEL_FILE,
    ModelFacts,
    MujocoBackend,
    check_robot,
    control_substeps,
    load_model,
    model_xml,
)

if TYPE_CHECKING:
    from ...config import Config
    from .batch import MujocoBatchBackend

__all__ = [
    "LOCALIZATIONS",
    "MODEL_FILE",
    "ModelFacts",
    "MujocoBackend",
    "batch_from_config",
    "control_period",
    "from_config",
    "load_model",
    "model_xml",
]


def from_config(config: Config) -> MujocoBackend:
    """The MuJoCo backend of ``config`` ([mujoco]; [robot] max_wheel_speed as the motors'
    limit; [robot] R and L must match the model's)."""
    settings = config.mujoco
    try:
        control_substeps(settings.dt, settings.physics_dt)
    except ValueError as exc:
        raise ConfigError(f"[mujoco] {exc}") from None
    backend = MujocoBackend(
        dt=settings.dt,
        physics_dt=settings.physics_dt,
        localization=settings.localization,
        max_wheel_speed=config.robot.max_wheel_speed,
    )
    check_robot(backend, config.robot.wheel_radius, config.robot.half_track)
    return backend


def batch_from_config(
    config: Config, robots: int, threads: int | None = None
) -> MujocoBatchBackend:
    """``robots`` P3DX robots of ``config`` stepped together (:mod:`.batch`), on
    ``threads`` threads (None: every CPU)."""
    from .batch import MujocoBatchBackend

    single = from_config(config)
    try:
        return MujocoBatchBackend(robots, single, threads=threads)
    except BaseException:
        single.close()
        raise


def control_period(config: Config) -> float | None:
    """The control period of ``config`` on this backend, s, known before connecting
    (None: the scene decides)."""
    return config.mujoco.dt
