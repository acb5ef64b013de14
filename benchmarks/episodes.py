"""Episodes per second, control steps per second and real-time factor of a backend.

Runs a suite's cases one after the other in this process through
:func:`posectl.jobs.run` (the same path as ``posectl run``, on any backend), and
divides: episodes / wall time, control steps / wall time, and simulated time /
wall time (the real-time factor).

    .venv/bin/python benchmarks/episodes.py [--backend kinematic] [--suite random:50:0]
        [--formulation pinv] [--repeats 3]

The best of ``--repeats`` passes is printed.
"""

from __future__ import annotations

import argparse
import math
import platform
import time

from posectl import load_config, run
from posectl.bench import resolve_suite
from posectl.evaluate.runs import case_config


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--backend", default="kinematic")
    parser.add_argument("--suite", default="random:50:0")
    parser.add_argument("--formulation", default="pinv")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    base = load_config(
        overrides={"run": {"backend": args.backend}, "control": {"formulation": args.formulation}}
    )
    suite = resolve_suite(args.suite)
    best = math.inf
    steps = 0
    simulated = 0.0
    for _ in range(args.repeats):
        steps, simulated = 0, 0.0
        start = time.perf_counter()
        for case in suite.cases:
            result = run(case_config(base, case))
            steps += result.steps
            simulated += result.time_s
        best = min(best, time.perf_counter() - start)
    episodes = len(suite.cases)
    print(f"# {args.backend}, formulation {args.formulation}, suite {suite.name} "
          f"(Python {platform.python_version()}; best of {args.repeats})")  # fmt: skip
    print(f"episodes/s      {episodes / best:9.1f}   ({episodes} episodes in {best:.2f} s)")
    print(f"control steps/s {steps / best:9.0f}   ({steps} steps)")
    print(f"real-time factor {simulated / best:8.0f}   ({simulated:.0f} s simulated)")


if __name__ == "__main__":
    main()
