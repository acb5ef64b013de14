"""CoppeliaSim over its ZMQ remote API (protocol 2, CoppeliaSim 4.6 and later).

- :class:`CoppeliaSimBackend`: the P3DX of a running CoppeliaSim as a backend of the
  closed loop (``posectl run --backend coppeliasim``);
- :func:`build_scene`: the handout's scene, a P3DX and a goal object
  (``posectl scene``).

The PyPI client ``coppeliasim-zmqremoteapi-client`` is used unchanged, through the
narrow typed wrapper :class:`~posectl.backends.coppeliasim.remote.Remote`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .backend import CoppeliaSimBackend
from .scene import SceneReport, build_scene

if TYPE_CHECKING:
    from ...config import Config

__all__ = ["CoppeliaSimBackend", "SceneReport", "build_scene", "control_period", "from_config"]


def from_config(config: Config) -> CoppeliaSimBackend:
    """The CoppeliaSim backend of ``config`` ([coppeliasim], [robot]); connects at once."""
    return CoppeliaSimBackend(config.coppeliasim, config.robot.description())


def control_period(config: Config) -> float | None:
    """The control period of ``config`` on this backend, s, known before connecting
    (None: the scene decides)."""
    return None
