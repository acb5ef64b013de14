"""Rigid-body rotations as CoppeliaSim writes them (Euler angles Rx·Ry·Rz, quaternions
qx, qy, qz, qw)."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

Matrix = NDArray[np.float64]


def rot_x(a: float) -> Matrix:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(b: float) -> Matrix:
    c, s = math.cos(b), math.sin(b)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(g: float) -> Matrix:
    c, s = math.cos(g), math.sin(g)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def from_euler(angles: list[float]) -> Matrix:
    """CoppeliaSim's Euler angles: R = Rx(alpha) Ry(beta) Rz(gamma)."""
    return rot_x(angles[0]) @ rot_y(angles[1]) @ rot_z(angles[2])


def to_euler(r: Matrix) -> list[float]:
    beta = math.asin(max(-1.0, min(1.0, float(r[0, 2]))))
    return [
        math.atan2(-float(r[1, 2]), float(r[2, 2])),
        beta,
        math.atan2(-float(r[0, 1]), float(r[0, 0])),
    ]


def to_quaternion(r: Matrix) -> list[float]:
    """[qx, qy, qz, qw] of a rotation matrix."""
    trace = float(r[0, 0] + r[1, 1] + r[2, 2])
    if trace > 0.0:
        s = 2.0 * math.sqrt(trace + 1.0)
        return [
            float(r[2, 1] - r[1, 2]) / s,
            float(r[0, 2] - r[2, 0]) / s,
            float(r[1, 0] - r[0, 1]) / s,
            0.25 * s,
        ]
    i = int(np.argmax(np.diag(r)))
    j, k = (i + 1) % 3, (i + 2) % 3
    s = 2.0 * math.sqrt(max(1e-300, 1.0 + float(r[i, i] - r[j, j] - r[k, k])))
    q = [0.0, 0.0, 0.0, 0.0]
    q[i] = 0.25 * s
    q[j] = float(r[j, i] + r[i, j]) / s
    q[k] = float(r[k, i] + r[i, k]) / s
    q[3] = float(r[k, j] - r[j, k]) / s
    return q


def from_quaternion(q: list[float]) -> Matrix:
    x, y, z, w = q
    n = math.sqrt(x * x + y * y + z * z + w * w) or 1.0
    x, y, z, w = x / n, y / n, z / n, w / n
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )
