"""CoppeliaSim's releases as the ZMQ remote API server add-on behaves in each, and the
one-line warnings for those with a defect that a pose-control run meets.

Read from CoppeliaRobotics/zmqRemoteApi, ``addOns/ZMQ remote API server.lua`` (before
4.6.0-rev10: ``simAddOnZMQ remote API server.lua``), at the tags
``coppeliasim-v4.6.0-rev0`` to ``coppeliasim-v4.10.0-rev0`` and HEAD.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["SUPPORTED", "Version"]

SUPPORTED = "4.6.0 to 4.10 (ZMQ remote API protocol 2); 4.7.0 or later recommended"

STEP_COUNT_FIXED = 4_060_010
"""4.6.0-rev10 rewrote ``sim.step``: before, it waited until the step count reached the
client's own count (``desiredStep + 1``), which the stop button does not reset, and the
``timeout`` a client sends was ignored (a vanished client held its stepping level 600 s)."""

NEWER_THAN_TESTED = 4_110_000
"""The first release after those whose add-on posectl was checked against (4.10). From
4.8 the ``sim`` functions posectl needs for parameters and model properties sit in the
add-on's deprecated block, and coppeliaSimLib's master registers the old API as
``sim1.*`` (the add-on's master already accepts ``require('sim-2')``): a later
release may list them no more."""

PAUSE_ANSWERED = 4_070_000
"""4.7.0-rev0 added ``sysCall_suspended``: before, the add-on read no request while the
simulation was paused."""


@dataclass(frozen=True, order=True)
class Version:
    """A CoppeliaSim release as ``sim.intparam_program_full_version`` gives it.

    Attributes
    ----------
    full : int
        major·10⁶ + minor·10⁴ + patch·100 + revision (4060005 is 4.6.0-rev5).
    """

    full: int

    @property
    def revision(self) -> int:
        return self.full % 100

    def __str__(self) -> str:
        f = self.full
        return f"{f // 1_000_000}.{f // 10_000 % 100}.{f // 100 % 100}-rev{self.revision}"

    @property
    def stop_button_hangs_step(self) -> bool:
        """True before 4.6.0-rev10: a ``sim.step`` across the stop button never returns."""
        return self.full < STEP_COUNT_FIXED

    @property
    def answers_while_paused(self) -> bool:
        """False for 4.6: no reply at all while the simulation is paused."""
        return self.full >= PAUSE_ANSWERED

    @property
    def newer_than_tested(self) -> bool:
        """True after 4.10, the newest release posectl was checked against."""
        return self.full >= NEWER_THAN_TESTED

    def warnings(self, call_timeout_s: float = 10.0) -> list[str]:
        """One line for each known defect of this release that a run meets."""
        found = []
        if self.newer_than_tested:
            found.append(
                f"newer than 4.10, untested: posectl was checked against {SUPPORTED}; a "
                "function it needs may be gone (the message then names it)"
            )
        if self.full < 4_060_000:
            found.append(
                "older than 4.6.0, which posectl does not support (ZMQ remote API protocol 2 "
                "needs 4.6.0 or later)"
            )
        elif self.full < STEP_COUNT_FIXED:
            found.append(
                "pressing stop during a run hangs posectl's step (this release's sim.step then "
                f"waits for the old step count) until the call timeout ({call_timeout_s:g} s) "
                "ends it, and a client that vanished holds the simulation for 10 min; upgrade "
                "to 4.6.0-rev10 or later, best 4.7+"
            )
        if 4_060_000 <= self.full < PAUSE_ANSWERED:
            found.append(
                "it answers nothing while the simulation is paused, so a pause longer than the "
                f"call timeout ({call_timeout_s:g} s) ends the run as a lost connection; 4.7.0 "
                "or later holds the run while paused"
            )
        return found
