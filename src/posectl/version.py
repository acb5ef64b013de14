"""posectl's version, and those of what it runs on, in a module of its own so that any
module may import it."""

from __future__ import annotations

import platform

__all__ = ["LIBRARIES", "__version__", "versions"]

__version__ = "0.1.0"

LIBRARIES = (
    "numpy",
    "mujoco",
    "coppeliasim-zmqremoteapi-client",
    "numba",
    "dask",
    "distributed",
    "matplotlib",
    "pyarrow",
)
"""The libraries whose versions results and bug reports name (those installed)."""


def versions() -> dict[str, str]:
    """posectl's version, Python's, those of the :data:`LIBRARIES` installed, and the
    operating system (``os``: system, release, machine).

    Read from the packages' metadata: nothing is imported, so it takes milliseconds.
    """
    from importlib import metadata  # here: its import costs more than the look-ups

    found = {"posectl": __version__, "python": platform.python_version()}
    for name in LIBRARIES:
        try:
            found[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            continue
    found["os"] = f"{platform.system()} {platform.release()} {platform.machine()}"
    return found
