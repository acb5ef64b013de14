"""``posectl bench`` on the kinematic backend against a one-point ``posectl sweep`` over
the same cases, both as whole commands, in one run.

    .venv/bin/python benchmarks/bench_vs_sweep.py [--suite random:2000:0] [--repeats 2]

Runs ``posectl bench --backend kinematic --suite SUITE --jobs 1 --no-plots`` and
``posectl sweep --backend kinematic --suite SUITE --grid k1=K:K:1 --jobs 1 --no-plots``
(K the default k1: the same configuration), alternately, ``--repeats`` times each after
one warm-up of each (numba's cache filled), and prints the best wall time and CPU time
(user + system of the command's processes) of each and their ratio bench / sweep.

    .venv/bin/python benchmarks/bench_vs_sweep.py --mujoco [--suite random:128:1]

The same for a MuJoCo sweep as a whole command: ``posectl sweep --backend mujoco
--suite SUITE --grid k1=0.5:0.9:2 --jobs 1 --no-plots`` with its default engine
(``mujoco-batch``) against the same sweep with ``--engine runs`` (the target: at least
3x), medians of ``--repeats`` (default 3 here) after no warm-up (MuJoCo compiles
nothing ahead).
"""

from __future__ import annotations

import argparse
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from posectl import Config


def _children_cpu_s() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def timed(command: list[str]) -> tuple[float, float]:
    """(wall s, CPU s) of one command."""
    cpu, wall = _children_cpu_s(), time.perf_counter()
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - wall, _children_cpu_s() - cpu


def mujoco_engines(posectl: str, suite: str, repeats: int) -> None:
    """A MuJoCo sweep, whole commands: the batch engine against ``--engine runs``."""
    common = ["sweep", "--backend", "mujoco", "--suite", suite, "--grid", "k1=0.5:0.9:2",
              "--jobs", "1", "--no-plots", "-q"]  # fmt: skip
    commands = {"mujoco-batch": [posectl, *common], "runs": [posectl, *common, "--engine", "runs"]}
    taken: dict[str, list[tuple[float, float]]] = {name: [] for name in commands}
    with tempfile.TemporaryDirectory() as folder:
        for repeat in range(repeats):
            for name, command in commands.items():
                taken[name].append(
                    timed([*command, "--out", str(Path(folder) / f"{name}-{repeat}")])
                )
    print(f"# MuJoCo sweep, {suite} x 2 gains, --jobs 1 --no-plots (medians of {repeats})")
    middle = {name: tuple(map(statistics.median, zip(*runs, strict=True)))
              for name, runs in taken.items()}  # fmt: skip
    for name, runs in taken.items():
        walls = ", ".join(f"{w:.2f}" for w, _ in runs)
        cpus = ", ".join(f"{c:.2f}" for _, c in runs)
        print(f"--engine {name:12s}: wall {middle[name][0]:6.2f} s ({walls}), "
              f"CPU {middle[name][1]:6.2f} s ({cpus})")  # fmt: skip
    ratios = [r[1] / b[1] for r, b in zip(taken["runs"], taken["mujoco-batch"], strict=True)]
    print(f"runs / mujoco-batch: wall {middle['runs'][0] / middle['mujoco-batch'][0]:.2f}, "
          f"CPU {middle['runs'][1] / middle['mujoco-batch'][1]:.2f} (per round: "
          + ", ".join(f"{r:.2f}" for r in ratios) + ")")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--suite", default=None)
    parser.add_argument("--repeats", type=int, default=None)
    mujoco = "a MuJoCo sweep, --engine mujoco-batch against --engine runs"
    parser.add_argument("--mujoco", action="store_true", help=mujoco)
    args = parser.parse_args()
    posectl = str(Path(sys.executable).with_name("posectl"))
    if args.mujoco:
        mujoco_engines(posectl, args.suite or "random:128:1", args.repeats or 3)
        return
    args.suite, args.repeats = args.suite or "random:2000:0", args.repeats or 2
    k1 = Config().control.k1
    common = ["--backend", "kinematic", "--suite", args.suite, "--jobs", "1", "--no-plots", "-q"]
    commands = {
        "bench": [posectl, "bench", *common],
        "sweep": [posectl, "sweep", *common, "--grid", f"k1={k1:g}:{k1:g}:1"],
    }
    best: dict[str, tuple[float, float]] = {}
    with tempfile.TemporaryDirectory() as folder:
        for repeat in range(args.repeats + 1):
            for name, command in commands.items():
                wall, cpu = timed([*command, "--out", str(Path(folder) / f"{name}-{repeat}")])
                if repeat == 0:
                    continue  # the warm-up: numba compiles (or loads) the executor
                old = best.get(name, (float("inf"), float("inf")))
                best[name] = (min(old[0], wall), min(old[1], cpu))
    print(f"# {args.suite}, kinematic, --jobs 1 --no-plots (best of {args.repeats})")
    for name, (wall, cpu) in best.items():
        print(f"posectl {name}: wall {wall:6.2f} s, CPU {cpu:6.2f} s")
    wall_ratio = best["bench"][0] / best["sweep"][0]
    cpu_ratio = best["bench"][1] / best["sweep"][1]
    print(f"bench / sweep: wall {wall_ratio:.2f}, CPU {cpu_ratio:.2f}")


if __name__ == "__main__":
    main()
