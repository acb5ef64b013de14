"""The lecture controller's step as one kernel, for the vectorized engine.

:func:`lecture_step` chains the very kernels :class:`~posectl.control.lecture.LectureController`
chains (pose error, tolerance, goal check, pose control law, generator, normalization),
so a robot in the engine computes what it computes in ``posectl run``; the parts are
chosen by flags instead of objects (the engine compiles one loop for all choices).
tests/test_sweep_engine.py checks it against the controller step by step.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..control.checks import goal_reached
from ..control.generator import ik_wheels, pinv_wheels
from ..control.law import bearing_direction, pose_control, pose_error
from ..control.lecture import LECTURE_MODES
from ..control.normalize import normalize
from ..control.tolerance import latched_inside, square_inside
from ..kernels import jitable, select
from .form import KernelForm

__all__ = ["LECTURE_FORM", "LECTURE_PARAMS", "lecture_step"]

LECTURE_PARAMS = (
    "k1", "k2", "k3", "e_tol", "hysteresis", "yaw_tol_rad", "phi_norm",
    "wheel_radius", "half_track", "pinv", "heading", "latched",
)  # fmt: skip
"""The kernel's per-robot parameters after its state, in order; the last three are
flags (1.0 or 0.0): formulation 1, the heading projection, the latched tolerance."""


@jitable(inline=True)
def lecture_step(
    x: Any, y: Any, yaw: Any, gx: Any, gy: Any, gyaw: Any, inside_before: Any,
    k1: Any, k2: Any, k3: Any, e_tol: Any, hysteresis: Any, yaw_tol: Any, phi_norm: Any,
    wheel_radius: Any, half_track: Any, pinv: Any, heading: Any, latched: Any,
) -> tuple[Any, ...]:  # fmt: skip
    """One step of the lecture's chain; (phi_rn, phi_ln rad/s, mode, reached, factor,
    inside) with ``inside`` (1.0 or 0.0) the tolerance's state for the next step."""
    e_x, e_y, e_yaw, theta = pose_error(x, y, yaw, gx, gy, gyaw)
    inside = select(
        latched > 0.5,
        latched_inside(e_x, e_y, inside_before > 0.5, e_tol, hysteresis),
        square_inside(e_x, e_y, e_tol),
    )
    reached = goal_reached(e_yaw, inside, yaw_tol)
    xc_dot, yc_dot, yawc_dot = pose_control(e_x, e_y, e_yaw, theta, yaw, inside, k1, k2, k3)
    cos_b, sin_b = bearing_direction(e_x, e_y)
    on_heading = heading > 0.5
    cos_a = select(on_heading, np.cos(yaw), cos_b)
    sin_a = select(on_heading, np.sin(yaw), sin_b)
    phi_r1, phi_l1, _, _ = pinv_wheels(xc_dot, yc_dot, yawc_dot, cos_a, sin_a, wheel_radius,
                                       half_track)  # fmt: skip
    phi_r2, phi_l2, _, _ = ik_wheels(xc_dot, yc_dot, yawc_dot, cos_a, sin_a, wheel_radius,
                                     half_track)  # fmt: skip
    formulation_1 = pinv > 0.5
    phi_rn, phi_ln, factor = normalize(
        select(formulation_1, phi_r1, phi_r2), select(formulation_1, phi_l1, phi_l2), phi_norm
    )
    mode = select(reached, 2, select(inside, 1, 0))  # translate 0, rotate 1, reached 2
    moving = ~reached  # a robot that reached its goal is commanded nothing, exactly
    return (
        phi_rn * moving + 0.0,
        phi_ln * moving + 0.0,
        mode,
        reached,
        factor,
        select(inside, 1.0, 0.0),
    )


LECTURE_FORM = KernelForm(
    lecture_step, state=(0.0,), params=LECTURE_PARAMS, extra=0, modes=LECTURE_MODES
)
"""The lecture controller as the vectorized engine runs it."""
