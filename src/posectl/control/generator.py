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
``heading`` projection, the robot's own heading. The matrices hold only its cosine and
sine, so the generators take those, ``(cos a, sin a)``: for the bearing they are
e_x/rho and e_y/rho (:func:`posectl.control.law.bearing_direction`), which costs two
divisions instead of a sine and a cosine. J = G M with M the forward
kinematics matrix, so J^+ = M^-1 G^+ and the two agree (docs/derivation.md).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from ..kernels import jitable
from ..robot import DiffDriveRobot, twist_of, wheels_of

__all__ = [
    "InverseKinematicsGenerator",
    "PseudoInverseGenerator",
    "VelocityGenerator",
    "ik_wheels",
    "jacobian_pinv",
    "pinv_apply",
    "pinv_constants",
    "pinv_wheels",
    "wheel_jacobian",
]


@jitable
def pinv_constants(wheel_radius: Any, half_track: Any) -> tuple[Any, Any, Any, Any, Any]:
    """The parts of J^+ = (J^T J)^-1 J^T that do not depend on the angle, for R and L (m):
    (c, p02, p12, R/2, R/(2L)) with row 1 of J^+ = (c cos a, c sin a, p02) and row 2 =
    (c cos a, c sin a, p12)."""
    a = 0.5 * wheel_radius  # R/2
    b = wheel_radius / (2.0 * half_track)  # R/(2L)
    p = a * a + b * b  # J^T J = [[p, q], [q, p]], whatever the angle
    q = a * a - b * b
    det = p * p - q * q
    i11, i12 = p / det, -q / det  # (J^T J)^-1 = [[i11, i12], [i12, i11]]
    # J^T = [[a cos, a sin, b], [a cos, a sin, -b]]; row 1 of J^+ is i11 J^T_1 + i12 J^T_2,
    # row 2 is i12 J^T_1 + i11 J^T_2: their first two entries are the same (a sum does
    # not depend on its order, in floating point too).
    return (i11 + i12) * a, (i11 - i12) * b, (i12 - i11) * b, a, b


@jitable
def jacobian_pinv(
    angle: Any, wheel_radius: Any, half_track: Any
) -> tuple[Any, Any, Any, Any, Any, Any]:
    """The entries of J^+ = (J^T J)^-1 J^T on ``angle`` (rad), row by row:
    (p00, p01, p02, p10, p11, p12), so that phi_r = p00 xc + p01 yc + p02 yawc."""
    along, p02, p12, _, _ = pinv_constants(wheel_radius, half_track)
    p00, p01 = along * np.cos(angle), along * np.sin(angle)
    return p00, p01, p02, p00, p01, p12


@jitable
def pinv_apply(
    xc_dot: Any, yc_dot: Any, yawc_dot: Any, cos_a: Any, sin_a: Any,
    along: Any, p02: Any, p12: Any, half_r: Any, spin: Any,
) -> tuple[Any, Any, Any, Any]:  # fmt: skip
    """Formulation 1 with the angle-free parts of J^+ given (:func:`pinv_constants`), on
    the angle's cosine and sine: (phi_r, phi_l) rad/s and the body velocity (v m/s,
    omega rad/s) of those speeds."""
    # Row 2's first two entries are row 1's: the first two terms are shared.
    forward = along * cos_a * xc_dot + along * sin_a * yc_dot
    phi_r = forward + p02 * yawc_dot
    phi_l = forward + p12 * yawc_dot
    v, omega = twist_of(phi_r, phi_l, half_r, spin)
    return phi_r, phi_l, v, omega


@jitable
def pinv_wheels(
    xc_dot: Any, yc_dot: Any, yawc_dot: Any, cos_a: Any, sin_a: Any,
    wheel_radius: Any, half_track: Any,
) -> tuple[Any, Any, Any, Any]:  # fmt: skip
    """Formulation 1: (phi_r, phi_l) = J^+ (xc_dot, yc_dot, yawc_dot), rad/s, with J built
    on (cos a, sin a), and the body velocity (v m/s, omega rad/s) of those wheel speeds."""
    along, p02, p12, half_r, spin = pinv_constants(wheel_radius, half_track)
    return pinv_apply(xc_dot, yc_dot, yawc_dot, cos_a, sin_a, along, p02, p12, half_r, spin)


@jitable
def ik_wheels(
    xc_dot: Any, yc_dot: Any, yawc_dot: Any, cos_a: Any, sin_a: Any,
    wheel_radius: Any, half_track: Any,
) -> tuple[Any, Any, Any, Any]:  # fmt: skip
    """Formulation 2: v = cos a xc_dot + sin a yc_dot, omega = yawc_dot (G^+ = G^T), then
    phi_r = (v + L omega)/R, phi_l = (v - L omega)/R. Returns (phi_r, phi_l, v, omega)."""
    v = cos_a * xc_dot + sin_a * yc_dot
    omega = yawc_dot
    phi_r, phi_l = wheels_of(v, omega, half_track, 1.0 / wheel_radius)  # one division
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
        self, xc_dot: Any, yc_dot: Any, yawc_dot: Any, cos_a: Any, sin_a: Any
    ) -> tuple[Any, Any, Any, Any]:
        """(phi_r, phi_l rad/s, v m/s, omega rad/s) with the matrices built on the angle
        whose cosine and sine are ``cos_a``, ``sin_a``."""
        ...


@dataclass(frozen=True, slots=True)
class PseudoInverseGenerator:
    """Formulation 1: the 3x2 pseudo-inverse straight to wheel speeds."""

    robot: DiffDriveRobot
    name: str = "pinv"
    _constants: tuple[Any, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        # The angle-free parts of J^+, once (0-d arrays: cheap to combine with arrays).
        constants = pinv_constants(self.robot.wheel_radius, self.robot.half_track)
        object.__setattr__(self, "_constants", tuple(np.asarray(c) for c in constants))

    def __call__(
        self, xc_dot: Any, yc_dot: Any, yawc_dot: Any, cos_a: Any, sin_a: Any
    ) -> tuple[Any, Any, Any, Any]:
        return pinv_apply(xc_dot, yc_dot, yawc_dot, cos_a, sin_a, *self._constants)


@dataclass(frozen=True, slots=True)
class InverseKinematicsGenerator:
    """Formulation 2: (v, omega) from G^+ = G^T, then the 2x2 inverse kinematics."""

    robot: DiffDriveRobot
    name: str = "ik"
    _lengths: tuple[Any, Any] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        r = self.robot  # R and L as 0-d arrays: cheap to combine with arrays
        object.__setattr__(self, "_lengths", (np.asarray(r.wheel_radius), np.asarray(r.half_track)))

    def __call__(
        self, xc_dot: Any, yc_dot: Any, yawc_dot: Any, cos_a: Any, sin_a: Any
    ) -> tuple[Any, Any, Any, Any]:
        return ik_wheels(xc_dot, yc_dot, yawc_dot, cos_a, sin_a, *self._lengths)
