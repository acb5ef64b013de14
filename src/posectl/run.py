"""A whole run from a :class:`~posectl.config.Config`: the library's main entry point.

from posectl import load_config, run
result = run(load_config(overrides={"run": {"goal": [2, 1, 90]}}))
print(result.reason, result.position_error)
"""

from __future__ import annotations

import math

from .backends import Backend, make_backend
from .config import Config
from .control.checks import ProgressChecker
from .control.controller import PoseController, stability_warnings
from .guards import control_period_s, resolution_warnings
from .loop import RunResult, StepCallback, drive
from .robot import DiffDriveRobot

__all__ = ["config_warnings", "make_controller", "make_progress", "run"]


def make_controller(config: Config, robot: DiffDriveRobot) -> PoseController:
    """The pose controller of ``config.control`` for ``robot``."""
    c = config.control
    return PoseController(
        robot,
        k1=c.k1,
        k2=c.k2,
        k3=c.k3,
        e_tol=c.e_tol,
        yaw_tol=math.radians(c.yaw_tol),
        phi_norm=c.phi_norm,
        formulation=c.formulation,
        projection=c.projection,
        tolerance=c.tolerance,
        hysteresis=c.hysteresis,
    )


def make_progress(config: Config) -> ProgressChecker | None:
    """The divergence detection of ``config.run`` (None when disabled)."""
    if config.run.diverge_factor <= 0.0 and config.run.stall_time <= 0.0:
        return None
    return ProgressChecker(config.run.diverge_factor, config.run.stall_time)


def config_warnings(config: Config) -> list[str]:
    """Why settings in ``config`` are outside the safe range, one sentence each."""
    c = config.control
    warnings = stability_warnings(c.k1, c.k2, c.k3, control_period_s(config), c.projection)
    warnings += resolution_warnings(config)
    if c.phi_norm > config.robot.max_wheel_speed:
        warnings.append(
            f"phi_norm = {c.phi_norm:g} rad/s is above the wheels' limit "
            f"{config.robot.max_wheel_speed:g} rad/s: the motors saturate one by one, "
            "which bends the path"
        )
    return warnings


def run(
    config: Config,
    *,
    backend: Backend | None = None,
    on_step: StepCallback | None = None,
) -> RunResult:
    """Drive from ``config.run.start`` to ``config.run.goal`` on the configured backend.

    An embedded simulator always starts at ``config.run.start``. A simulator outside
    the process (CoppeliaSim, ``Backend.embedded`` False) starts where its robot
    stands in the scene, unless ``[coppeliasim] place_robot`` asks to place the robot
    at ``config.run.start`` first. The goal is the scene's goal object when the
    backend has one, else ``config.run.goal``.

    Parameters
    ----------
    config : Config
        The effective configuration.
    backend : Backend or None
        A backend to use instead of building the configured one (it is then not
        closed here).
    on_step : callable or None
        Progress callback, see :func:`posectl.loop.drive`.
    """
    owned = backend is None
    plant = make_backend(config) if backend is None else backend
    try:
        return drive(
            plant,
            make_controller(config, plant.robot),
            plant.scene_goal() or config.goal,
            start=config.start if plant.embedded or config.coppeliasim.place_robot else None,
            time_limit=config.run.time_limit,
            progress=make_progress(config),
            realtime=config.run.realtime,
            on_step=on_step,
        )
    finally:
        if owned:
            plant.close()
