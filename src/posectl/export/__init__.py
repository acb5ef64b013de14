"""Runs in the tools robotics engineers use: ROS 2 bags (MCAP storage, CDR messages)
and MCAP files, written from a run folder and read back for the views (docs/export.md).

Above the record, beside the views: it reads ``trace.csv`` and ``summary.json``; the
loop and the record never import it. It needs the ``ros`` extra (``rosbags``).
"""

from __future__ import annotations

from .bag import export_into, export_run
from .names import DEFAULT_NAMES, FORMATS
from .readback import is_recording, load_recording

__all__ = [
    "DEFAULT_NAMES",
    "FORMATS",
    "export_into",
    "export_run",
    "is_recording",
    "load_recording",
]
