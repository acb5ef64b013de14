"""The velocity generator: from the commanded world velocity to wheel speeds.

The handout gives two formulations, both offered here as elementwise kernels:

* Formulation 1 (:class:`PseudoInverseGenerator`, ``pinv``): the wheel velocity
  generator, [phi_r, phi_l] = J^+ [xc_dot, yc_dot, yawc_dot] with the 3x2 matrix
  J = [[R/2 cos a, R/2 cos a], [R/2 sin a, R/2 sin a], [R/(2L), -R/(2L)]] and J^+ its
  Moore-Penrose pseudo-inverse. J has full column rank, so J^+ = (J^T J)^-1 J^T, and
  J^T J = [[p, q], [q, p]] with p = (R/2)^2 + (R/(2L))^2, q = (R/2)^2 - (R/(2L))^2 does
  not depend on the angle: :func:`jacobian_pinv` is that closed form, for the whole
  batch at once (a test holds it to ``numpy.linalg.pinv`` on the (N, 3, 2) stack).
* Formulation 2 (:class:`InverseKinematicsGenerator`, ``ik``): the velocity generator
  [v, omega] = G^+ [xc_dot, yc_dot, yawc_dot] with G = [[cos a, 0], [sin a, 0], [0, 1]],
  whose columns are orthonormal so that G^+ = G^T, i.e. v = cos a xc_dot + sin a yc_dot
  and omega = yawc_dot; then the 2x2 inverse kinematics.

The angle ``a`` is the handout's theta (the bearing to the goal) or, with the
``heading`` projection, the robot's own heading. J = G M with M the forward
kinematics matrix, so J^+ = M^-1 G^+ and the two agree (docs/derivation.md).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from ..kernels import jitable
from ..robot import DiffDriveRobot

__all__ = [
    "InverseKinematicsGenerator",
    "PseudoInverseGenerator",
    "VelocityGenerator",
    "ik_wheels",
    "jacobian_pinv",
    "pinv_wheels",
    "wheel_jacobian",
]


@jitable
def jacobian_pinv(
    angle: Any, wheel_radius: Any, half_track: Any
) -> tuple[Any, Any, Any, Any, Any, Any]:
    """The entries of J^+ = (J^T J)^-1 J^T on ``angle`` (rad), row by row:
    (p00, p01, p02, p10, p11, p12), so that phi_r = p00 xc + p01 yc + p02 yawc."""
    a = 0.5 * wheel_radius  # R/2
    b = wheel_radius / (2.0 * half_track)  # R/(2L)
    p = a * a + b * b  # J^T J = [[p, q], [q, p]], whatever the angle
    q = a * a - b * b
    det = p * p - q * q
    i11, i12 = p / det, -q / det  # (J^T J)^-1 = [[i11, i12], [i12, i11]]
    ac, as_ = a * np.cos(angle), a * np.sin(angle)  # J^T = [[ac, as, b], [ac, as, -b]]
    p00, p01 = (i11 + i12) * ac, (i11 + i12) * as_
    # Row 2 is (i12 + i11) ac, (i12 + i11) as, (i12 - i11) b: its first two entries are
    # row 1's (a sum does not depend on its order, in floating point too).
    return p00, p01, (i11 - i12) * b, p00, p01, (i12 - i11) * b


@jitable
def pinv_wheels(
    xc_dot: Any, yc_dot: Any, yawc_dot: Any, angle: Any, wheel_radius: Any, half_track: Any
) -> tuple[Any, Any, Any, Any]:
    """Formulation 1: (phi_r, phi_l) = J^+ (xc_dot, yc_dot, yawc_dot), rad/s, with the body
    velocity (v m/s, omega rad/s) of those wheel speeds."""
    p00, p01, p02, _p10, _p11, p12 = jacobian_pinv(angle, wheel_radius, half_track)
    # p10, p11 are p00, p01 (see jacobian_pinv): the first two terms are shared.
    along = p00 * xc_dot + p01 * yc_dot
    phi_r = along + p02 * yawc_dot
    phi_l = along + p12 * yawc_dot
    v = wheel_radius * (phi_r + phi_l) / 2.0
    omega = wheel_radius * (phi_r - phi_l) / (2.0 * half_track)
    return phi_r, phi_l, v, omega


@jitable
def ik_wheels(
    xc_dot: Any, yc_dot: Any, yawc_dot: Any, angle: Any, wheel_radius: Any, half_track: Any
) -> tuple[Any, Any, Any, Any]:
    """Formulation 2: v = cos a xc_dot + sin a yc_dot, omega = yawc_dot (G^+ = G^T), then
    phi_r = (v + L omega)/R, phi_l = (v - L omega)/R. Returns (phi_r, phi_l, v, omega)."""
    v = np.cos(angle) * xc_dot + np.sin(angle) * yc_dot
    omega = yawc_dot + 0.0 * v  # the same shape as v
    phi_r = (v + half_track * omega) / wheel_radius
    phi_l = (v - half_track * omega) / wheel_radius
    return phi_r, phi_l, v, omega


def wheel_jacobian(robot: DiffDriveRobot, angle: Any) -> NDArray[np.float64]:
    """The handout's 3x2 matrix J on ``angle`` (rad, a float or shape (N,)):
    [xc, yc, yawc]^T = J [phi_r, phi_l]^T; shape (3, 2), or (N, 3, 2)."""
    half_r = robot.wheel_radius / 2.0
    c, s = np.cos(angle), np.sin(angle)
    spin = np.full_like(c, robot.wheel_radius / (2.0 * robot.half_track))
    rows = [[half_r * c, half_r * c], [half_r * s, half_r * s], [spin, -spin]]
    return np.moveaxis(np.array(rows, dtype=float), (0, 1), (-2, -1))


class VelocityGenerator(Protocol):
    """Turns a commanded world velocity into wheel speeds."""

    @property
    def name(self) -> str:
        """The formulation's name (``pinv``, ``ik``)."""
        ...

    def __call__(
        self, xc_dot: Any, yc_dot: Any, yawc_dot: Any, angle: Any
    ) -> tuple[Any, Any, Any, Any]:
        """(phi_r, phi_l rad/s, v m/s, omega rad/s) with the matrices built on ``angle``."""
        ...


@dataclass(frozen=True, slots=True)
class PseudoInverseGenerator:
    """Formulation 1: the 3x2 pseudo-inverse straight to wheel speeds."""

    robot: DiffDriveRobot
    name: str = "pinv"

    def __call__(
        self, xc_dot: Any, yc_dot: Any, yawc_dot: Any, angle: Any
    ) -> tuple[Any, Any, Any, Any]:
        r = self.robot
        return pinv_wheels(xc_dot, yc_dot, yawc_dot, angle, r.wheel_radius, r.half_track)


@dataclass(frozen=True, slots=True)
class InverseKinematicsGenerator:
    """Formulation 2: (v, omega) from G^+ = G^T, then the 2x2 inverse kinematics."""

    robot: DiffDriveRobot
    name: str = "ik"

    def __call__(
        self, xc_dot: Any, yc_dot: Any, yawc_dot: Any, angle: Any
    ) -> tuple[Any, Any, Any, Any]:
        r = self.robot
        return ik_wheels(xc_dot, yc_dot, yawc_dot, angle, r.wheel_radius, r.half_track)
