"""Controller step time for each formulation of the velocity generator, N robots at once.

Times :meth:`posectl.control.lecture.LectureController.step` (pose error, regime,
law, generator, normalization) on a fixed seeded set of poses and goals, half of
them inside the tolerance (rotate regime), for ``pinv`` (formulation 1, the 3x2
pseudo-inverse in closed form) and ``ik`` (formulation 2, (v, omega) then inverse
kinematics), one robot per call (N = 1) and all of them in one call.

    .venv/bin/python benchmarks/controller_step.py [--robots 10000] [--repeats 7]

Prints the best of ``--repeats`` timings (CPU time of this process) in microseconds per
robot-step.
"""

from __future__ import annotations

import argparse
import math
import platform
import time

import numpy as np
from numpy.typing import NDArray

from posectl import load_config
from posectl.control.contract import Controller
from posectl.control.lecture import FORMULATIONS
from posectl.jobs import make_controller


def poses(count: int, seed: int = 0) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``count`` (pose, goal) pairs as (N, 3) arrays; every other one within 1 cm of its
    goal."""
    rng = np.random.default_rng(seed)
    goals = np.column_stack(
        [rng.uniform(-5.0, 5.0, count), rng.uniform(-5.0, 5.0, count),
         rng.uniform(-math.pi, math.pi, count)]
    )  # fmt: skip
    offset = np.where(np.arange(count) % 2 == 1, 0.01, 4.0)[:, None]
    at = goals.copy()
    at[:, :2] += rng.uniform(-1.0, 1.0, (count, 2)) * offset
    at[:, 2] = rng.uniform(-math.pi, math.pi, count)
    return at, goals


def time_per_robot_step_us(
    controller: Controller,
    at: NDArray[np.float64],
    goals: NDArray[np.float64],
    batch: int,
    repeats: int,
) -> float:
    """Best over ``repeats`` of the mean CPU time of one robot's step, microseconds,
    stepping ``batch`` robots per call."""
    best = math.inf
    chunks = [(at[i : i + batch], goals[i : i + batch]) for i in range(0, len(at), batch)]
    for _ in range(repeats):
        controller.reset(chunks[0][1])  # once, as in a run (the regime state carries over)
        start = time.process_time()
        for pose, goal in chunks:
            controller.step(pose, goal)
        best = min(best, (time.process_time() - start) / len(at))
    return best * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", type=int, default=10000)
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    at, goals = poses(args.robots)
    print(f"# controller step time (Python {platform.python_version()}, {platform.machine()}, "
          f"NumPy {np.__version__}; best of {args.repeats}, {args.robots} robots)")  # fmt: skip
    for formulation in FORMULATIONS:
        config = load_config(overrides={"control": {"formulation": formulation}})
        controller = make_controller(config, config.robot.description())
        single = time_per_robot_step_us(controller, at[:2000], goals[:2000], 1, args.repeats)
        batch = time_per_robot_step_us(controller, at, goals, len(at), args.repeats)
        print(f"{formulation:5s} N=1 {single:8.2f} µs/robot-step   "
              f"N={len(at)} {batch:8.4f} µs/robot-step ({single / batch:.0f}x)")  # fmt: skip


if __name__ == "__main__":
    main()
