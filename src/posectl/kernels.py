"""How a law is written once for one robot and for a hundred thousand.

Every law, tolerance, generator, normalization and goal check is an *elementwise*
function: it is written with NumPy's ufuncs (``np.arctan2``, ``np.hypot``, ``np.abs``,
``np.minimum``, arithmetic, ...) and :func:`select` for its branches, so that

* called with NumPy arrays of shape (N,), it runs the batch (N robots at once; a
  single run is N = 1), and
* called with floats from code compiled by numba, it runs inside one fused loop per
  robot (the vectorized engine of ``posectl sweep``), from the same source, and
* called with Python floats, it runs one robot with NumPy's scalar arithmetic: a single
  run's controller step (:func:`posectl.control.contract.step_kernel`), at half the
  instructions of arrays of one element, with the same results.

:func:`jitable` marks such a function and returns it unchanged. Nothing here imports
numba or compiles anything, so importing posectl stays cheap (numba's own import costs
0.3-0.7 s): the sweep engine calls :func:`register_with_numba` before it compiles,
which registers every marked kernel with numba (``register_jitable``) so that
numba-compiled code may call it, and teaches numba :func:`select` on scalars.

A kernel that a compiled loop calls once per step as a whole (a controller's step, the
plant's step, the progress check, the streamed metrics) is marked
``@jitable(inline=True)``: numba inlines it, so the loop's constants fold into it.
:func:`fmod` and :func:`remainder` are NumPy's, with exact shortcuts in compiled code;
:func:`maximum` and :func:`minimum` are NumPy's, compiled without NaN cases (no kernel
value is NaN).

Rules for a kernel: no Python ``if`` on values (use :func:`select`), no ``math.*``
(use the ``np.*`` ufunc), no allocation of arrays, state passed in and returned
explicitly, one result per output (tuples of arrays/floats).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar
from typing import overload as overload_type

import numpy as np

__all__ = [
    "KERNELS",
    "fmod",
    "jitable",
    "maximum",
    "minimum",
    "register_with_numba",
    "remainder",
    "select",
]

F = TypeVar("F", bound=Callable[..., Any])


def select(condition: Any, if_true: Any, if_false: Any) -> Any:
    """``if_true`` where ``condition`` holds, else ``if_false``, elementwise
    (``np.where``; on floats inside numba-compiled code, a plain branch).

    A flag (``condition`` a Python bool, as a law's part chosen by a setting) between
    two arrays of one shape and type gives the chosen array itself: ``np.where``'s
    values without its cost (about a microsecond a call). A scalar condition between
    two scalars (one robot's numbers as Python floats,
    :func:`posectl.control.contract.step_kernel`) is a plain branch too."""
    kind = type(condition)
    if kind is bool or kind is np.bool_:
        chosen, other = (if_true, if_false) if condition else (if_false, if_true)
        if type(chosen) is np.ndarray:
            if (
                type(other) is np.ndarray
                and chosen.shape == other.shape
                and chosen.dtype == other.dtype
            ):
                return chosen
        elif type(other) is not np.ndarray:  # one robot's numbers: a plain branch
            return chosen
    return np.where(condition, if_true, if_false)


def fmod(x: Any, y: Any) -> Any:
    """``np.fmod(x, y)`` (the remainder with the sign of ``x``), elementwise. Compiled by
    numba for ``y > 0`` on floats it takes an exact shortcut for |x| < 2y, where the
    remainder is ``x`` or ``x -+ y`` (exact by Sterbenz' lemma), and calls fmod
    otherwise: the same numbers, bit for bit, at a third of libm's cost (wrapping
    angles is the commonest use)."""
    return np.fmod(x, y)


def remainder(x: Any, y: Any) -> Any:
    """``np.remainder(x, y)`` (the remainder with the sign of ``y``), elementwise.
    Compiled by numba for ``y > 0`` on floats it takes the exact shortcut of
    :func:`fmod` for |x| < 2y and then does what NumPy's ``npy_divmod`` does (a
    negative remainder plus ``y``, a zero one ``+0.0``): the same numbers, bit for bit,
    without libm's fmod (wrapping an angle is a remainder)."""
    return np.remainder(x, y)


def maximum(a: Any, b: Any) -> Any:
    """``np.maximum(a, b)``, elementwise; compiled on floats, NumPy's result for numbers
    that are not NaN (``a if a > b else b``: ``b`` when they are equal, so -0.0 against
    0.0 too) without its NaN cases (no value of a kernel is NaN: inputs are checked
    finite, divisions guarded), which numba's own ``np.maximum`` spends time on."""
    return np.maximum(a, b)


def minimum(a: Any, b: Any) -> Any:
    """``np.minimum(a, b)``, elementwise; compiled on floats ``a if a < b else b``
    (NumPy's result for numbers that are not NaN, see :func:`maximum`)."""
    return np.minimum(a, b)


KERNELS: list[Callable[..., Any]] = []
"""Every function marked :func:`jitable`, in the order they were defined."""

INLINED: set[int] = set()
"""The kernels marked ``jitable(inline=True)`` (by ``id``)."""

_registered: set[int] = set()


@overload_type
def jitable(function: F) -> F: ...


@overload_type
def jitable(*, inline: bool = False) -> Callable[[F], F]: ...


def jitable(function: Any = None, *, inline: bool = False) -> Any:
    """Mark ``function`` as an elementwise kernel (see the module's rules).

    ``@jitable(inline=True)`` marks a kernel that compiled loops call once per step as
    a whole (a controller's step, the plant's step, the progress check, the streamed
    metrics): numba inlines it into its caller, so that the caller's constants (the
    flags of a formulation) fold into it and its tuple of results stays in registers
    instead of passing through memory at every call (in the sweep engine: 1.3x the
    steps per second). Small kernels are inlined by LLVM anyway."""

    def mark(function: F) -> F:
        KERNELS.append(function)
        if inline:
            INLINED.add(id(function))
        if _registered:  # numba is in use already: a kernel defined later joins at once
            register_with_numba()
        return function

    return mark if function is None else mark(function)


def register_with_numba() -> None:
    """Make every kernel (and :func:`select`) callable from numba-compiled code.

    Idempotent; imports numba (``ImportError`` where it is not installed). Inside
    compiled code, :func:`select` on scalars is a plain branch (``a if c else b``).
    """
    from numba import types
    from numba.extending import overload, register_jitable

    if not _registered:

        @overload(select)
        def _select_scalar(condition: Any, if_true: Any, if_false: Any) -> Any:
            if isinstance(condition, types.Boolean | types.Number):

                def branch(condition: Any, if_true: Any, if_false: Any) -> Any:
                    return if_true if condition else if_false

                return branch
            return None

        @overload(fmod)
        def _fmod_scalar(x: Any, y: Any) -> Any:
            if isinstance(x, types.Float) and isinstance(y, types.Float | types.Integer):

                def shortcut(x: Any, y: Any) -> Any:
                    if y > 0.0 and abs(x) < 2.0 * y:  # branch-free: the data decide
                        rest = x - y if x >= y else x
                        rest = x + y if x <= -y else rest
                        return rest if rest != 0.0 else np.copysign(0.0, x)
                    return np.fmod(x, y)

                return shortcut
            return None

        @overload(remainder)
        def _remainder_scalar(x: Any, y: Any) -> Any:
            if isinstance(x, types.Float) and isinstance(y, types.Float | types.Integer):

                def shortcut(x: Any, y: Any) -> Any:
                    if y > 0.0 and abs(x) < 2.0 * y:
                        # branch-free (the data decide each step): fmod's exact cases,
                        # then numpy's correction of a negative remainder
                        rest = x - y if x >= y else x
                        rest = rest + y if rest <= -y else rest
                        rest = rest + y if rest < 0.0 else rest
                        return rest if rest != 0.0 else 0.0
                    return np.remainder(x, y)

                return shortcut
            return None

        @overload(maximum)
        def _maximum_scalar(a: Any, b: Any) -> Any:
            if isinstance(a, types.Float | types.Integer) and isinstance(
                b, types.Float | types.Integer
            ):

                def larger(a: Any, b: Any) -> Any:
                    return a if a > b else b

                return larger
            return None

        @overload(minimum)
        def _minimum_scalar(a: Any, b: Any) -> Any:
            if isinstance(a, types.Float | types.Integer) and isinstance(
                b, types.Float | types.Integer
            ):

                def smaller(a: Any, b: Any) -> Any:
                    return a if a < b else b

                return smaller
            return None

        _registered.add(id(select))
    for function in KERNELS:
        if id(function) not in _registered:
            inline = "always" if id(function) in INLINED else "never"
            register_jitable(inline=inline)(function)
            _registered.add(id(function))
