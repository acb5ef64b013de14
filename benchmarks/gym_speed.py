"""Env-steps per second of posectl.gym: the vector env against the single env, in one run.

Usage::

    .venv/bin/python benchmarks/gym_speed.py [--robots 4096] [--mujoco-robots 64]

* kinematic: ``PoseControlVectorEnv`` of ``--robots`` robots stepped with seeded random
  actions (episodes end and restart on their own, NEXT_STEP autoreset), against the
  single ``PoseControlEnv`` (``gym.make``, with its checkers) stepped the same way. CPU
  time of this process pinned to one core: what the machine's other load does not
  change.
* mujoco: the vector env of ``--mujoco-robots`` robots (MuJoCo's packed groups, on the
  machine's threads) against the single env; wall time (the threads are the point) and
  this process's CPU time.

An env-step is one robot advanced one control period. Best of ``--repeat``.
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Callable

import gymnasium as gym
import numpy as np

import posectl.gym
from posectl.gym import ENV_ID


def best(measure: Callable[[], tuple[float, float]], repeat: int) -> tuple[float, float]:
    """The fastest of ``repeat`` measurements (wall s, CPU s) per env-step."""
    runs = [measure() for _ in range(repeat)]
    return min(r[0] for r in runs), min(r[1] for r in runs)


def vector(backend: str, robots: int, steps: int) -> Callable[[], tuple[float, float]]:
    envs = posectl.gym.PoseControlVectorEnv(robots, backend=backend)
    envs.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-1, 1, (steps, robots, 2))
    envs.step(actions[0])  # the first step builds what is built once

    def measure() -> tuple[float, float]:
        wall, cpu = time.perf_counter(), time.process_time()
        for action in actions:
            envs.step(action)
        return ((time.perf_counter() - wall) / (steps * robots),
                (time.process_time() - cpu) / (steps * robots))  # fmt: skip

    return measure


def single(backend: str, steps: int) -> Callable[[], tuple[float, float]]:
    env = gym.make(ENV_ID, backend=backend)
    env.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-1, 1, (steps, 2))

    def measure() -> tuple[float, float]:
        wall, cpu = time.perf_counter(), time.process_time()
        for action in actions:
            _, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                env.reset()
        return (time.perf_counter() - wall) / steps, (time.process_time() - cpu) / steps

    return measure


def main() -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--robots", type=int, default=4096)
    parser.add_argument("--mujoco-robots", type=int, default=64)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    print(f"load average before: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")

    cores = os.sched_getaffinity(0)
    os.sched_setaffinity(0, {min(cores)})
    _, kin_vector = best(vector("kinematic", args.robots, 200), args.repeat)
    _, kin_single = best(single("kinematic", 2000), args.repeat)
    print("kinematic, CPU time on one core:")
    print(f"  vector env, {args.robots} robots: {1 / kin_vector / 1e6:6.2f} M env-steps/s")
    print(f"  single env:                  {1 / kin_single / 1e3:6.1f} k env-steps/s "
          f"({kin_single / kin_vector:.0f}x fewer)")  # fmt: skip

    os.sched_setaffinity(0, cores)
    mj_vector = best(vector("mujoco", args.mujoco_robots, 20), args.repeat)
    mj_single = best(single("mujoco", 200), args.repeat)
    print(f"mujoco ({len(cores)} cores):")
    print(f"  vector env, {args.mujoco_robots} robots: {1 / mj_vector[0]:8.0f} env-steps/s wall, "
          f"{1 / mj_vector[1]:8.0f} per CPU s")  # fmt: skip
    print(f"  single env:                {1 / mj_single[0]:8.0f} env-steps/s wall, "
          f"{1 / mj_single[1]:8.0f} per CPU s")  # fmt: skip
    print(f"  vector / single: {mj_single[0] / mj_vector[0]:.2f}x wall, "
          f"{mj_single[1] / mj_vector[1]:.2f}x per CPU s")  # fmt: skip
    print(f"load average after: {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
