"""``posectl doctor``: check a running CoppeliaSim and its scene before a run, one line
per check (:mod:`posectl.backends.coppeliasim.doctor`)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click

from . import console
from .config import load_config, setting_of

__all__ = ["doctor_command"]

EXIT_ALL_PASSED, EXIT_SOME_FAILED = 0, 1

_OPTIONS = (
    ("--host", "host", str),
    ("--port", "port", int),
    ("--robot", "robot", str),
    ("--left-motor", "left_motor", str),
    ("--right-motor", "right_motor", str),
    ("--goal-object", "goal_object", str),
    ("--connect-timeout", "connect_timeout", float),
)


def _with_options(command: Any) -> Any:
    for flag, key, kind in reversed(_OPTIONS):
        setting = setting_of("coppeliasim", key)
        command = click.option(
            flag, key, type=kind, default=None, help=f"{setting.help} ([coppeliasim] {key})."
        )(command)
    return click.option(
        "--config", "config_file", type=click.Path(path_type=Path), default=None,
        help="TOML file holding these settings; the options given here override it.",
    )(command)  # fmt: skip


@click.command("doctor")
@_with_options
def doctor_command(config_file: Path | None, **values: Any) -> int:
    """Check a running CoppeliaSim and its scene for posectl, one line per check (✓ passed,
    ✗ failed, with what to do, – not run): protocol and version, robot and motor paths, R
    and L against the P3DX preset, the stock script, synchronous stepping, a half-second
    wheel test (in a stopped simulation, which is stopped again), the goal object if given.

    Exit status 0 when every check passed, 1 when one failed, 2 when CoppeliaSim cannot be
    reached.
    """
    from .backends.coppeliasim.doctor import diagnose

    overrides = {key: value for key, value in values.items() if value is not None}
    config = load_config(config_file, {"coppeliasim": overrides})
    failed = False
    for check in diagnose(config.coppeliasim):
        console.out.print(check.line(), markup=False)
        failed = failed or check.failed
    return EXIT_SOME_FAILED if failed else EXIT_ALL_PASSED
