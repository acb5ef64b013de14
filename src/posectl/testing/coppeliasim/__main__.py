"""The test double's command line: ``python -m posectl.testing.coppeliasim``."""

from __future__ import annotations

import argparse
import signal
import sys
import time
from types import FrameType

from ...geometry import Pose
from .constants import DEFAULT_VERSION
from .server import Standin


def main(argv: list[str] | None = None) -> int:
    """Serve a stand-in CoppeliaSim until interrupted (for manual sessions and benchmarks)."""
    parser = argparse.ArgumentParser(
        prog="python -m posectl.testing.coppeliasim", description=main.__doc__
    )
    parser.add_argument("--port", type=int, default=23000, help="TCP port (0: a free one)")
    parser.add_argument("--protocol", type=int, choices=(1, 2), default=2)
    parser.add_argument("--no-robot", action="store_true", help="start with an empty scene")
    parser.add_argument("--legacy-names", action="store_true", help="pre-4.3 P3DX names")
    parser.add_argument("--running", action="store_true", help="simulation already running")
    parser.add_argument("--paused", action="store_true", help="simulation running and paused")
    parser.add_argument("--goal", metavar="X,Y,YAW_DEG", help="put a /Goal dummy there")
    parser.add_argument("--die-after-steps", type=int, metavar="N", help="vanish after N steps")
    parser.add_argument(
        "--user-stop-after-steps", type=int, metavar="N", help="press stop after N steps"
    )
    parser.add_argument(
        "--coppeliasim-version", type=int, default=DEFAULT_VERSION, metavar="FULL",
        help="the release to behave as, e.g. 4060005 for 4.6.0-rev5 (default %(default)s)",
    )  # fmt: skip
    parser.add_argument(
        "--queue-window-ms", type=float, default=2.0, metavar="MS",
        help="how long the add-on reads its queue per step (default 2 ms, as CoppeliaSim's)",
    )  # fmt: skip
    parser.add_argument(
        "--refuse", action="append", default=[], metavar="NAME",
        help="answer sim.NAME with an error (repeatable), e.g. addDrawingObjectItem",
    )  # fmt: skip
    options = parser.parse_args(argv)
    goal = Pose.from_deg(*map(float, options.goal.split(","))) if options.goal else None
    standin = Standin(
        port=options.port, protocol=options.protocol, robot=not options.no_robot,
        legacy_names=options.legacy_names, goal=goal, running=options.running,
        paused=options.paused,
        die_after_steps=options.die_after_steps,
        user_stop_after_steps=options.user_stop_after_steps,
        version=options.coppeliasim_version, queue_window_s=options.queue_window_ms / 1000.0,
        refuse=options.refuse,
    ).start()  # fmt: skip
    print(f"stand-in CoppeliaSim listening on {standin.endpoint}", flush=True)

    def _terminate(signum: int, frame: FrameType | None) -> None:
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, _terminate)
    try:
        while standin.alive:
            time.sleep(0.2)
    except KeyboardInterrupt:
        pass
    finally:
        standin.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
