"""Wall time and peak memory of whole ``posectl sweep`` commands, each in its own process.

    .venv/bin/python benchmarks/sweep_wall.py            # the 80 000-run gain map
    .venv/bin/python benchmarks/sweep_wall.py --million  # and 1 000 000 runs

The 80 000 runs are the issue's: ``--grid k1=0.1:1.5:20 --grid k3=0.5:5:20 --suite
random:200:0`` on the kinematic backend. The million is 50 x 50 gain points over
``random:400:0``. Peak resident memory is the largest sum of the resident sets of the
command and all its processes (workers, forkserver), sampled every 0.2 s with psutil.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

MAP = ["--grid", "k1=0.1:1.5:20", "--grid", "k3=0.5:5:20", "--suite", "random:200:0"]
MILLION = ["--grid", "k1=0.1:1.5:50", "--grid", "k3=0.5:5:50", "--suite", "random:400:0"]


def _tree_rss(pid: int) -> int:
    """Resident bytes of process ``pid`` and all its descendants now (0 if it is gone)."""
    import psutil  # type: ignore[import-untyped]

    try:
        root = psutil.Process(pid)
        processes = [root, *root.children(recursive=True)]
    except psutil.NoSuchProcess:
        return 0
    total = 0
    for process in processes:
        try:
            total += process.memory_info().rss
        except psutil.NoSuchProcess:
            continue
    return total


def measure(name: str, args: list[str]) -> None:
    """Run ``posectl sweep ARGS`` and print its wall time, runs/s and peak memory."""
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder) / "sweep"
        command = [sys.executable, "-m", "posectl.cli", "sweep", "--backend", "kinematic",
                   *args, "--quiet", "--out", str(out)]  # fmt: skip
        start = time.perf_counter()
        process = subprocess.Popen(command)
        peak = 0
        while process.poll() is None:
            peak = max(peak, _tree_rss(process.pid))
            time.sleep(0.2)
        status = process.returncode
        wall = time.perf_counter() - start
        peak_mb = peak / 2**20
        runs = sum(1 for _ in (out / "runs.csv").open()) - 1
        figures = sorted(p.name for p in out.glob("*.png"))
        print(f"{name}: {runs} runs in {wall:.1f} s ({runs / wall:,.0f} runs/s), exit {status}, "
              f"peak resident {peak_mb:,.0f} MB (all its processes); wrote report.html "
              f"{(out / 'report.html').exists()}, {', '.join(figures)}")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--million", action="store_true", help="also the 1 000 000 runs")
    args = parser.parse_args()
    print(f"# posectl sweep wall time ({os.cpu_count()} CPUs, load {os.getloadavg()[0]:.1f})")
    measure("80 000-run gain map", MAP)
    if args.million:
        measure("1 000 000 runs", MILLION)


if __name__ == "__main__":
    main()
