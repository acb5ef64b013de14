"""A near-time-optimal pose controller for bounded wheel speeds.

Balkcom & Mason (2002), "Time optimal trajectories for bounded velocity differential
drive vehicles" (IJRR 21(3)): with both wheels bounded, |phi_r|, |phi_l| <= phi_max,
the fastest motions are made of turns on the spot, straight segments and turns about
a wheel. The same bound reads |v| + L |omega| <= R phi_max, so any motion that keeps
one wheel at the limit takes

    T = (path length + L * total rotation) / (R phi_max),

and among start-to-goal motions the straight line with a turn on the spot at each end
(rotate-translate-rotate at full wheel speed) has the shortest path and, unless the
two turns go opposite ways, the least rotation: it meets the bound
T_LB = (d + L |wrap(dtheta)|) / (R phi_max) exactly when they go the same way and is
within L * (the two turns' excess) of it otherwise. Balkcom & Mason's other optimal
families (turns about a wheel, zig-zags with several straight segments) win only for
goals within about 2L = 0.33 m of the start, where a turn costs as much as the move.

So this controller is :func:`~posectl.control.rtr.rtr_step` run at the limits of the
plant rather than at comfortable ones:

* every command saturates the wheel limit (|u| + |s| = phi_max) until the stopping
  profile takes over, and the profile is planned with the plant's own wheel
  acceleration (``accel_fraction`` of it; with none, as on the kinematic backend, the
  last step of each segment is the speed that lands on the goal in one period);
* translation starts as soon as the rest of the turn fits into one step at full speed,
  and the turn's remainder runs out while the robot already drives (blending);
* where the acceleration is limited, the first turn pivots about the inner wheel
  (Balkcom & Mason's turn about a wheel) instead of turning on the spot: the inner
  wheel never reverses, and the outer one is already at speed when the turn ends;
* the heading is held on the bearing deadbeat;
* the direction of travel is the one whose profiled plan is quicker.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .common import ControlSetup, gain, validate_gains
from .contract import floats_of
from .rtr import RtrController, plant_params

__all__ = ["FastestController", "FastestGains", "fastest_params", "fastest_warnings"]


@dataclass(frozen=True)
class FastestGains:
    """Gains of the near-time-optimal controller ([control.fastest])."""

    accel_fraction: float = gain(
        0.85,
        "",
        "fraction of the plant's wheel acceleration the stopping profiles plan with",
        minimum=0.0,
        exclusive=True,
        maximum=1.0,
    )

    def __post_init__(self) -> None:
        validate_gains(self)


def fastest_warnings(gains: FastestGains, setup: ControlSetup) -> list[str]:
    """Why ``gains`` may not work as meant on ``setup``, one sentence each."""
    out = []
    if gains.accel_fraction > 0.95 and np.isfinite(setup.wheel_accel_max_rad_s2):
        out.append(
            f"accel_fraction = {gains.accel_fraction:g}: planning with the plant's full wheel "
            "acceleration leaves no margin; stops overshoot when the plant falls short"
        )
    return out


def fastest_params(setup: ControlSetup, gains: FastestGains) -> tuple[float, ...]:
    """The values of :data:`~posectl.control.rtr.RTR_PARAMS` for ``setup`` and ``gains``:
    profiles at ``accel_fraction`` of the plant's wheel acceleration, deadbeat heading
    hold, translation once the rest of the turn fits into one step at full speed,
    blended, pivoting (the controller's and the sweep engine's one source)."""
    s = setup
    accel = s.wheel_accel_max_rad_s2 * gains.accel_fraction
    one_step_turn = s.wheel_speed_max_rad_s * s.dt_s * s.robot.wheel_radius / s.robot.half_track
    return (accel, 1.0 / s.dt_s, one_step_turn, 1.0, 1.0, *plant_params(s))


class FastestController(RtrController):
    """Rotate-translate-rotate at the plant's limits, blended (see the module docstring)."""

    name: str = "fastest"

    def __init__(self, setup: ControlSetup, gains: FastestGains | None = None) -> None:
        super().__init__(setup)
        self.fastest_gains = gains or FastestGains()
        self._params = fastest_params(setup, self.fastest_gains)
        self._floats = floats_of(self._params)
