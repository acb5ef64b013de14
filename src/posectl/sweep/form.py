"""The form in which the vectorized engine calls a controller's step kernel."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

__all__ = ["KernelForm"]


@dataclass(frozen=True)
class KernelForm:
    """How the engine calls a controller's step kernel.

    The kernel is called as ``kernel(x, y, yaw, gx, gy, gyaw, *state, *params)`` and
    returns ``(phi_r, phi_l, mode, done, scale, *state, *extra)``: the wheel speeds
    sent (rad/s), the regime's index, whether the goal is reached, the factor from
    simulated time to the law's clock, the new state.

    Attributes
    ----------
    kernel : callable
        A :func:`~posectl.kernels.jitable` function, importable by its module and name.
    state : tuple of float
        Each state variable's value at the start of a run.
    params : tuple of str
        Names of the per-robot parameters after the state, in call order.
    extra : int
        Outputs after the new state (the controller's trace columns).
    modes : tuple of str
        The regimes' names by index; ``translate`` and ``rotate`` count for the
        regime-switch metric, the ones in ``resting`` pause the stall clock.
    resting : tuple of str
        Regimes in which the progress check does not time a stall (turning on the spot).
    stopped : str
        The regime recorded in the last row of a run that did not reach its goal.
    """

    kernel: Callable[..., tuple[Any, ...]]
    state: tuple[float, ...]
    params: tuple[str, ...]
    extra: int
    modes: tuple[str, ...]
    resting: tuple[str, ...] = ("rotate",)
    stopped: str = "stop"
