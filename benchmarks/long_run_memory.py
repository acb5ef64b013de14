"""Memory of long runs: the peak resident size of a run against its length, with the
trace streamed to disk (what ``posectl run`` does) and kept whole in memory.

Each run is the kinematic backend driving towards a goal 100 km away, so that it ends by
its time limit after exactly N control steps (dt 0.05 s), in its own process; the peak
resident set size of that process (``ru_maxrss``) is measured for both ways of keeping
the trace, in one session, and their ratio printed. Then a real ``posectl run`` of the
largest N is stopped with SIGTERM halfway, and the time to its exit measured.

    .venv/bin/python benchmarks/long_run_memory.py [--steps 10000,100000,1000000]
        [--sigterm-steps 1000000]

The machine is shared: wall times are noisy; the peak sizes are not.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

POSECTL = [sys.executable, "-m", "posectl.cli"]

_ONE_RUN = """
import json, resource, sys, time
from pathlib import Path
from posectl import load_config
from posectl.jobs import run
steps, mode, out = int(sys.argv[1]), sys.argv[2], Path(sys.argv[3])
config = load_config(overrides={"run": {"backend": "kinematic", "goal": [100000, 0, 0],
    "time_limit": steps * 0.05, "max_steps": steps + 1}})
begin = time.perf_counter()
if mode == "streamed":
    result = run(config, trace_file=out)
else:
    result = run(config)
    result.trace.write_csv(out)
wall = time.perf_counter() - begin
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
print(json.dumps({"steps": result.steps, "peak_mb": peak, "wall_s": wall}))
"""


def one_run(steps: int, mode: str, root: Path) -> dict[str, float]:
    """Peak RSS (MB), wall time (s) and file size of one run, in a fresh process."""
    out = root / f"{mode}-{steps}.csv"
    result = subprocess.run(
        [sys.executable, "-c", _ONE_RUN, str(steps), mode, str(out)],
        capture_output=True, text=True, check=True,
    )  # fmt: skip
    figures: dict[str, float] = json.loads(result.stdout)
    figures["file_mb"] = out.stat().st_size / 1e6
    out.unlink()
    return figures


def sigterm_delay(steps: int, root: Path) -> tuple[float, bool]:
    """Seconds from SIGTERM (sent once half of ``steps`` are done) to the exit of a real
    ``posectl run``, and whether its results were written."""
    out = root / "sigterm"
    process = subprocess.Popen(
        [*POSECTL, "run", "--backend", "kinematic", "--goal", "100000,0,0", "--time-limit",
         f"{steps * 0.05:g}", "--max-steps", str(steps + 1), "--out", str(out)],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    assert process.stderr is not None
    half = steps * 0.05 / 2
    for line in process.stderr:  # plain progress lines every 5 s: "... t 1234.00/..."
        if " t " in line and float(line.split(" t ", 1)[1].split("/", 1)[0]) >= half:
            break
    sent = time.perf_counter()
    process.send_signal(signal.SIGTERM)
    process.communicate()
    delay = time.perf_counter() - sent
    written = (out / "summary.json").exists() and (out / "trace.csv").exists()
    shutil.rmtree(out, ignore_errors=True)
    return delay, written


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", default="10000,100000,1000000")
    parser.add_argument("--sigterm-steps", type=int, default=1_000_000)
    args = parser.parse_args()
    counts = [int(n) for n in args.steps.split(",")]
    print(f"python {sys.version.split()[0]}, {os.cpu_count()} CPUs (shared: wall times noisy)")
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        for steps in counts:
            streamed = one_run(steps, "streamed", root)
            whole = one_run(steps, "whole", root)
            memory = whole["peak_mb"] / streamed["peak_mb"]
            speed = streamed["wall_s"] / whole["wall_s"]
            print(
                f"{steps:>9,} steps: peak RSS streamed {streamed['peak_mb']:6.1f} MB, whole "
                f"{whole['peak_mb']:6.1f} MB (whole / streamed {memory:.2f}); wall streamed "
                f"{streamed['wall_s']:6.1f} s, whole {whole['wall_s']:6.1f} s (streamed / "
                f"whole {speed:.2f}); trace.csv {streamed['file_mb']:.1f} MB"
            )
        if args.sigterm_steps:
            delay, written = sigterm_delay(args.sigterm_steps, root)
            print(f"posectl run, SIGTERM halfway through {args.sigterm_steps:,} steps: exited "
                  f"after {delay:.2f} s, results written: {written}")  # fmt: skip


if __name__ == "__main__":
    main()
