"""Real-time factor of the MuJoCo backend: simulated seconds per wall second, one core.

Usage::

    .venv/bin/python benchmarks/mujoco_rtf.py [--repeat 5] [--sim-time 30]

Three figures, each the best of ``--repeat`` runs (the least disturbed by the rest of the
machine), with the median beside it:

* closed loop: ``posectl.run`` on MuJoCo for ``--sim-time`` simulated seconds (a goal
  too far to reach in that time, so the run is cut by the time limit): physics,
  controller and trace, what ``posectl run`` does apart from writing files;
* plant only: the MuJoCo backend stepped with the same number of control periods and a
  fixed wheel command, no controller;
* kinematic: the same closed loop on the kinematic backend, and the ratio of the two.

The process is pinned to one CPU so that the figure is a one-core figure.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from collections.abc import Callable

from posectl.backends.mujoco import from_config
from posectl.config import Config, load_config
from posectl.geometry import Pose
from posectl.jobs import run

GOAL = [24.0, -12.0, -90.0]
"""27 m away to the right: the robot turns towards it, speeds up and drives, slowing as
it closes in, and the time limit ends the run a few decimetres short (at 30 s)."""


def pin_to_one_core() -> int:
    """Restrict this process to the first CPU it may use; return that CPU's number."""
    cpu = min(os.sched_getaffinity(0))
    os.sched_setaffinity(0, {cpu})
    return cpu


def timed(job: Callable[[], float], repeat: int) -> tuple[float, float]:
    """(best, median) of simulated seconds per wall second over ``repeat`` runs of ``job``,
    which returns the simulated seconds it covered."""
    factors = []
    for _ in range(repeat):
        start = time.perf_counter()
        simulated = job()
        factors.append(simulated / (time.perf_counter() - start))
    return max(factors), statistics.median(factors)


def closed_loop(backend: str, sim_time: float) -> Callable[[], float]:
    config = load_config(
        overrides={"run": {"backend": backend, "goal": GOAL, "time_limit": sim_time}}
    )

    def job() -> float:
        result = run(config)
        if result.reason != "timeout":
            raise RuntimeError(f"expected the time limit to end the run, got {result.reason}")
        return result.time_s

    return job


def plant_only(sim_time: float) -> Callable[[], float]:
    backend = from_config(Config())
    steps = round(sim_time / backend.dt)

    def job() -> float:
        backend.reset_pose(Pose(0.0, 0.0, 0.0))
        backend.command_wheels(8.0, 6.0)
        for _ in range(steps):
            backend.step()
            backend.localize_pose()
            backend.extra_values()
        return backend.time

    return job


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5, help="runs per figure (best is kept)")
    parser.add_argument("--sim-time", type=float, default=30.0, help="simulated seconds per run")
    args = parser.parse_args()
    cpu = pin_to_one_core()
    closed_loop("mujoco", args.sim_time)()  # warm up: imports, first model load
    mujoco_best, mujoco_median = timed(closed_loop("mujoco", args.sim_time), args.repeat)
    plant_best, plant_median = timed(plant_only(args.sim_time), args.repeat)
    kinematic_best, kinematic_median = timed(closed_loop("kinematic", args.sim_time), args.repeat)
    print(f"one core (CPU {cpu}), {args.sim_time:g} s simulated per run, best of {args.repeat}")
    print(f"  mujoco closed loop   {mujoco_best:8.0f} x real time (median {mujoco_median:.0f})")
    print(f"  mujoco plant only    {plant_best:8.0f} x real time (median {plant_median:.0f})")
    print(
        f"  kinematic closed loop {kinematic_best:7.0f} x real time (median {kinematic_median:.0f})"
    )
    print(f"  kinematic / mujoco   {kinematic_best / mujoco_best:8.1f}")


if __name__ == "__main__":
    main()
