"""A toy controller for the engine's tests (not a law of posectl): turn towards the
goal while driving, then turn to the goal heading. Written as a kernel."""

from __future__ import annotations

from typing import Any

import numpy as np

from posectl.control.contract import KernelForm
from posectl.geometry import wrap_angles as wrap_kernel
from posectl.kernels import jitable, select

MODES = ("translate", "rotate", "reached", "stop")


@jitable
def toy_step(
    x: Any, y: Any, yaw: Any, gx: Any, gy: Any, gyaw: Any, count: Any,
    k: Any, e_tol: Any, radius: Any, half: Any, phi_max: Any,
) -> tuple[Any, ...]:  # fmt: skip
    dx, dy = gx - x, gy - y
    rho = np.hypot(dx, dy)
    alpha = wrap_kernel(np.arctan2(dy, dx) - yaw)
    e_yaw = wrap_kernel(gyaw - yaw)
    inside = rho <= e_tol
    v = select(inside, 0.0, k * rho * np.cos(alpha))
    w = select(inside, 2.0 * e_yaw, 2.0 * alpha)
    phi_r, phi_l = (v + half * w) / radius, (v - half * w) / radius
    largest = np.maximum(np.abs(phi_r), np.abs(phi_l))
    scale = select(largest > phi_max, phi_max / select(largest > 0.0, largest, 1.0), 1.0)
    done = inside & (np.abs(e_yaw) <= 0.02)
    mode = select(done, 2, select(inside, 1, 0))
    return phi_r * scale, phi_l * scale, mode, done, scale, count + 1.0, rho


TOY = KernelForm(toy_step, state=(0.0,), params=("k", "e_tol", "radius", "half", "phi_max"),
                 extra=1, modes=MODES)  # fmt: skip
