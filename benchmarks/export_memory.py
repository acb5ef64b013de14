"""Memory of ``posectl export``: the peak resident size of exporting a run to a ROS 2 bag
against the run's length (docs/export.md).

Each run is the kinematic backend driving towards a goal 100 km away, so that it ends by
its time limit after exactly N control steps (dt 0.05 s), written as ``posectl run``
writes it (the trace streamed to ``trace.csv``); then, in a fresh process, the run
folder is exported (``posectl.export.export_run``) and that process's peak resident
set size (``ru_maxrss``) and wall time measured, with the bag's size. The ratio of the
peaks of the longest and the shortest run is printed: flat memory is a ratio near 1.

    .venv/bin/python benchmarks/export_memory.py [--steps 10000,100000]

10⁶ steps (``--steps 10000,1000000``) take some minutes: the export writes about ten
messages per row in pure Python. The machine is shared: wall times are noisy; the
peak sizes are not.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

_MAKE_RUN = """
import sys
from pathlib import Path
from posectl import load_config
from posectl.jobs import run_to_folder
steps, out = int(sys.argv[1]), Path(sys.argv[2])
config = load_config(overrides={"run": {"backend": "kinematic", "goal": [100000, 0, 0],
    "time_limit": steps * 0.05, "max_steps": steps + 1}})
run_to_folder(config, out, plot=False)
"""

_EXPORT = """
import json, resource, sys, time
from pathlib import Path
from posectl.export import export_run
run, bag = Path(sys.argv[1]), Path(sys.argv[2])
begin = time.perf_counter()
export_run(run, bag, fmt="rosbag2")
wall = time.perf_counter() - begin
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
print(json.dumps({"peak_mb": peak, "wall_s": wall}))
"""


def export_figures(steps: int, root: Path) -> dict[str, float]:
    """Peak RSS (MB) and wall time (s) of exporting a run of ``steps`` steps, the
    trace's and the bag's sizes (MB)."""
    run, bag = root / f"run-{steps}", root / f"bag-{steps}"
    subprocess.run([sys.executable, "-c", _MAKE_RUN, str(steps), str(run)], check=True)
    done = subprocess.run(
        [sys.executable, "-c", _EXPORT, str(run), str(bag)],
        capture_output=True, text=True, check=True,
    )  # fmt: skip
    figures: dict[str, float] = json.loads(done.stdout)
    figures["steps"] = steps
    figures["trace_mb"] = (run / "trace.csv").stat().st_size / 1e6
    figures["bag_mb"] = sum(p.stat().st_size for p in bag.iterdir()) / 1e6
    shutil.rmtree(run)
    shutil.rmtree(bag)
    return figures


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", default="10000,100000", help="comma-separated run lengths")
    args = parser.parse_args()
    lengths = sorted(int(n) for n in args.steps.split(","))
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for steps in lengths:
            figures = export_figures(steps, Path(tmp))
            rows.append(figures)
            print(
                f"{steps:>9} steps: peak {figures['peak_mb']:7.1f} MB, export "
                f"{figures['wall_s']:7.1f} s ({figures['wall_s'] / steps * 1e6:5.0f} µs/row), "
                f"trace {figures['trace_mb']:7.1f} MB, bag {figures['bag_mb']:7.1f} MB",
                flush=True,
            )
    first, last = rows[0], rows[-1]
    print(
        f"peak memory {last['steps']:.0f} vs {first['steps']:.0f} steps: "
        f"×{last['peak_mb'] / first['peak_mb']:.2f} for ×{last['steps'] / first['steps']:.0f} rows"
    )


if __name__ == "__main__":
    main()
