"""Control steps per second and round trips per step of the CoppeliaSim backend against
the CoppeliaSim test double (posectl.testing.coppeliasim).

The test double runs in its own process (as CoppeliaSim does), so client and server
do not share an interpreter lock; ``--thread`` runs it in a thread of this process
instead. Two figures: the backend alone (command, step, localize: the remote calls
of one control step) and whole closed-loop runs (controller and trace included).
Both with the server's queue window of 2 ms, as CoppeliaSim's add-on reads its queue
(``_*wait*_`` repeated after every ``_*executed*_`` until the step advances), and, in
the same run for the ratio, with no window (one ``_*wait*_`` per step, the least any
server can do).

    .venv/bin/python benchmarks/coppeliasim_standin.py [--steps 2000] [--thread]

A third figure: how soon a pause is named, from the pause button (pressed in the
test double during a step) to posectl's line ``simulation paused in CoppeliaSim:
waiting for play``, over ``--pauses`` runs (test double in a thread, for its hook).

Not a test: the numbers depend on the machine. CoppeliaSim itself adds its own
step time (physics, rendering) on top of these round trips.
"""

from __future__ import annotations

import argparse
import logging
import statistics
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager

from posectl import load_config, run
from posectl.backends.coppeliasim import from_config
from posectl.config import Config
from posectl.testing.coppeliasim import Standin, free_port


@contextmanager
def standin(in_thread: bool, window_ms: float) -> Iterator[int]:
    """A test double of CoppeliaSim with a /Goal at (2 m, 1 m, 90°); yields its port."""
    if in_thread:
        from posectl.geometry import Pose

        with Standin(goal=Pose.from_deg(2, 1, 90), queue_window_s=window_ms / 1000) as server:
            yield server.port
        return
    port = free_port()
    process = subprocess.Popen(
        [sys.executable, "-m", "posectl.testing.coppeliasim", "--port", str(port),
         "--goal", "2,1,90", "--queue-window-ms", str(window_ms)],
        stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert process.stdout is not None
        process.stdout.readline()  # "listening on ..."
        yield port
    finally:
        process.terminate()
        process.wait(10)


def _config(port: int, goal_object: str = "/Goal") -> Config:
    return load_config(
        overrides={
            "run": {"backend": "coppeliasim"},
            "coppeliasim": {"host": "127.0.0.1", "port": port, "goal_object": goal_object},
        }
    )


def backend_alone(port: int, steps: int) -> tuple[float, dict[str, float]]:
    """(control steps per second, backend info) of command + step + localize."""
    backend = from_config(_config(port))
    with backend:
        backend.reset_pose(None)
        began = time.perf_counter()
        for i in range(steps):
            backend.localize_pose()
            backend.command_wheels(2.0 + 1e-3 * (i % 7), 2.0)
            backend.step()
        elapsed = time.perf_counter() - began
        info = backend.info()
    return steps / elapsed, info


def whole_runs(port: int, repeats: int) -> list[float]:
    """Control steps per second of whole runs to the /Goal (wall time of the loop)."""
    rates = []
    for _ in range(repeats):
        result = run(_config(port))
        assert result.reached, result.detail
        rates.append(result.steps / result.wall_time_s)
    return rates


def pause_latency(pauses: int) -> list[float]:
    """Seconds from a pause (pressed during the 10th step of a run) to the paused line."""
    return [_one_pause() for _ in range(pauses)]


def _one_pause() -> float:
    from posectl.backends.coppeliasim.backend import PAUSED_LINE
    from posectl.geometry import Pose

    pressed: list[float] = []
    said: list[float] = []
    with Standin(goal=Pose.from_deg(1, 0.5, 0)) as server:

        def hook(func: str) -> None:
            if func == "sim.step" and server.world.total_steps == 10 and not pressed:
                pressed.append(time.perf_counter())
                server.user_pause()

        class Said(logging.Handler):
            def emit(self, record: logging.LogRecord) -> None:
                if record.getMessage() == PAUSED_LINE and pressed and not said:
                    said.append(time.perf_counter())
                    server.user_resume()

        server.on_request = hook
        handler = Said(logging.WARNING)
        logger = logging.getLogger("posectl")
        logger.addHandler(handler)
        try:
            result = run(_config(server.port))
        finally:
            logger.removeHandler(handler)
    assert result.reached and said, result.detail
    return said[0] - pressed[0]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000, help="control steps of the first figure")
    parser.add_argument("--repeats", type=int, default=5, help="whole runs of the second figure")
    parser.add_argument("--thread", action="store_true", help="test double in this process")
    parser.add_argument("--pauses", type=int, default=5, help="runs of the pause figure")
    options = parser.parse_args()
    where = "a thread of this process" if options.thread else "its own process"
    print(f"CoppeliaSim test double in {where}, loopback TCP, dt 0.05 s")
    rates = {}
    for window_ms in (2.0, 0.0):
        with standin(options.thread, window_ms) as port:
            rate, info = backend_alone(port, options.steps)
            runs = whole_runs(port, options.repeats)
        rates[window_ms] = rate
        trips = float(info["round_trips_per_step"])
        print(f"queue window {window_ms:g} ms:")
        print(f"  backend alone: {rate:6.0f} control steps/s; per step {trips:.2f} round trips "
              f"= {info['requests_per_step']:.2f} requests + {info['waits_per_step']:.2f} "
              f"_*executed*_ answers to _*wait*_ ({1e6 / (rate * trips):.0f} µs each)")  # fmt: skip
        print(f"  whole runs:    {statistics.median(runs):6.0f} control steps/s "
              f"(median of {len(runs)}; {min(runs):.0f}-{max(runs):.0f})")  # fmt: skip
    print(
        f"the 2 ms window costs {rates[0.0] / rates[2.0]:.2f}x in control steps/s; "
        f"simulated time still runs {rates[2.0] * 0.05:.0f}x faster than real time"
    )
    if options.pauses:
        latencies = pause_latency(options.pauses)
        print(f"pause named {1000 * statistics.median(latencies):.1f} ms after the pause button "
              f"(median of {len(latencies)}; max {1000 * max(latencies):.1f} ms)")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
