"""``posectl doctor``: check a running CoppeliaSim and its scene before a run, one line
per check (:mod:`posectl.backends.coppeliasim.doctor`); ``--release`` first frees a
simulation held by another client's stepping level."""

from __future__ import annotations

import sys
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
@click.option(
    "--release",
    is_flag=True,
    help="First end the stepping of every other client (a program stopped with Ctrl-C while "
    "stepping holds the simulation): stops the simulation with sim.stopSimulation. Asks first.",
)
@click.option("--yes", "-y", is_flag=True, help="With --release: do not ask.")
def doctor_command(config_file: Path | None, release: bool, yes: bool, **values: Any) -> int:
    """Check a running CoppeliaSim and its scene for posectl, one line per check (✓ passed,
    ✗ failed, with what to do, – not run): protocol and version, robot and motor paths, R
    and L against the P3DX preset, the stock script, synchronous stepping, a half-second
    wheel test (in a stopped simulation, which is stopped again), the goal object if given.

    Exit status 0 when every check passed, 1 when one failed (or --release was not
    confirmed), 2 when CoppeliaSim cannot be reached.
    """
    from .backends.coppeliasim.doctor import diagnose, release_stepping

    if yes and not release:
        raise click.UsageError("--yes only applies to --release")
    config = build_config(config_file, values)
    if release:
        settings = config.coppeliasim
        question = (
            f"posectl: stop the simulation of CoppeliaSim at tcp://{settings.host}:{settings.port} "
            "to end the stepping of every client? The scene goes back to its state at the start"
        )
        if not yes and not _confirmed(question):
            console.err.print(
                "posectl: nothing released (not confirmed; --yes skips the question)", markup=False
            )
            return EXIT_SOME_FAILED
        console.out.print(release_stepping(settings).line(), markup=False)
    failed = False
    for check in diagnose(config.coppeliasim):
        console.out.print(check.line(), markup=False)
        failed = failed or check.failed
    return EXIT_SOME_FAILED if failed else EXIT_ALL_PASSED


def _confirmed(question: str) -> bool:
    """One y/N question on stderr; no answer at all (stdin closed) counts as no.

    Asked here, not with ``click.confirm``: before click 8.3.1 that wrote a space to
    stdout, the first character of the report that follows.
    """
    click.echo(f"{question} [y/N]: ", nl=False, err=True)
    answer = sys.stdin.readline()  # Ctrl-C: KeyboardInterrupt, the command is interrupted
    return answer.strip().lower() in ("y", "yes")
