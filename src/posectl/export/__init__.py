"""Runs in the tools robotics engineers use: ROS 2 bags (MCAP storage, CDR messages)
and MCAP files, written from a run folder and read back for the views (docs/export.md).

Above the record, beside the views: it reads ``trace.csv`` and ``summary.json``; the
loop and the record never import it. Writing needs the ``ros`` extra (``rosbags``,
``mcap``): ``export_run`` and ``export_into`` import it when first named, so that
``import posectl.export`` (the command line's, the views') works on the core install.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from .names import DEFAULT_NAMES, FORMATS
from .readback import is_recording, load_recording

if TYPE_CHECKING:
    from .bag import export_into, export_run

__all__ = [
    "DEFAULT_NAMES",
    "FORMATS",
    "export_into",
    "export_run",
    "is_recording",
    "load_recording",
]


def __getattr__(name: str) -> Any:
    """``export_run`` and ``export_into`` from :mod:`.bag`, imported (with rosbags) when
    first named."""
    if name in ("export_into", "export_run"):
        from . import bag

        return getattr(bag, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
