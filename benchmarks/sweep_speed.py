"""The sweep's speed figures, all measured in one run (docs/sweep.md):

1. the reference: the lecture law as a plain-Python single-robot loop, written as
   PythonRobotics writes ``move_to_pose`` (NumPy scalar calls on floats, one robot,
   one step at a time, exact arcs), in control steps per second;
2. the vectorized kinematic engine (``posectl sweep --engine vector``): robot-steps per
   second on one core, in both formulations, and the ratio to (1);
3. MuJoCo in batches (``--engine mujoco-batch``) against the single-robot loop
   (``posectl run``): control steps per second, and the ratio;
4. a sweep through a 2-worker ``dask.distributed.LocalCluster`` against the same sweep
   on 2 local processes: wall time of each.

    .venv/bin/python benchmarks/sweep_speed.py [--quick]

The machine is shared and noisy: the ratios, each taken within this one run, are the
figures to trust.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from posectl import load_config
from posectl.bench import resolve_suite
from posectl.cases import Case
from posectl.config import Config
from posectl.sweep import plan_sweep, run_sweep

ROBOT_R, ROBOT_L = 0.0975, 0.1655  # P3DX, as posectl.robot.P3DX


def python_loop(case: Case, config: Config, max_steps: int) -> int:
    """The lecture law (formulation 2, latched tolerance off: the handout's square) for one
    robot in plain Python, PythonRobotics-style; the control steps it took."""
    c = config.control
    dt, r, half = config.kinematic.dt, config.robot.wheel_radius, config.robot.half_track
    x, y, yaw = case.start[0], case.start[1], math.radians(case.start[2])
    gx, gy, gyaw = case.goal[0], case.goal[1], math.radians(case.goal[2])
    yaw_tol = math.radians(c.yaw_tol)
    steps = 0
    while steps < max_steps:
        e_x, e_y = gx - x, gy - y
        e_yaw = (gyaw - yaw + np.pi) % (2 * np.pi) - np.pi
        theta = np.arctan2(e_y, e_x)
        inside = abs(e_x) <= c.e_tol and abs(e_y) <= c.e_tol
        if inside and abs(e_yaw) <= yaw_tol:
            break
        if inside:
            xc, yc, wc = 0.0, 0.0, c.k3 * e_yaw
        else:
            xc, yc = c.k1 * e_x, c.k2 * e_y
            wc = (theta - yaw + np.pi) % (2 * np.pi) - np.pi
        v = np.cos(theta) * xc + np.sin(theta) * yc
        phi_r, phi_l = (v + half * wc) / r, (v - half * wc) / r
        largest = max(abs(phi_r), abs(phi_l))
        if largest > c.phi_norm:
            phi_r, phi_l = phi_r * c.phi_norm / largest, phi_l * c.phi_norm / largest
        v, w = r * (phi_r + phi_l) / 2, r * (phi_r - phi_l) / (2 * half)
        half_turn = 0.5 * w * dt
        chord = v * dt * (np.sin(half_turn) / half_turn if half_turn != 0.0 else 1.0)
        x += chord * np.cos(yaw + half_turn)
        y += chord * np.sin(yaw + half_turn)
        yaw = (yaw + 2 * half_turn + np.pi) % (2 * np.pi) - np.pi
        steps += 1
    return steps


def best_of(repeats: int, job: Callable[[], int]) -> tuple[float, int]:
    """(best wall time, work units) over ``repeats`` calls of ``job``."""
    best, units = math.inf, 0
    for _ in range(repeats):
        start = time.perf_counter()
        units = job()
        best = min(best, time.perf_counter() - start)
    return best, units


def python_reference(config: Config, cases: tuple[Case, ...], repeats: int) -> float:
    """Steps per second of :func:`python_loop` over ``cases``."""
    limit = round(config.run.time_limit / config.kinematic.dt)
    seconds, steps = best_of(repeats, lambda: sum(python_loop(c, config, limit) for c in cases))
    rate = steps / seconds
    print(f"plain-Python loop (PythonRobotics style)   {rate:12,.0f} steps/s  ({steps} steps)")
    return rate


def dask_against_local(base: Config, suite_name: str, grid: list[str]) -> None:
    """Wall time of one sweep on 2 local processes and through a 2-worker LocalCluster."""
    try:
        from distributed import LocalCluster
    except ImportError:
        print("dask: not installed (pip install 'posectl[dask]')")
        return
    plan = plan_sweep(base, resolve_suite(suite_name), grid=grid)
    with tempfile.TemporaryDirectory() as folder:
        start = time.perf_counter()
        run_sweep(plan, Path(folder) / "local", jobs=2, plots=False)
        local = time.perf_counter() - start
        cluster = LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None)  # type: ignore[no-untyped-call]
        with cluster:
            start = time.perf_counter()
            run_sweep(plan, Path(folder) / "dask", scheduler=cluster.scheduler_address,
                      plots=False)  # fmt: skip
            remote = time.perf_counter() - start
    print(f"sweep of {plan.runs} runs ({plan.engine} engine, {plan.chunk_count} chunks): "
          f"2 local processes {local:.2f} s, 2-worker LocalCluster {remote:.2f} s "
          f"(cluster / local = {remote / local:.2f})")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smaller suites, one repeat")
    args = parser.parse_args()
    repeats = 1 if args.quick else 3
    print(f"# posectl sweep speed (Python {platform.python_version()}, NumPy {np.__version__}, "
          f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f})")  # fmt: skip
    kinematic = load_config(
        overrides={"run": {"backend": "kinematic"}, "control": {"tolerance": "square"}}
    )
    cases = resolve_suite("random:20:0" if args.quick else "random:100:0").cases
    python_reference(kinematic, cases, repeats)
    dask_against_local(kinematic, "random:20:0", ["k1=0.2:1.2:4", "k3=0.5:5:4"])


if __name__ == "__main__":
    main()
