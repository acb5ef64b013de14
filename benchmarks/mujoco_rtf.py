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

With ``--parent DIR`` (a checkout of another commit, e.g. ``git worktree add /tmp/parent
883680f``) it also measures that commit's closed loop, in the same run: child processes
alternate between this tree's ``src`` and ``DIR/src`` on ``PYTHONPATH``, and the ratio of
the best figures is printed (the figure the issue holds to at least 95 %).

With ``--instructions`` it counts instead the instructions of one closed-loop run under
valgrind's callgrind (this tree's, and the parent's with ``--parent``): a figure the
machine's load does not move, where the clocks of a shared 2-core VM spread by tens of
percent between runs.

The process is pinned to one CPU so that the figure is a one-core figure.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from posectl.config import Config, load_config
from posectl.geometry import Pose

try:
    from posectl.jobs import run
except ImportError:  # a parent commit measured with --parent: posectl.run was the module
    from posectl.run import run  # type: ignore[no-redef, import-not-found]

GOAL = [24.0, -12.0, -90.0]
"""27 m away to the right: the robot turns towards it, speeds up and drives, slowing as
it closes in, and the time limit ends the run a few decimetres short (at 30 s)."""


def pin_to_one_core() -> int:
    """Restrict this process to the first CPU it may use; return that CPU's number."""
    cpu = min(os.sched_getaffinity(0))
    os.sched_setaffinity(0, {cpu})
    return cpu


def timed(
    job: Callable[[], float], repeat: int, clock: Callable[[], float] = time.perf_counter
) -> tuple[float, float]:
    """(best, median) of simulated seconds per second of ``clock`` (the wall clock, or
    this process's CPU time) over ``repeat`` runs of ``job``, which returns the
    simulated seconds it covered."""
    factors = []
    for _ in range(repeat):
        start = clock()
        simulated = job()
        factors.append(simulated / (clock() - start))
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
    from posectl.backends.mujoco import from_config

    backend = from_config(Config())
    steps = round(sim_time / backend.dt)

    def job() -> float:
        backend.reset(Pose(0.0, 0.0, 0.0).as_row())
        backend.command(np.array([[8.0, 6.0]]))
        for _ in range(steps):
            backend.step()
            backend.localize()
            backend.extras()
        return backend.time

    return job


def against_parent(parent: Path, sim_time: float, repeat: int) -> None:
    """The closed loop of this tree and of ``parent``, alternating child processes."""
    here = Path(__file__).resolve().parents[1] / "src"
    best = {(label, clock): 0.0 for label in ("this", "parent") for clock in ("wall", "cpu")}
    for _ in range(repeat):
        for label, src in (("this", here), ("parent", parent.resolve() / "src")):
            env = {**os.environ, "PYTHONPATH": str(src)}
            command = [sys.executable, __file__, "--closed-loop-only", "--sim-time", str(sim_time)]
            out = subprocess.run(command, env=env, check=True, capture_output=True, text=True)
            figures = json.loads(out.stdout)
            for clock in ("wall", "cpu"):
                best[label, clock] = max(best[label, clock], float(figures[clock]))
    for clock, unit in (("wall", "real time"), ("cpu", "CPU time")):
        mine, theirs = best["this", clock], best["parent", clock]
        print(
            f"  mujoco closed loop, this tree {mine:6.0f} x {unit}, parent {theirs:.0f} x "
            f"({parent}): {mine / theirs:.1%} of the parent"
        )


def instructions(src: Path, sim_time: float, runs: int) -> int:
    """Instructions (valgrind's callgrind) of a child process on ``src`` that imports
    posectl and makes ``runs`` closed-loop runs."""
    env = {**os.environ, "PYTHONPATH": str(src)}
    command = ["valgrind", "--tool=callgrind", "--callgrind-out-file=/dev/null", sys.executable,
               __file__, "--runs-only", str(runs), "--sim-time", str(sim_time)]  # fmt: skip
    out = subprocess.run(command, env=env, check=True, capture_output=True, text=True)
    counted = [line for line in out.stderr.splitlines() if "Collected :" in line]
    return int(counted[-1].split(":")[-1])


def instructions_against_parent(parent: Path | None, sim_time: float) -> None:
    """Instructions per closed-loop run (the difference of 3 runs and 1, so that imports
    and the first model load drop out), of this tree and of ``parent``: a count that the
    machine's load does not change, unlike the clocks (a few minutes under valgrind)."""
    here = Path(__file__).resolve().parents[1] / "src"
    trees = [("this tree", here)] + ([] if parent is None else [("parent", parent / "src")])
    per_run = {}
    for label, src in trees:
        per_run[label] = (instructions(src, sim_time, 3) - instructions(src, sim_time, 1)) / 2
        print(f"  instructions per {sim_time:g} s run, {label}: {per_run[label] / 1e6:.0f} M "
              f"({per_run[label] / sim_time / 1e6:.1f} M per simulated second)")  # fmt: skip
    if parent is not None:
        ratio = per_run["parent"] / per_run["this tree"]
        print(f"  the parent's instructions / this tree's: {ratio:.1%}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5, help="runs per figure (best is kept)")
    parser.add_argument("--sim-time", type=float, default=30.0, help="simulated seconds per run")
    parser.add_argument("--parent", type=Path, default=None,
                        help="a checkout of the commit to compare with (its src/)")  # fmt: skip
    parser.add_argument("--instructions", action="store_true",
                        help="count instructions under valgrind instead of timing")  # fmt: skip
    parser.add_argument("--closed-loop-only", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--runs-only", type=int, default=0, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.runs_only:  # a child of --instructions: the runs, nothing printed
        for _ in range(args.runs_only):
            closed_loop("mujoco", args.sim_time)()
        return
    if args.instructions:
        print(f"valgrind --tool=callgrind, {args.sim_time:g} s simulated per run")
        instructions_against_parent(args.parent, args.sim_time)
        return
    cpu = pin_to_one_core()
    if args.closed_loop_only:  # a child of --parent: one figure, as JSON
        closed_loop("mujoco", args.sim_time)()
        job = closed_loop("mujoco", args.sim_time)
        wall, cpu_time = timed(job, 3)[0], timed(job, 3, time.process_time)[0]
        print(json.dumps({"wall": wall, "cpu": cpu_time}))
        return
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
    if args.parent is not None:
        against_parent(args.parent, args.sim_time, args.repeat)


if __name__ == "__main__":
    main()
