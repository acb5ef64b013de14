"""Every controller on one plant, against the physical yardstick T_LB.

Runs ``posectl bench`` (the library's :func:`posectl.bench.run_bench`, the same runs
as the command line) with ``law=lecture``, ``law=polar``, ``law=graceful``,
``law=rtr`` and ``law=fastest`` on the kinematic backend and on MuJoCo, on the
``reference`` suite and on ``random:200:0``, and prints one Markdown table per
(backend, suite): cases reached, cases ending within the Euclidean e_tol and yaw_tol,
time / T_LB (median and p90), time / rotate-translate-rotate, position and heading
error, path length, direction reversals, RMS jerk of v and control effort (medians).
With ``--figure`` it also draws the paths of every law on four reference cases
(kinematic backend).

    .venv/bin/python benchmarks/controllers.py [--backends kinematic,mujoco]
        [--suites reference,random:200:0] [--jobs 2] [--figure docs/figures/controllers.png]

All figures but the wall-clock time are deterministic (seeded cases, deterministic
simulators); the wall time depends on the machine (2 cores shared with other work here).
"""

from __future__ import annotations

import argparse
import math
import platform
import time
from pathlib import Path

import numpy as np

from posectl import load_config
from posectl.bench import resolve_suite
from posectl.bench.job import BenchResult, run_bench
from posectl.bench.settings import parse_settings
from posectl.evaluate.metrics import CaseResult

LAWS = ("lecture", "polar", "graceful", "rtr", "fastest")
FIGURE_CASES = ("diagonal-turn", "goal-behind", "parallel-park", "u-turn")


def _median(values: list[float]) -> float:
    finite = [v for v in values if math.isfinite(v)]
    return float(np.median(finite)) if finite else math.nan


def _p90(values: list[float]) -> float:
    finite = [v for v in values if math.isfinite(v)]
    return float(np.percentile(finite, 90.0)) if finite else math.nan


def table(bench: BenchResult, e_tol_m: float, yaw_tol_deg: float) -> list[str]:
    """The Markdown table of one bench: one row per law."""
    n = len(bench.suite.cases)
    rows = [
        "| law | reached | within e_tol, yaw_tol | time/T_LB median | p90 | time/rtr median "
        "| position error mm median / max | heading error ° median | path m | reversals "
        "| RMS jerk v m/s³ | effort rad²/s |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for setting in bench.settings:
        results: list[CaseResult] = bench.of(setting.label)
        m = [r.metrics for r in results]
        reached = sum(x.reached for x in m)
        within = sum(
            x.reached
            and x.position_error_m <= e_tol_m + 1e-9
            and x.heading_error_deg <= yaw_tol_deg + 1e-9
            for x in m
        )
        done = [x for x in m if x.reached]
        rows.append(
            f"| {setting.label.removeprefix('law=')} | {reached}/{n} | {within}/{n} "
            f"| {_median([x.time_over_tlb for x in done]):.2f} "
            f"| {_p90([x.time_over_tlb for x in done]):.2f} "
            f"| {_median([x.time_over_rtr for x in done]):.2f} "
            f"| {1000 * _median([x.position_error_m for x in done]):.1f} / "
            f"{1000 * max([x.position_error_m for x in done], default=math.nan):.1f} "
            f"| {_median([x.heading_error_deg for x in done]):.2f} "
            f"| {_median([x.path_length_m for x in done]):.2f} "
            f"| {_median([float(x.direction_reversals) for x in done]):.0f} "
            f"| {_median([x.rms_jerk_v_m_s3 for x in done]):.1f} "
            f"| {_median([x.control_effort_rad2_s for x in done]):.0f} |"
        )
    return rows


def figure(bench: BenchResult, path: Path) -> None:
    """The paths of every law on :data:`FIGURE_CASES`, one panel per case."""
    import matplotlib.pyplot as plt

    fig, grid = plt.subplots(2, 2, figsize=(11.0, 10.0))
    for axis, name in zip(grid.flat, FIGURE_CASES, strict=True):
        for setting in bench.settings:
            result = next(r for r in bench.of(setting.label) if r.case.name == name)
            label = setting.label.removeprefix("law=")
            ratio = result.metrics.time_over_tlb
            axis.plot(*result.path.T, label=f"{label} {ratio:.2f}× T_LB", lw=1.6)
        case = next(r.case for r in bench.results if r.case.name == name)
        for pose, marker in ((case.start_pose, "o"), (case.goal_pose, "*")):
            axis.plot(pose.x, pose.y, marker, color="k", ms=9)
            axis.arrow(pose.x, pose.y, 0.3 * math.cos(pose.yaw), 0.3 * math.sin(pose.yaw),
                       color="k", width=0.01)  # fmt: skip
        axis.set_title(name)
        axis.set_aspect("equal", adjustable="datalim")
        axis.margins(0.1)
        axis.grid(alpha=0.3)
        axis.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.08), ncol=3)
    fig.suptitle("Paths of every law, kinematic backend (time to goal / T_LB)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--backends", default="kinematic,mujoco")
    parser.add_argument("--suites", default="reference,random:200:0")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--figure", type=Path, default=None)
    args = parser.parse_args()
    print(f"# controllers (Python {platform.python_version()}, --jobs {args.jobs})")
    base = load_config()
    specs = [f"law={law}" for law in LAWS]
    for backend in args.backends.split(","):
        for suite_name in args.suites.split(","):
            suite = resolve_suite(suite_name)
            settings = parse_settings(specs, base, {"run": {"backend": backend}})
            start = time.perf_counter()
            bench = run_bench(suite, settings, jobs=args.jobs)
            wall = time.perf_counter() - start
            print(f"\n### {backend}, `{suite.name}` ({wall:.0f} s wall)\n")
            print("\n".join(table(bench, base.control.e_tol, base.control.yaw_tol)))
            if args.figure is not None and backend == "kinematic" and suite.name == "reference":
                figure(bench, args.figure)
                print(f"\n(figure: {args.figure})")


if __name__ == "__main__":
    main()
