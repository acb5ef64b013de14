"""An interrupted sweep's files agree, whenever the interrupt comes: runs.csv,
runs.parquet, points.csv, best.csv, sweep.json and the printed lines hold the same
runs and the same counts; a point is aggregated only when all its runs are in, and
sweep.json names the others (whose runs stay in the runs files).

A real ``posectl sweep`` in a subprocess, a real SIGINT (to its process group, as a
terminal's Ctrl-C) or SIGTERM, sent once a number of runs (drawn by hypothesis) is on
disk; waits are on files and processes, never fixed."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

from _sweep_compare import rows
from hypothesis import given, settings
from hypothesis import strategies as st
from test_sweep import _group_members

from posectl.sweep.sink import parquet_available

CASES, POINTS = 7, 24  # chunks of 5 runs: points straddle chunks
SWEEP = [sys.executable, "-m", "posectl.cli", "sweep", "--backend", "kinematic", "--engine",
         "runs", "--grid", "k1=0.2:1.2:24", "--suite", f"random:{CASES}:0", "--jobs", "2",
         "--chunk-runs", "5", "--no-plots"]  # fmt: skip


def _lines(path: Path) -> int:
    try:
        return max(0, len(path.read_bytes().splitlines()) - 1)
    except OSError:  # renamed meanwhile: the sweep ended
        return 0


def _interrupted_sweep(out: Path, after: int, stop: signal.Signals) -> tuple[int, str, str]:
    process = subprocess.Popen(
        [*SWEEP, "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    streamed = out / f".runs.posectl-tmp-{process.pid}.csv"
    deadline = time.monotonic() + 240.0
    while process.poll() is None and _lines(streamed) < after and time.monotonic() < deadline:
        time.sleep(0.02)  # polling the file: the condition, not a time
    if process.poll() is None:
        if stop == signal.SIGINT:
            os.killpg(process.pid, stop)
        else:
            process.send_signal(stop)
    stdout, stderr = process.communicate(timeout=120)
    deadline = time.monotonic() + 30.0
    while _group_members(process.pid) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert _group_members(process.pid) == [], "a worker outlived the sweep"
    return process.returncode, stdout, stderr


@settings(max_examples=3, deadline=None, derandomize=True)
@given(
    after=st.integers(min_value=1, max_value=CASES * POINTS - 10),
    stop=st.sampled_from([signal.SIGINT, signal.SIGTERM]),
)
def test_an_interrupt_at_any_moment_leaves_files_that_agree(
    after: int, stop: signal.Signals
) -> None:
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder) / "sweep"
        status, stdout, stderr = _interrupted_sweep(out, after, stop)
        assert status in (0, 1, 130), stderr
        assert "Traceback" not in stderr
        runs = rows(out / "runs.csv")
        ids = [int(row["run"]) for row in runs]
        assert ids == sorted(set(ids))
        if parquet_available():
            import pyarrow.parquet as pq

            assert pq.read_table(out / "runs.parquet").column("run").to_pylist() == ids
        per_point = Counter(int(row["point"]) for row in runs)
        reached = Counter(int(row["point"]) for row in runs if row["reached"] == "true")
        complete = sorted(p for p, n in per_point.items() if n == CASES)
        incomplete = sorted(p for p, n in per_point.items() if n < CASES)
        points = rows(out / "points.csv")
        assert [int(row["point"]) for row in points] == complete
        for row in points:
            point = int(row["point"])
            assert int(row["runs"]) == CASES and int(row["reached"]) == reached[point]
        best = {row["point"] for row in rows(out / "best.csv")}
        assert best <= {row["point"] for row in points}
        info = json.loads((out / "sweep.json").read_text())
        assert info["runs_done"] == info["runs_written"] == len(runs)
        assert info["runs_reached"] == sum(reached.values())
        assert info["points_complete"] == len(complete)
        assert info["incomplete_points"] == incomplete
        assert info["interrupted"] is (status == 130)
        total = CASES * POINTS
        assert f"posectl sweep: {len(runs)} of {total} runs " in stdout
        assert f"; {sum(reached.values())} reached; {len(complete)} points complete" in stdout
        if status == 130:
            said = "interrupted" if stop == signal.SIGINT else "terminated (SIGTERM)"
            assert f"posectl: {said}: {len(runs)} of {total} runs finished" in stderr
        else:
            assert len(runs) == total and not incomplete
        assert not list(out.glob(".*posectl-tmp*"))
