"""Velocity normalization: keep both wheels within phi_norm by one common factor."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..kernels import jitable, select

__all__ = ["normalize"]


@jitable
def normalize(phi_r: Any, phi_l: Any, phi_norm: Any) -> tuple[Any, Any, Any]:
    """Scale both wheel speeds by phi_norm / phi_max where phi_max > phi_norm.

    phi_max = max(|phi_r|, |phi_l|): the handout writes max(phi_r, phi_l), which
    would leave a fast reverse wheel unlimited. One factor for both wheels keeps
    their ratio, hence the path's curvature v/omega: normalization only slows the
    robot down, it never bends the path.

    Parameters
    ----------
    phi_r, phi_l : float or ndarray
        Right and left wheel speeds, rad/s.
    phi_norm : float or ndarray
        The speed limit, rad/s, > 0.

    Returns
    -------
    phi_rn, phi_ln
        rad/s, with max(|phi_rn|, |phi_ln|) <= phi_norm exactly.
    factor
        The common factor applied (1 where nothing was scaled): the factor from
        simulated time to the law's own time.
    """
    abs_r, abs_l = np.abs(phi_r), np.abs(phi_l)
    phi_max = np.maximum(abs_r, abs_l)
    over = phi_max > phi_norm
    # phi_norm / phi_max where over, else 1 (the ratio is >= 1 there; 1e-300 keeps a
    # robot at rest from dividing by zero).
    factor = np.minimum(phi_norm / np.maximum(phi_max, 1e-300), 1.0)
    # Scaled and clipped to the limit; where nothing is over, the factor is 1 and this
    # is the wheel speed itself, exactly.
    scaled_r = np.minimum(np.maximum(phi_r * factor, -phi_norm), phi_norm)
    scaled_l = np.minimum(np.maximum(phi_l * factor, -phi_norm), phi_norm)
    # The faster wheel lands on the limit exactly (no rounding past it).
    right_fast = abs_r >= abs_l
    phi_rn = select(over & right_fast, np.copysign(phi_norm, phi_r), scaled_r)
    phi_ln = select(over & ~right_fast, np.copysign(phi_norm, phi_l), scaled_l)
    return phi_rn, phi_ln, factor
