"""posectl: the lecture's pose control system for a differential-drive robot (Pioneer P3DX).

The library works without the command line::

    from posectl import load_config, run
    result = run(load_config(overrides={"run": {"backend": "kinematic", "goal": [2, 1, 90]}}))

and N robots at once (arrays of shape (N, 3), metres and radians)::

    from posectl import run_batch
    batch = run_batch(config, starts, goals)   # batch.reason, batch.final, ...
"""

from collections.abc import Callable
from typing import Any

from .config import Config, load_config
from .errors import BackendError, ConfigError, PosectlError
from .geometry import Pose, wrap_angle
from .jobs import run, run_batch, run_to_folder
from .loop import HTML_VIEWS, BatchResult, RunResult, drive, drive_batch
from .record.summary import RunSummary
from .robot import P3DX, DiffDriveRobot
from .version import __version__


def _notebook_view(name: str) -> Callable[[Any], str]:
    """The view ``posectl.views.notebook.NAME``, imported (with matplotlib) when first
    drawn, not when posectl is."""

    def view(result: Any) -> str:
        from .views import notebook

        html: str = getattr(notebook, name)(result)
        return html

    return view


HTML_VIEWS[RunResult] = _notebook_view("run_result_html")
HTML_VIEWS[BatchResult] = _notebook_view("batch_result_html")

__all__ = [
    "P3DX",
    "BackendError",
    "BatchResult",
    "Config",
    "ConfigError",
    "DiffDriveRobot",
    "Pose",
    "PosectlError",
    "RunResult",
    "RunSummary",
    "__version__",
    "drive",
    "drive_batch",
    "load_config",
    "run",
    "run_batch",
    "run_to_folder",
    "wrap_angle",
]
