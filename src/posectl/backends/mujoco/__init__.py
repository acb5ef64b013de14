"""The embedded physics backend: a Pioneer P3DX modelled in MuJoCo (the default).

The model ships with the package (``p3dx.xml``); the backend steps it at
``[mujoco] physics_dt`` and runs the controller every ``[mujoco] dt``, for one robot or
many (:class:`MujocoBackend`). See ``docs/mujoco.md`` for the model's figures and what
they cost.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ...errors import ConfigError
from .backend import (
    EXTRAS,
    GROUP_ROBOTS,
    LOCALIZATIONS,
    MODEL_FILE,
    ModelFacts,
    MujocoBackend,
    check_robot,
    clear_settled,
    control_substeps,
    load_model,
    model_xml,
    settle,
)

if TYPE_CHECKING:
    from ...config import Config

__all__ = [
    "EXTRAS",
    "GROUP_ROBOTS",
    "LOCALIZATIONS",
    "MODEL_FILE",
    "ModelFacts",
    "MujocoBackend",
    "clear_settled",
    "control_period",
    "from_config",
    "load_model",
    "model_xml",
    "settle",
]


def from_config(
    config: Config, threads: int | None = None, group: int = GROUP_ROBOTS
) -> MujocoBackend:
    """The MuJoCo backend of ``config`` ([mujoco]; [robot] max_wheel_speed as the motors'
    limit; [robot] R and L must match the model's), for any number of robots, ``group``
    to a MuJoCo model at most, stepped on ``threads`` threads (None: every CPU)."""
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
        threads=threads,
        group=group,
    )
    check_robot(backend, config.robot.wheel_radius, config.robot.half_track)
    return backend


def control_period(config: Config) -> float | None:
    """The control period of ``config`` on this backend, s, known before connecting
    (None: the scene decides)."""
    return config.mujoco.dt
