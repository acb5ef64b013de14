"""``posectl doctor``: check a running CoppeliaSim and its scene before a run, one line
per check (:mod:`posectl.backends.coppeliasim.doctor`)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click

from . import console
from .options import CONFIG_OPTIONS, build_config, options_of

__all__ = ["DOCTOR_OPTIONS", "doctor_command"]

EXIT_ALL_PASSED, EXIT_SOME_FAILED = 0, 1

DOCTOR_OPTIONS = tuple(o for o in CONFIG_OPTIONS if o.section == "coppeliasim")
"""The options of ``posectl doctor``: where CoppeliaSim is, the paths to check."""


@click.command("doctor")
@options_of(DOCTOR_OPTIONS)
def doctor_command(config_file: Path | None, **values: Any) -> int:
    """Check a running CoppeliaSim and its scene for posectl, one line per check (✓ passed,
    ✗ failed, with what to do, – not run): protocol and version, robot and motor paths, R
    and L against the P3DX preset, the stock script, synchronous stepping, a half-second
    wheel test (in a stopped simulation, which is stopped again), the goal object if given.

    Exit status 0 when every check passed, 1 when one failed, 2 when CoppeliaSim cannot be
    reached.
    """
    from .backends.coppeliasim.doctor import diagnose

    config = build_config(config_file, values)
    failed = False
    for check in diagnose(config.coppeliasim):
        console.out.print(check.line(), markup=False)
        failed = failed or check.failed
    return EXIT_SOME_FAILED if failed else EXIT_ALL_PASSED
