"""Memory of long runs: the peak resident size of ``posectl run`` against its length.

Each run is a real ``posectl run`` on the kinematic backend in its own process, driving
towards a goal 100 km away so that it ends by its time limit after exactly N control
steps (dt 0.05 s); the peak resident set size of that process (``ru_maxrss``) is
measured, and how long the command takes after SIGTERM when it is stopped halfway.
A flat memory has the 10⁶-step run's peak close to the 10⁴-step run's (ratio ~1); a
trace growing in memory has it grow with N.

    .venv/bin/python benchmarks/long_run_memory.py [--steps 10000,100000,1000000]
        [--sigterm-steps 1000000]

The machine is shared: wall times are noisy; the peak sizes are not.
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

POSECTL = [sys.executable, "-m", "posectl.cli"]


def _command(steps: int, out: Path) -> list[str]:
    limit = steps * 0.05
    return [*POSECTL, "run", "--backend", "kinematic", "--goal", "100000,0,0", "--time-limit",
            f"{limit:g}", "--max-steps", str(steps + 1), "--out", str(out)]  # fmt: skip


def peak_of_run(steps: int, root: Path) -> tuple[float, float, int]:
    """(peak RSS MB, wall s, trace.csv bytes) of one run of ``steps`` control steps."""
    out = root / f"run-{steps}"
    wrapper = (
        "import resource, subprocess, sys; "
        "subprocess.run(sys.argv[1:], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL); "
        "print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)"
    )
    begin = time.perf_counter()
    result = subprocess.run(
        [sys.executable, "-c", wrapper, *_command(steps, out)], capture_output=True, text=True
    )
    wall = time.perf_counter() - begin
    size = (out / "trace.csv").stat().st_size if (out / "trace.csv").exists() else 0
    shutil.rmtree(out, ignore_errors=True)
    return int(result.stdout.strip()) / 1024.0, wall, size


def sigterm_delay(steps: int, root: Path) -> tuple[float, bool]:
    """Seconds from SIGTERM (sent once half of ``steps`` are done) to the exit, and
    whether the results were written."""
    out = root / "sigterm"
    process = subprocess.Popen(
        _command(steps, out), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True
    )
    assert process.stderr is not None
    half = steps * 0.05 / 2
    for line in process.stderr:  # plain progress lines every 5 s: "... t 1234.00/..."
        if " t " in line:
            t = float(line.split(" t ", 1)[1].split("/", 1)[0])
            if t >= half:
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
        peaks = {}
        for steps in counts:
            peak, wall, size = peak_of_run(steps, root)
            peaks[steps] = peak
            print(f"{steps:>9,} steps: peak RSS {peak:7.1f} MB, {wall:6.1f} s, "
                  f"trace.csv {size / 1e6:7.1f} MB")  # fmt: skip
        first, last = counts[0], counts[-1]
        print(f"peak({last:,}) / peak({first:,}) = {peaks[last] / peaks[first]:.2f}")
        if args.sigterm_steps:
            delay, written = sigterm_delay(args.sigterm_steps, root)
            print(f"SIGTERM halfway through {args.sigterm_steps:,} steps: exited after "
                  f"{delay:.2f} s, results written: {written}")  # fmt: skip


if __name__ == "__main__":
    main()
