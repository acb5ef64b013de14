"""Drawing ``plot.png``: wall and CPU seconds of :func:`posectl.views.plot.plot_run` on
one recorded run, one core.

Usage::

    .venv/bin/python benchmarks/plot_draw.py [--run RUN_DIR] [--repeat 2] [--parent DIR]

The run is ``RUN_DIR`` (a ``posectl run`` folder), or without it a kinematic run of the
default goal recorded into a temporary folder first. Two figures: the first draw in a
fresh process (what ``posectl run`` and ``posectl plot`` pay: it parses the mathtext
and loads the fonts too) and the median of ``--repeat`` draws after it.

With ``--parent DIR`` (a checkout of another commit, e.g. ``git worktree add /tmp/parent
e20a56e``) child processes alternate between this tree's ``src`` and ``DIR/src`` on
``PYTHONPATH``, each drawing the same run, and the ratio of the medians is printed.
The machine's load average is printed beside the figures.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def pin_to_one_core() -> int:
    """Restrict this process to the first CPU it may use; return that CPU's number."""
    cpu = min(os.sched_getaffinity(0))
    os.sched_setaffinity(0, {cpu})
    return cpu


def draws(run_dir: Path, repeat: int) -> dict[str, float]:
    """The first draw and the median of ``repeat`` more, wall and CPU seconds."""
    from posectl.record.files import load_run
    from posectl.views.plot import plot_run

    saved = load_run(run_dir)
    walls, cpus = [], []
    with tempfile.TemporaryDirectory() as scratch:
        target = Path(scratch) / "plot.png"
        for _ in range(repeat + 1):
            wall, cpu = time.perf_counter(), time.process_time()
            plot_run(saved.trace, saved.summary, target)
            walls.append(time.perf_counter() - wall)
            cpus.append(time.process_time() - cpu)
    return {
        "first_wall": walls[0],
        "first_cpu": cpus[0],
        "wall": statistics.median(walls[1:]),
        "cpu": statistics.median(cpus[1:]),
    }


def child(src: Path, run_dir: Path, repeat: int) -> dict[str, float]:
    """:func:`draws` in a fresh process importing posectl from ``src``."""
    env = {**os.environ, "PYTHONPATH": str(src)}
    command = [sys.executable, __file__, "--child", "--run", str(run_dir), "--repeat", str(repeat)]
    out = subprocess.run(command, env=env, check=True, capture_output=True, text=True)
    figures: dict[str, float] = json.loads(out.stdout)
    return figures


def record_run(folder: Path) -> Path:
    """A kinematic run of the default goal, recorded into ``folder``."""
    command = [sys.executable, "-c", "from posectl._entry import main; main()", "run",
               "--backend", "kinematic", "--out", str(folder)]  # fmt: skip
    subprocess.run(command, check=True, capture_output=True)
    return folder


def show(label: str, figures: dict[str, float]) -> None:
    print(
        f"  {label:<7} first draw {figures['first_wall']:5.2f} s wall "
        f"{figures['first_cpu']:5.2f} s CPU; then median {figures['wall']:5.2f} s wall "
        f"{figures['cpu']:5.2f} s CPU"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", type=Path, default=None, help="a posectl run folder")
    parser.add_argument("--repeat", type=int, default=2, help="draws after the first")
    parser.add_argument("--rounds", type=int, default=2,
                        help="child processes per tree with --parent")  # fmt: skip
    parser.add_argument("--parent", type=Path, default=None,
                        help="a checkout of the commit to compare with (its src/)")  # fmt: skip
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    cpu = pin_to_one_core()
    if args.child:  # one tree's figures, as JSON
        print(json.dumps(draws(args.run, args.repeat)))
        return
    here = Path(__file__).resolve().parents[1] / "src"
    with tempfile.TemporaryDirectory() as scratch:
        run_dir = args.run if args.run is not None else record_run(Path(scratch) / "run")
        trees = {"this": here}
        if args.parent is not None:
            trees["parent"] = args.parent.resolve() / "src"
        results: dict[str, list[dict[str, float]]] = {label: [] for label in trees}
        for _ in range(args.rounds if args.parent is not None else 1):
            for label, src in trees.items():
                results[label].append(child(src, run_dir, args.repeat))
    load = os.getloadavg()
    print(f"one core (CPU {cpu}), load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} "
          f"on {os.cpu_count()} CPUs")  # fmt: skip
    merged = {
        label: {key: statistics.median(r[key] for r in runs) for key in runs[0]}
        for label, runs in results.items()
    }
    for label, figures in merged.items():
        show(label, figures)
    if args.parent is not None:
        mine, theirs = merged["this"], merged["parent"]
        for key, name in (("first_wall", "first draw, wall"), ("wall", "median draw, wall"),
                          ("cpu", "median draw, CPU")):  # fmt: skip
            print(f"  {name}: {mine[key] / theirs[key]:.0%} of the parent ({args.parent})")


if __name__ == "__main__":
    main()
