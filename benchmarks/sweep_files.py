"""A one-process kinematic sweep, files included, against the compiled loop alone
(docs/sweep.md, "Writing the files").

Runs ``posectl sweep --backend kinematic --grid k1=0.1:1.5:40 --grid k3=0.5:5:40
--suite random:100:0 --jobs 1 --no-plots`` (160 000 runs) as the library call
:func:`posectl.sweep.run_sweep`, then the very same robots through the compiled
executor (:func:`posectl.compiled.run_robots`) with nothing around it, each in CPU
seconds of this process; prints the robot-steps per CPU second of both, their ratio
(the target: at least 0.7), and where the sweep's remaining time goes (the runs
files, the aggregates and the other files). Also the peak memory (RSS) of a 10⁷-run
``--dry-run``, measured in a fresh process.

    .venv/bin/python benchmarks/sweep_files.py [--runs-per-axis N] [--no-dry-run]
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from posectl import load_config
from posectl.bench import resolve_suite
from posectl.sweep import plan_sweep, run_sweep


def loop_alone_cpu_s(plan: object) -> tuple[float, int]:
    """CPU seconds of the compiled executor alone over the plan's robots, and their
    robot-steps (inputs built beforehand, as the vector engine builds them)."""
    from posectl.cases import case_poses
    from posectl.compiled import OUTPUTS, loop_settings, run_robots
    from posectl.jobs import kernel_params
    from posectl.sweep.groups import CONTROLLER_ARRAYS, batches
    from posectl.sweep.vector import LOOP_ARRAYS

    inputs = []
    for chunk in plan.chunks():  # type: ignore[attr-defined]
        for batch in batches(chunk, (*CONTROLLER_ARRAYS, *LOOP_ARRAYS)):
            form, params, constants = kernel_params(batch.configs)
            starts, goals = case_poses(batch.cases)
            inputs.append((form, starts, goals, params, loop_settings(batch.configs),
                           constants))  # fmt: skip
    steps, began = 0, time.process_time()
    for form, starts, goals, params, settings, constants in inputs:
        out = run_robots(form, starts, goals, params, settings, constants)
        steps += int(out[:, OUTPUTS.index("steps")].sum())
    return time.process_time() - began, steps


def dry_run_peak_mb(grid: list[str], suite: str) -> float:
    """Peak RSS of ``posectl sweep --dry-run`` in a fresh process, MB."""
    code = (
        "import resource, sys; from posectl.cli import main; "
        f"code = main(['sweep', '--backend', 'kinematic', *{grid!r}, '--suite', {suite!r}, "
        "'--dry-run']); "
        "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, file=sys.stderr)"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return int(done.stderr.strip().splitlines()[-1]) / 1024


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs-per-axis", type=int, default=40)
    parser.add_argument("--no-dry-run", action="store_true", help="skip the --dry-run's memory")
    args = parser.parse_args()
    count = args.runs_per_axis
    base = load_config(overrides={"run": {"backend": "kinematic"}})
    suite = resolve_suite("random:100:0")
    grid = [f"k1=0.1:1.5:{count}", f"k3=0.5:5:{count}"]
    warm = plan_sweep(base, resolve_suite("random:2:0"), grid=["k1=0.3:1:2"], jobs=1)
    with tempfile.TemporaryDirectory() as folder:
        run_sweep(warm, Path(folder) / "warm", jobs=1, plots=False)  # loads the compiled loop
        plan = plan_sweep(base, suite, grid=grid, jobs=1)
        began, wall = time.process_time(), time.perf_counter()
        run_sweep(plan, Path(folder) / "sweep", jobs=1, plots=False)
        sweep_cpu, sweep_wall = time.process_time() - began, time.perf_counter() - wall
        info = json.loads((Path(folder) / "sweep" / "sweep.json").read_text())
        sizes = {p.name: p.stat().st_size for p in (Path(folder) / "sweep").iterdir()}
    loop_cpu, steps = loop_alone_cpu_s(plan)
    assert steps == info["robot_steps"], (steps, info["robot_steps"])
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"{plan.runs:,} runs, {steps:,} robot-steps, one process (peak RSS {peak_mb:.0f} MB)")
    print(f"sweep, files included: {sweep_cpu:.2f} s CPU ({sweep_wall:.2f} s wall), "
          f"{steps / sweep_cpu / 1e6:.1f} M robot-steps per CPU second")  # fmt: skip
    print(f"compiled loop alone:   {loop_cpu:.2f} s CPU, "
          f"{steps / loop_cpu / 1e6:.1f} M robot-steps per CPU second")  # fmt: skip
    print(f"ratio sweep / loop alone: {loop_cpu / sweep_cpu:.2f} (target >= 0.7)")
    print("files: " + ", ".join(f"{n} {s / 1e6:.1f} MB" for n, s in sorted(sizes.items())
                                if s > 100_000))  # fmt: skip
    if args.no_dry_run:
        return
    peak = dry_run_peak_mb(["--grid", "k1=0.1:1.5:1000", "--grid", "k3=0.5:5:1000"], "random:10:0")
    print(f"--dry-run of 10,000,000 runs (1,000,000 points x 10 cases): peak RSS {peak:.0f} MB")


if __name__ == "__main__":
    main()
