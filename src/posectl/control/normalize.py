"""Velocity normalization: keep both wheels within phi_norm by one common factor."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..kernels import jitable, maximum, minimum, select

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
    phi_max = maximum(abs_r, abs_l)
    # phi_norm / phi_max where phi_max > phi_norm, else 1 (the ratio is >= 1 there;
    # 1e-300 keeps a robot at rest from dividing by zero).
    factor = minimum(phi_norm / maximum(phi_max, 1e-300), 1.0)
    # The faster wheel lands on the limit exactly: min(phi_max, phi_norm) with its sign
    # (itself where nothing is over). The slower one is scaled by the factor, and
    # clipped to the limit against rounding (itself where the factor is 1).
    top = minimum(phi_max, phi_norm)
    right_fast = abs_r >= abs_l
    phi_rn = select(
        right_fast,
        np.copysign(top, phi_r),
        np.copysign(minimum(abs_r * factor, phi_norm), phi_r),
    )
    phi_ln = select(
        right_fast,
        np.copysign(minimum(abs_l * factor, phi_norm), phi_l),
        np.copysign(top, phi_l),
    )
    return phi_rn, phi_ln, factor
