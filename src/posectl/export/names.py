"""The export formats by name, and the check that the ``ros`` extra is installed (light:
the command line imports this without importing rosbags)."""

from __future__ import annotations

import importlib.util

from ..errors import ConfigError

__all__ = [
    "COLUMNS_KEY",
    "CONFIG_KEY",
    "DEFAULT_NAMES",
    "FORMATS",
    "SUMMARY_KEY",
    "require_ros",
]

FORMATS = ("rosbag2", "mcap")
"""``rosbag2``: a bag folder (``metadata.yaml`` and its ``.mcap``); ``mcap``: one file."""

DEFAULT_NAMES = {"rosbag2": "rosbag2", "mcap": "run.mcap"}
"""Where each format goes in the run folder by default."""

SUMMARY_KEY = "posectl.summary"
"""The ``custom_data`` key of the run's summary (``summary.json`` as one line of JSON,
without its configuration)."""

CONFIG_KEY = "posectl.config"
"""The ``custom_data`` key of the run's configuration (one line of JSON)."""

COLUMNS_KEY = "posectl.columns"
"""The ``custom_data`` key of the trace's columns (comma-separated): whether the wheel
speeds in ``/joint_states`` were measured (``phi_r_meas``) or are the ones sent."""


def require_ros(what: str) -> None:
    """Raise a one-line ConfigError naming ``what`` when the ``ros`` extra is missing."""
    missing = [name for name in ("rosbags", "mcap") if importlib.util.find_spec(name) is None]
    if missing:
        raise ConfigError(
            f"{what} needs the ros extra ({', '.join(missing)} not installed): "
            "pip install 'posectl[ros]'"
        )
