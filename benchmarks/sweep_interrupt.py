"""How fast a running sweep stops on SIGTERM or SIGINT: from the signal to the runs
stopped, and from there to the process's exit (the files written).

    .venv/bin/python benchmarks/sweep_interrupt.py              # --jobs 1 and 2, SIGTERM
    .venv/bin/python benchmarks/sweep_interrupt.py --signal INT --delays 0 0.5

The sweep is 10⁷ kinematic runs (``--grid k1=0.1:1.5:1000 --grid k3=0.5:5:1000
--suite random:10:0``), far more than it gets through. Its stderr is a pipe, so the
progress comes as plain lines: the signal is sent DELAY seconds after the first (a
chunk is in), to the process (SIGTERM) or its process group (SIGINT, as Ctrl-C).
"Stopped" is the moment the line ``posectl sweep: writing runs.csv …`` comes, which the
sweep prints as soon as its runs have stopped; "exit" is the process's end. Each file
is then checked: runs.csv has the rows sweep.json counts.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

SWEEP = ["sweep", "--backend", "kinematic", "--grid", "k1=0.1:1.5:1000",
         "--grid", "k3=0.5:5:1000", "--suite", "random:10:0"]  # fmt: skip


def trial(jobs: int, signum: int, delay_s: float, folder: Path) -> tuple[float, float, str]:
    """Signal → stopped and stopped → exit (s), and what the files hold."""
    out = folder / f"j{jobs}-{signum}-{delay_s}"
    command = [sys.executable, "-c", "import sys; from posectl._entry import main; "
               "sys.exit(main())", *SWEEP, "--jobs", str(jobs), "--out", str(out)]  # fmt: skip
    process = subprocess.Popen(command, stderr=subprocess.PIPE, text=True, start_new_session=True)
    first, stopped = threading.Event(), threading.Event()
    stamps: dict[str, float] = {}
    lines: list[str] = []

    def read() -> None:
        assert process.stderr is not None
        for line in process.stderr:
            lines.append(line.rstrip())
            if "runs/s" in line and not first.is_set():
                first.set()
            if "writing runs.csv" in line and not stopped.is_set():
                stamps["stopped"] = time.perf_counter()
                stopped.set()

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    if not first.wait(timeout=300):
        process.kill()
        raise SystemExit(f"no progress line in 300 s: {lines[-3:]}")
    time.sleep(delay_s)
    sent = time.perf_counter()
    if signum == signal.SIGINT:
        os.killpg(process.pid, signum)  # Ctrl-C reaches the whole group
    else:
        process.send_signal(signum)
    status = process.wait(timeout=600)
    ended = time.perf_counter()
    reader.join(timeout=10)
    if "stopped" not in stamps:
        raise SystemExit(f"no 'writing runs.csv' line; exit {status}: {lines[-5:]}")
    info = json.loads((out / "sweep.json").read_text())
    with (out / "runs.csv").open(newline="") as file:
        rows = sum(1 for _ in csv.reader(file)) - 1
    assert status == 130, (status, lines[-3:])
    assert rows == info["runs_written"], (rows, info["runs_written"])
    held = (
        f"exit {status}, {rows:,} runs in runs.csv = sweep.json's, {info['points_complete']} points"
    )
    return stamps["stopped"] - sent, ended - stamps["stopped"], held


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--signal", default="TERM", choices=["TERM", "INT"])
    parser.add_argument("--jobs", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--delays", type=float, nargs="+", default=[0.0, 0.4, 0.8])
    args = parser.parse_args()
    signum = signal.Signals[f"SIG{args.signal}"]
    print(f"SIG{args.signal} to `posectl {' '.join(SWEEP)}`")
    with tempfile.TemporaryDirectory() as folder:
        for jobs in args.jobs:
            for delay in args.delays:
                load = os.getloadavg()[0]
                stop_s, exit_s, held = trial(jobs, signum, delay, Path(folder))
                print(f"--jobs {jobs}, {delay:.1f} s after the first progress line (load "
                      f"{load:.1f}): signal -> stopped {stop_s:.2f} s, stopped -> exit "
                      f"{exit_s:.2f} s; {held}")  # fmt: skip


if __name__ == "__main__":
    main()
