"""Robot-steps per second of ``run_batch`` (N robots at once) next to the single-robot loop.

Usage::

    .venv/bin/python benchmarks/batch_throughput.py [--robots 10000] [--singles 20]

The lecture controller on the kinematic backend, seeded random start/goal pairs (the
same for every figure), each formulation: one ``run_batch`` of ``--robots`` robots, and
``--singles`` single runs (``posectl.run``, N = 1 of the same code) of the first pairs.
A robot-step is one control step of one robot still running (robots that have ended
are masked, not counted). CPU time of this process, pinned to one core; best of
``--repeat``.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
from numpy.typing import NDArray

from posectl import load_config, run_batch
from posectl.backends.kinematic import KinematicBackend
from posectl.geometry import Pose
from posectl.jobs import make_controller, make_progress
from posectl.loop import drive


def pairs(n: int, seed: int = 2026) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``n`` seeded (start, goal) pairs within 3 m of the origin, (N, 3) arrays."""
    rng = np.random.default_rng(seed)

    def poses() -> NDArray[np.float64]:
        return np.column_stack(
            [rng.uniform(-3, 3, n), rng.uniform(-3, 3, n), rng.uniform(-np.pi, np.pi, n)]
        )

    return poses(), poses()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", type=int, default=10000)
    parser.add_argument("--singles", type=int, default=20)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    cpu = min(os.sched_getaffinity(0))
    os.sched_setaffinity(0, {cpu})
    starts, goals = pairs(args.robots)
    print(f"one core (CPU {cpu}), NumPy {np.__version__}, {args.robots} robots per batch, "
          f"{args.singles} single runs, best of {args.repeat} (CPU time)")  # fmt: skip
    for formulation in ("pinv", "ik"):
        config = load_config(overrides={
            "run": {"backend": "kinematic", "time_limit": 20.0},
            "control": {"formulation": formulation},
        })  # fmt: skip
        batch_rate = 0.0
        for _ in range(args.repeat):
            began = time.process_time()
            batch = run_batch(config, starts, goals)
            batch_rate = max(batch_rate, batch.steps.sum() / (time.process_time() - began))
        backend = KinematicBackend(config.robot.description(), dt=config.kinematic.dt)
        controller = make_controller(config, backend.robot)
        single_rate = 0.0
        for _ in range(args.repeat):
            began, steps = time.process_time(), 0
            for index in range(args.singles):
                steps += drive(
                    backend, controller, Pose.from_row(goals[index]),
                    start=Pose.from_row(starts[index]), time_limit=config.run.time_limit,
                    progress=make_progress(config),
                ).steps  # fmt: skip
            single_rate = max(single_rate, steps / (time.process_time() - began))
        reached = float(np.mean(batch.reached))
        print(f"  {formulation:4s} run_batch N={args.robots}: "
              f"{batch_rate / 1e6:5.2f} M robot-steps/s ({reached:.1%} reached)   "
              f"single loop: {single_rate / 1e3:6.1f} k robot-steps/s   "
              f"batch / single = {batch_rate / single_rate:.0f}")  # fmt: skip


if __name__ == "__main__":
    main()
