"""How fast, and in how much memory, a sweep too large to run is refused, against
``posectl --help`` in the same run.

    .venv/bin/python benchmarks/sweep_refusal.py            # 5 rounds
    .venv/bin/python benchmarks/sweep_refusal.py --rounds 3

Each command is a fresh process of the ``posectl`` console entry; its wall time is
taken around the process and its peak resident memory from the kernel
(``os.wait4``: ``ru_maxrss``). The median of the rounds is printed, and its ratio to
the median of ``posectl --help`` (what starting the command line costs at all), so that
the machine's load cancels out. A round first runs each command once unmeasured (the
byte-code caches).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

COMMANDS = {
    "--help": ["--help"],
    "10⁹ runs: 1000 x 1000 gains x random:1000:0": [
        "sweep", "--backend", "kinematic", "--grid", "k1=0.1:1.5:1000",
        "--grid", "k3=0.5:5:1000", "--suite", "random:1000:0",
    ],
    "2·10⁹ runs: --grid k1=0.1:1:10⁹, random:2:0": [
        "sweep", "--backend", "kinematic", "--suite", "random:2:0",
        "--grid", "k1=0.1:1:1000000000",
    ],
    "1.4·10¹⁰ runs: --random k1 --samples 10⁹": [
        "sweep", "--backend", "kinematic", "--random", "k1=0.1:1", "--samples", "1000000000",
    ],
}  # fmt: skip


def measure(args: list[str], out: str) -> tuple[float, float, int, str]:
    """Wall time (s), peak resident memory (MB), exit status and last stderr line of
    ``posectl ARGS --out OUT`` (``--help`` without ``--out``)."""
    command = [sys.executable, "-c", "import sys; from posectl._entry import main; "
               "sys.exit(main())", *args]  # fmt: skip
    if args[0] == "sweep":
        command += ["--out", out]
    began = time.perf_counter()
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(process.pid, 0)
    wall = time.perf_counter() - began
    assert process.stderr is not None
    err = process.stderr.read().decode().strip().splitlines()
    process.stderr.close()
    process.returncode = os.waitstatus_to_exitcode(status)
    return wall, usage.ru_maxrss / 1024, process.returncode, err[-1] if err else ""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--rounds", type=int, default=5)
    rounds = parser.parse_args().rounds
    walls: dict[str, list[float]] = {name: [] for name in COMMANDS}
    peaks: dict[str, list[float]] = {name: [] for name in COMMANDS}
    lines: dict[str, str] = {}
    with tempfile.TemporaryDirectory() as folder:
        out = os.path.join(folder, "never-made")
        for args in COMMANDS.values():
            measure(args, out)  # warm: the byte-code caches
        for _ in range(rounds):
            for name, args in COMMANDS.items():
                wall, peak, status, line = measure(args, out)
                walls[name].append(wall)
                peaks[name].append(peak)
                lines[name] = line
                if name != "--help":
                    assert status == 2 and "more than --max-runs" in line, line
                    assert not os.path.exists(out), "a refused sweep made its folder"
    print(f"load average {os.getloadavg()[0]:.1f}; {rounds} rounds, medians")
    help_wall = statistics.median(walls["--help"])
    print(f"{'command':48} {'wall':>7} {'/ --help':>9} {'peak RSS':>9}")
    for name in COMMANDS:
        wall, peak = statistics.median(walls[name]), max(peaks[name])
        print(f"{name:48} {wall:6.2f}s {wall / help_wall:8.2f}x {peak:7.0f}MB")
    for name, line in lines.items():
        if name != "--help":
            print(f"  {line}")


if __name__ == "__main__":
    main()
