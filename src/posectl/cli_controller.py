"""``posectl check-controller SPEC`` and ``posectl new-controller NAME``: a controller of
one's own checked against the contract (:func:`posectl.control.check.check_controller`)
and started from a template (:func:`posectl.control.template.new_controller`);
docs/your-controller.md."""

from __future__ import annotations

from pathlib import Path

import click

from . import console

__all__ = ["check_controller_command", "new_controller_command"]

EXIT_ALL_PASSED, EXIT_SOME_FAILED = 0, 1


@click.command("check-controller")
@click.argument("spec")
@click.option("--config", "config_file", type=click.Path(path_type=Path, dir_okay=True),
              default=None, help="TOML file whose [robot] and [control] (e_tol, yaw_tol, "
              "phi_norm) and [control.NAME] gains the controller is built with; default: "
              "the defaults (the P3DX).")  # fmt: skip
def check_controller_command(spec: str, config_file: Path | None) -> int:
    """Check that the controller SPEC keeps the controller contract, one line per check
    (✓ passed, ✗ failed with what to change, – not run): it builds; its attributes; the
    modes "reached" and "stop"; the shapes and dtypes of its Command at N = 1 and N = 7;
    finite outputs within the wheel limit; done; the same results twice; inputs left
    unchanged; the time per step.

    SPEC is a built-in law's name, FILE.py:Class, package.module:Class or an installed
    plug-in's name (as --law). Exit status 0 when every check passed, 1 when one failed,
    2 for a SPEC that cannot be loaded.
    """
    from .config import load_config, read_toml
    from .control.check import check_controller
    from .jobs import control_setup

    law = {"control": {"law": spec}}  # first, so that the file's [control.NAME] is known
    config = load_config(overrides=law)
    if config_file is not None:
        config = config.updated(read_toml(config_file), source=str(config_file)).updated(law)
    failed = False
    setup = control_setup(config, config.robot.description(), dt=0.05)
    for check in check_controller(config.control.law, setup, config.gains()):
        console.out.print(check.line(), markup=False)
        failed = failed or check.failed
    return EXIT_SOME_FAILED if failed else EXIT_ALL_PASSED


@click.command("new-controller")
@click.argument("name")
def new_controller_command(name: str) -> int:
    """Write NAME.py: a controller of one's own to start from, commented, that runs as
    written (the contract, a proportional law, a test: pytest NAME.py). An existing file
    is never overwritten (exit 2)."""
    from .control.template import class_name, new_controller

    path = new_controller(name)
    spec = f"{path}:{class_name(path.stem)}"
    console.out.print(f"posectl: wrote {path}; next:", markup=False)
    then = (f"posectl check-controller {spec}",
            f"posectl run --law {spec} --backend kinematic", f"pytest {path}")  # fmt: skip
    for line in then:
        console.out.print(f"  {line}", markup=False)
    return 0
