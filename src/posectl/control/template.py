"""``posectl new-controller NAME``: a controller of one's own to start from, written as
``NAME.py``: the contract, a proportional law that reaches its goals, and a test.

The file runs as written: ``posectl run --law NAME.py:Class``, ``posectl
check-controller NAME.py:Class`` and ``pytest NAME.py`` (docs/your-controller.md).
"""

from __future__ import annotations

import keyword
import os
import re
import sys
from pathlib import Path

from ..errors import ConfigError
from .laws import LAWS

__all__ = ["class_name", "new_controller", "template"]

_NAME = re.compile(r"^[a-z][a-z0-9_]*$")


def class_name(name: str) -> str:
    """The class of controller ``name`` (``my_law`` -> ``MyLaw``)."""
    return "".join(part.capitalize() for part in name.split("_") if part)


def template(name: str) -> str:
    """The text of ``NAME.py`` for controller ``name`` (checked by :func:`new_controller`)."""
    return _TEMPLATE.replace("__NAME__", name).replace("__CLASS__", class_name(name))


def new_controller(path: Path | str) -> Path:
    """Write the template of a controller to ``path`` (``NAME.py``; ``.py`` is added
    when missing), whole or not at all, and return the path.

    Raises
    ------
    ConfigError
        One line: NAME is not a lower-case identifier, is a built-in law's or a
        standard module's name, or the file exists (it is never overwritten).
    """
    from ..record.outdir import os_cause, temp_path

    target = Path(path)
    if target.suffix != ".py":
        target = target.with_name(target.name + ".py")
    name = target.stem
    where = f"new-controller {str(path)!r}"
    if not _NAME.match(name) or keyword.iskeyword(name):
        raise ConfigError(
            f"{where}: {name!r} is not a usable name; expected lower-case letters, digits and "
            "_ (starting with a letter), e.g. mine or my_law"
        )
    if name in LAWS or name in sys.stdlib_module_names or name in ("posectl", "numpy"):
        raise ConfigError(
            f"{where}: {name!r} is taken (a built-in law or a module); choose another"
        )
    if target.exists():
        raise ConfigError(f"{where}: {str(target)!r} exists; it is never overwritten")
    if not target.parent.is_dir():
        raise ConfigError(f"{where}: no such folder {str(target.parent)!r}")
    temp = temp_path(target)
    try:
        temp.write_text(template(name), encoding="utf-8")
        os.link(temp, target)  # whole, and never over a file made meanwhile
    except FileExistsError:
        raise ConfigError(f"{where}: {str(target)!r} exists; it is never overwritten") from None
    except OSError as exc:
        raise ConfigError(f"{where}: cannot write {str(target)!r} ({os_cause(exc)})") from None
    finally:
        temp.unlink(missing_ok=True)
    return target


_TEMPLATE = '''\
"""__CLASS__: a pose controller of my own for posectl (docs/your-controller.md).

Run it, check it, test it:

    posectl run --law __NAME__.py:__CLASS__ --backend kinematic
    posectl check-controller __NAME__.py:__CLASS__
    pytest __NAME__.py

Its gains are the section [control.__NAME__] of a config file, or
--setting __NAME__.k_rho=0.8 in posectl bench, or --grid __NAME__.k_rho=0.2:1.5:8 in
posectl sweep.

The contract (posectl.control.contract.Controller), for N robots at once:

* poses and goals are arrays of shape (N, 3): x (m), y (m), yaw (rad), world frame;
* reset(goals) starts new runs: forget every state kept from an earlier run;
* step(poses, goals) returns one Command for all N robots: wheel speeds (N, 2) in
  rad/s [right, left], within setup.wheel_speed_max_rad_s; v and omega of those
  wheels; a mode per robot (an index into `modes`); done (N,) True where the goal is
  reached, with zero wheels there and the mode "reached"; a time scale per robot;
  one (N,) array per name in `columns` (they go into the trace);
* `modes` holds "reached" and "stop"; never change the arrays you are given.

posectl.control.common.command() builds a Command that keeps these rules.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from posectl.control.common import (
    ControlSetup,
    command,
    common_scale,
    gain,
    twist_to_wheels,
    wrap,
)
from posectl.control.contract import Command, ControllerBase


class __CLASS__(ControllerBase):
    """Turn towards the goal while driving to it, then turn to the goal heading."""

    name = "__NAME__"  # the --law name and the config section [control.__NAME__]
    # the regimes: translate and rotate count for the bench's regime switches, and the
    # stall check waits while in "rotate" (turning on the spot gets no closer)
    modes = ("translate", "rotate", "reached", "stop")
    columns = ("rho", "alpha")  # my own trace columns (m, rad)

    @dataclass(frozen=True)
    class Gains:
        """The gains, each with its default, unit, help and bounds (checked for me)."""

        k_rho: float = gain(0.6, "1/s", "forward speed per metre to the goal", minimum=0.0,
                            exclusive=True)
        k_alpha: float = gain(2.0, "1/s", "turn rate per radian of bearing to the goal",
                              minimum=0.0, exclusive=True)
        k_yaw: float = gain(2.0, "1/s", "turn rate per radian of heading error at the goal",
                            minimum=0.0, exclusive=True)

    def __init__(self, setup: ControlSetup, gains: Gains) -> None:
        # setup: the robot (R, L), dt, e_tol, yaw_tol, the wheel limit (see ControlSetup)
        self.setup = setup
        self.gains = gains

    def reset(self, goals: np.ndarray) -> None:
        """This law keeps no state between steps, so there is nothing to forget."""

    def step(self, poses: np.ndarray, goals: np.ndarray) -> Command:
        setup, gains, robot = self.setup, self.gains, self.setup.robot
        dx = goals[:, 0] - poses[:, 0]
        dy = goals[:, 1] - poses[:, 1]
        rho = np.hypot(dx, dy)  # distance to the goal, m
        alpha = wrap(np.arctan2(dy, dx) - poses[:, 2])  # bearing of the goal, rad
        e_yaw = wrap(goals[:, 2] - poses[:, 2])  # heading error, rad
        at_goal = rho <= setup.e_tol_m
        done = at_goal & (np.abs(e_yaw) <= setup.yaw_tol_rad)
        # arrays all the way: no Python `if` on values, so N robots cost one call
        v = np.where(at_goal, 0.0, gains.k_rho * rho * np.cos(alpha))
        omega = np.where(at_goal, gains.k_yaw * e_yaw, gains.k_alpha * alpha)
        phi_r, phi_l = twist_to_wheels(v, omega, robot.wheel_radius, robot.half_track)
        # one factor for both wheels keeps the path's curvature within the wheel limit
        scale = common_scale(phi_r, phi_l, setup.wheel_speed_max_rad_s)
        mode = np.where(done, 2, np.where(at_goal, 1, 0))  # indices into modes
        # command() zeroes the wheels where done and computes v and omega of the wheels
        return command(phi_r * scale, phi_l * scale, robot, mode, done, scale,
                       {"rho": rho, "alpha": alpha})


def test___NAME__() -> None:
    """pytest __NAME__.py: the contract holds, and every run of a few cases reaches its goal."""
    from posectl import load_config, run_batch
    from posectl.control.check import check_controller

    spec = f"{__file__}:__CLASS__"
    failed = [check.line() for check in check_controller(spec) if check.failed]
    assert not failed, failed
    config = load_config(overrides={"run": {"backend": "kinematic"}, "control": {"law": spec}})
    starts = np.zeros((4, 3))
    goals = np.array([[2.0, 1.0, 1.57], [-1.0, 1.0, 0.0], [1.0, -2.0, 3.0], [-1.5, -1.0, -1.0]])
    batch = run_batch(config, starts, goals)
    assert list(batch.reason) == ["reached"] * 4, list(batch.detail)
'''
