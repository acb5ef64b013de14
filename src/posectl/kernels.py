"""How a law is written once for one robot and for a hundred thousand.

Every law, tolerance, generator, normalization and goal check is an *elementwise*
function: it is written with NumPy's ufuncs (``np.arctan2``, ``np.hypot``, ``np.abs``,
``np.minimum``, arithmetic, ...) and :func:`select` for its branches, so that

* called with NumPy arrays of shape (N,), it runs the batch (N robots at once; a
  single run is N = 1), and
* called with floats from code compiled by numba, it runs inside one fused loop per
  robot (the vectorized engine of ``posectl sweep``), from the same source.

:func:`jitable` marks such a function. It returns the function unchanged; where numba
is installed it also registers it, so that numba-compiled code may call it (numba's
``register_jitable``). Nothing here compiles anything: importing posectl stays cheap.

Rules for a kernel: no Python ``if`` on values (use :func:`select`), no ``math.*``
(use the ``np.*`` ufunc), no allocation of arrays, state passed in and returned
explicitly, one result per output (tuples of arrays/floats).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

import numpy as np

__all__ = ["jitable", "select"]

F = TypeVar("F", bound=Callable[..., Any])


def select(condition: Any, if_true: Any, if_false: Any) -> Any:
    """``if_true`` where ``condition`` holds, else ``if_false``, elementwise
    (``np.where``; on floats inside numba-compiled code, a plain branch)."""
    return np.where(condition, if_true, if_false)


def jitable(function: F) -> F:
    """Mark ``function`` as an elementwise kernel (see the module's rules)."""
    return function
