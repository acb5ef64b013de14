"""The sweep's speed figures, all measured in one run (docs/sweep.md):

1. the reference: the lecture law as a plain-Python single-robot loop, written as
   PythonRobotics writes ``move_to_pose`` (NumPy scalar calls on floats, one robot,
   one step at a time, exact arcs), in control steps per second;
2. the vectorized kinematic engine (``posectl sweep --engine vector``): robot-steps per
   second on one core, in both formulations, and the ratio to (1); ``run_batch`` of
   100 000 robots (the compiled executor with numba) and its ratio to (1)
   (``--kinematic``: these alone);
3. MuJoCo in batches (``--engine mujoco-batch``) against the single-robot loop
   (``posectl run``): control steps per CPU second and per wall second, and the ratios,
   for batches of 16 to 256 robots packed 32 to a MuJoCo model on every core (the
   sweep's size marked, and on one thread as a sweep's worker runs it), two such
   batches at once in two processes (a sweep's two workers), the sweep's size with one
   robot to a model, and the single model's physics alone (what one model per robot
   cannot go below);
4. what one chunk costs on each engine: time, peak memory, bytes sent and returned;
5. a sweep through a 2-worker ``dask.distributed.LocalCluster`` against the same sweep
   on 2 local processes: wall time of each (the local one includes starting its two
   worker processes; the cluster's workers are up before the clock starts).

    .venv/bin/python benchmarks/sweep_speed.py [--quick]

The machine is shared and noisy: the ratios, each taken within this one run, are the
figures to trust.
"""

from __future__ import annotations

import argparse
import math
import multiprocessing
import os
import platform
import tempfile
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from posectl import load_config
from posectl.bench import resolve_suite
from posectl.cases import Case
from posectl.config import Config
from posectl.sweep import plan_sweep, run_sweep

ROBOT_R, ROBOT_L = 0.0975, 0.1655  # P3DX, as posectl.robot.P3DX


def angle_mod(angle: Any) -> Any:
    """Wrap to [-pi, pi), for a float or an array, the way PythonRobotics' ``angle_mod``
    (utils/angle.py) does it: through an array, back to a float."""
    is_float = isinstance(angle, float)
    values = np.asarray(angle).flatten()
    wrapped = (values + np.pi) % (2 * np.pi) - np.pi
    return wrapped.item() if is_float else wrapped


class LectureLaw:
    """The lecture law (square tolerance, formulation 2) as PythonRobotics writes its
    ``PathFinderController``: an object with ``calc_control_command``."""

    def __init__(self, k1: float, k2: float, k3: float, e_tol: float) -> None:
        self.k1, self.k2, self.k3, self.e_tol = k1, k2, k3, e_tol

    def calc_control_command(
        self, x_diff: float, y_diff: float, theta: float, theta_goal: float
    ) -> tuple[bool, float, float, float, float]:
        bearing = np.arctan2(y_diff, x_diff)
        inside = abs(x_diff) <= self.e_tol and abs(y_diff) <= self.e_tol
        if inside:
            return True, 0.0, 0.0, self.k3 * angle_mod(theta_goal - theta), bearing
        return False, self.k1 * x_diff, self.k2 * y_diff, angle_mod(bearing - theta), bearing


def python_loop(case: Case, config: Config, max_steps: int) -> int:
    """One robot, one step at a time, in plain Python as PythonRobotics' ``move_to_pose``
    loop is written (NumPy scalar calls, the trajectory kept in lists); the steps taken."""
    c = config.control
    law = LectureLaw(c.k1, c.k2, c.k3, c.e_tol)
    dt, r, half = config.kinematic.dt, config.robot.wheel_radius, config.robot.half_track
    x, y, theta = case.start[0], case.start[1], np.deg2rad(case.start[2])
    x_goal, y_goal, theta_goal = case.goal[0], case.goal[1], np.deg2rad(case.goal[2])
    yaw_tol = np.deg2rad(c.yaw_tol)
    x_traj, y_traj, v_traj, w_traj = [], [], [0.0], [0.0]
    steps = 0
    while steps < max_steps:
        x_traj.append(x)
        y_traj.append(y)
        x_diff, y_diff = x_goal - x, y_goal - y
        inside, xc, yc, wc, bearing = law.calc_control_command(x_diff, y_diff, theta, theta_goal)
        if inside and abs(angle_mod(theta_goal - theta)) <= yaw_tol:
            break
        v = np.cos(bearing) * xc + np.sin(bearing) * yc
        phi_r, phi_l = (v + half * wc) / r, (v - half * wc) / r
        largest = max(abs(phi_r), abs(phi_l))
        if largest > c.phi_norm:
            phi_r, phi_l = phi_r * c.phi_norm / largest, phi_l * c.phi_norm / largest
        v, w = r * (phi_r + phi_l) / 2, r * (phi_r - phi_l) / (2 * half)
        v_traj.append(v)
        w_traj.append(w)
        half_turn = 0.5 * w * dt
        chord = v * dt * (np.sin(half_turn) / half_turn if half_turn != 0.0 else 1.0)
        x = x + chord * np.cos(theta + half_turn)
        y = y + chord * np.sin(theta + half_turn)
        theta = angle_mod(theta + 2 * half_turn)
        steps += 1
    return steps


def best_of(repeats: int, job: Callable[[], int]) -> tuple[float, int]:
    """(best CPU time of this process, work units) over ``repeats`` calls of ``job``: CPU
    time, as other work on the machine stretches the wall clock."""
    best, units = math.inf, 0
    for _ in range(repeats):
        start = time.process_time()
        units = job()
        best = min(best, time.process_time() - start)
    return best, units


def python_reference(config: Config, cases: tuple[Case, ...], repeats: int) -> float:
    """Steps per CPU second of :func:`python_loop` over ``cases`` (one core)."""
    limit = round(config.run.time_limit / config.kinematic.dt)
    seconds, steps = best_of(repeats, lambda: sum(python_loop(c, config, limit) for c in cases))
    rate = steps / seconds
    print(
        f"plain-Python loop (PythonRobotics style)   {rate:12,.0f} steps/s  ({steps} steps; "
        "1 core, CPU time)"
    )
    return rate


def engine_speed(config: Config, cases: tuple[Case, ...], repeats: int, reference: float) -> None:
    """Robot-steps per second of the vectorized engine on this core, both formulations."""
    from posectl.cases import case_poses
    from posectl.compiled import loop_settings, run_robots
    from posectl.jobs import kernel_params
    from posectl.sweep.groups import Batch

    copies = max(1, 10_000 // len(cases))
    robots = list(cases) * copies
    starts, goals = case_poses(robots)
    n = len(robots)
    for formulation in ("pinv", "ik"):
        # the engine's own columns for these runs (as posectl sweep builds them)
        batch = Batch(np.arange(n), [config.updated({"control": {"formulation": formulation}})] * n,
                      robots)  # fmt: skip
        lecture, params, flags = kernel_params(batch.configs)
        settings = loop_settings(batch.configs)
        run_robots(lecture, starts[:4], goals[:4], params[:4], settings[:4], flags)
        best = math.inf
        steps = 0.0
        for _ in range(repeats):
            start = time.process_time()
            out = run_robots(lecture, starts, goals, params, settings, flags)
            best = min(best, time.process_time() - start)
            steps = float(out[:, 0].sum())
        rate = steps / best
        print(
            f"vectorized engine, {formulation:4s} (1 core, CPU time) {rate:12,.0f} robot-steps/s "
            f"({n} robots, {steps:,.0f} steps; {rate / reference:,.0f}x the plain loop)"
        )


def run_batch_speed(cases: tuple[Case, ...], robots: int, repeats: int, reference: float) -> None:
    """Robot-steps per CPU second of ``posectl.run_batch`` (the lecture law on the
    kinematic backend, defaults otherwise; the compiled executor where numba is
    installed) for ``robots`` robots (``cases`` repeated), and the ratio to the plain
    loop."""
    from posectl import run_batch
    from posectl.cases import case_poses
    from posectl.compiled import numba_ready

    config = load_config(overrides={"run": {"backend": "kinematic"}})
    starts, goals = case_poses(list(cases) * max(1, robots // len(cases)))
    run_batch(config, starts[:4], goals[:4])  # compiled (or loaded) before the clock
    seconds, steps = best_of(repeats, lambda: int(run_batch(config, starts, goals).steps.sum()))
    rate = steps / seconds
    executor = "compiled executor" if numba_ready() else "NumPy (drive_batch)"
    print(f"run_batch, N = {len(starts)}, {executor} (1 core, CPU time) {rate:12,.0f} "
          f"robot-steps/s ({steps:,} steps; {rate / reference:,.0f}x the plain loop)")  # fmt: skip


def _worker_batch(robots: int, seed: int) -> tuple[int, float]:
    """What one of a sweep's worker processes does with a MuJoCo chunk: a batch of
    ``robots`` (``random:ROBOTS:SEED``) on one thread, every start settled anew; its
    control steps and the CPU seconds it took."""
    from posectl.backends.mujoco import clear_settled, from_config
    from posectl.evaluate.runs import case_config
    from posectl.jobs import run_batch

    base = load_config(overrides={"run": {"backend": "mujoco", "time_limit": 30.0}})
    configs = [case_config(base, case) for case in resolve_suite(f"random:{robots}:{seed}").cases]
    starts = np.vstack([config.start.as_row() for config in configs])
    goals = np.vstack([config.goal.as_row() for config in configs])
    clear_settled()
    cpu = time.process_time()
    backend = from_config(base, threads=1)
    try:
        result = run_batch(base, starts, goals, traces=True, backend=backend)
    finally:
        backend.close()
    return int(result.steps.sum()), time.process_time() - cpu


def mujoco_batch_against_single(single_suite: str, sizes: tuple[int, ...], repeats: int) -> None:
    """Control steps per second, per CPU second (this process, all its threads) and on
    the wall clock: ``posectl run`` on MuJoCo one case after the other (the reference),
    the physics alone (the ten ``mj_step`` of a control step of the single model: the
    most a batch of one model per robot can reach per core), and batches of each size
    through the same loop on every core, the sweep's batch size among them: robots
    packed 32 to a MuJoCo model (``MujocoBackend``'s default); for the sweep's size
    also on one thread (as each of a sweep's worker processes runs its batches) and
    with one robot to a model. Best of ``repeats``, taken in turn; MuJoCo's models are
    compiled in the first."""
    import mujoco

    from posectl.backends.mujoco import GROUP_ROBOTS, clear_settled, from_config, settle
    from posectl.evaluate.runs import case_config
    from posectl.geometry import Pose
    from posectl.jobs import run, run_batch
    from posectl.sweep.mujoco_batch import BATCH_ROBOTS

    base = load_config(overrides={"run": {"backend": "mujoco", "time_limit": 30.0}})
    single_cases = resolve_suite(single_suite).cases

    def single() -> int:
        return sum(run(case_config(base, case)).steps for case in single_cases)

    plant = from_config(base)
    state = mujoco.MjData(plant.model)

    def physics() -> int:  # one robot, driving: the ten mj_step of each control step
        settle(plant.model, state, Pose(0.0, 0.0, 0.0))
        state.ctrl[:] = (8.0, 6.0)
        for _ in range(2000):
            mujoco.mj_step(plant.model, state, nstep=plant.substeps)
        return 2000

    def batch(n: int, group: int = GROUP_ROBOTS, cores: int | None = None) -> Callable[[], int]:
        configs = [case_config(base, case) for case in resolve_suite(f"random:{n}:1").cases]
        starts = np.vstack([config.start.as_row() for config in configs])
        goals = np.vstack([config.goal.as_row() for config in configs])

        def job() -> int:
            clear_settled()  # every start settled anew, as a single run settles it
            backend = from_config(base, threads=cores, group=group)
            try:
                result = run_batch(base, starts, goals, traces=True, backend=backend)
                threads[n, group, cores] = backend.info()["threads"]
            finally:
                backend.close()
            return int(result.steps.sum())

        return job

    # (robots, robots to a model, threads: None for every core); the sweep's workers run
    # their batches on one thread each
    rows: list[tuple[int, int, int | None]] = [(n, GROUP_ROBOTS, None) for n in sizes]
    rows[sizes.index(BATCH_ROBOTS) + 1 : 0] = [(BATCH_ROBOTS, GROUP_ROBOTS, 1)]
    rows.append((BATCH_ROBOTS, 1, None))
    threads: dict[tuple[int, int, int | None], int] = {}
    jobs: dict[str, Callable[[], int]] = {"single": single, "physics": physics}
    jobs.update({str(row): batch(*row) for row in rows})
    best = {name: (0.0, 0.0) for name in jobs}  # (per CPU second, per wall second)
    # A sweep's two workers at once: two processes, each a batch of BATCH_ROBOTS on one
    # thread (their own CPU seconds; the processes are started before the rounds).
    workers = ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("forkserver"))
    best["workers"] = (0.0, 0.0)
    with workers:
        list(workers.map(_worker_batch, [4, 4], [1, 2]))  # started, models compiled
        for _ in range(repeats):
            for name, job in jobs.items():
                cpu, wall = time.process_time(), time.perf_counter()
                steps = job()
                rates = steps / (time.process_time() - cpu), steps / (time.perf_counter() - wall)
                best[name] = (max(best[name][0], rates[0]), max(best[name][1], rates[1]))
            wall = time.perf_counter()
            done = list(workers.map(_worker_batch, [BATCH_ROBOTS] * 2, [1, 2]))
            wall = time.perf_counter() - wall
            steps, cpu = sum(d[0] for d in done), sum(d[1] for d in done)
            best["workers"] = (max(best["workers"][0], steps / cpu),
                               max(best["workers"][1], steps / wall))  # fmt: skip
    cpu_1, wall_1 = best["single"]
    print(f"MuJoCo single-robot loop (posectl run)    {cpu_1:9,.0f} control steps per CPU second, "
          f"{wall_1:,.0f} per wall second ({single_suite}, one after the other)")  # fmt: skip
    cpu, _ = best["physics"]
    print(f"MuJoCo physics alone (10 mj_step a step)  {cpu:9,.0f} per CPU second "
          f"({cpu / cpu_1:.2f}x the loop: one model a robot's most per core)")  # fmt: skip
    for row in rows:
        n, group, cores = row
        cpu, wall = best[str(row)]
        count = threads[row]
        plural = "s" if count > 1 else ""
        label = f"MuJoCo batch of {n:<3d}, {min(group, n):2d} a model ({count} thread{plural})"
        used = ""
        if (n, group) == (BATCH_ROBOTS, GROUP_ROBOTS):
            used = "  <- the sweep's batch" + (", as each worker runs it" if cores == 1 else "")
        print(f"{label:47s} {cpu:9,.0f} per CPU second ({cpu / cpu_1:.2f}x per core), "
              f"{wall:,.0f} per wall second ({wall / wall_1:.2f}x){used}")  # fmt: skip
    cpu, wall = best["workers"]
    label = f"2 batches of {BATCH_ROBOTS} at once, 2 processes"
    print(f"{label:47s} {cpu:9,.0f} per CPU second ({cpu / cpu_1:.2f}x per core), "
          f"{wall:,.0f} per wall second ({wall / wall_1:.2f}x)  <- two sweep workers")  # fmt: skip


def chunk_cost() -> None:
    """Time, peak memory (tracemalloc) and pickled size of one chunk of each engine."""
    import pickle
    import tracemalloc

    from posectl.sweep.chunks import run_chunk

    for backend, engine, runs in (("kinematic", "vector", 20_000), ("mujoco", "mujoco-batch", 128),
                                  ("mujoco", "runs", 32)):  # fmt: skip
        base = load_config(overrides={"run": {"backend": backend}})
        plan = plan_sweep(base, resolve_suite("random:200:0"), grid=["k1=0.2:1.2:100"],
                          engine=engine, chunk_runs=runs)  # fmt: skip
        chunk = next(plan.chunks())
        run_chunk(chunk)  # compiled, cached, warm
        tracemalloc.start()
        start = time.perf_counter()
        result = run_chunk(chunk)
        elapsed = time.perf_counter() - start
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        sent, back = len(pickle.dumps(chunk)), len(pickle.dumps(result))
        print(f"chunk of {runs} runs, {engine} engine: {elapsed:.2f} s, peak {peak / 2**20:.1f} MB "
              f"allocated, task {sent / 1024:.0f} kB out, {back / 1024:.0f} kB back "
              f"({back / runs:.0f} bytes per run)")  # fmt: skip


def dask_against_local(base: Config, suite_name: str, grid: list[str]) -> None:
    """Wall time of one sweep on 2 local processes and through a 2-worker LocalCluster."""
    try:
        from distributed import LocalCluster
    except ImportError:
        print("dask: not installed (pip install 'posectl[dask]')")
        return
    from posectl.sweep.chunks import run_chunk

    plan = plan_sweep(base, resolve_suite(suite_name), grid=grid)
    run_chunk(next(plan.chunks()))  # its loop compiled and cached on disk: neither side pays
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
    parser.add_argument(
        "--kinematic",
        action="store_true",
        help="only the kinematic figures: the plain loop, the engine, run_batch",
    )
    args = parser.parse_args()
    repeats = 1 if args.quick else 3
    print(f"# posectl sweep speed (Python {platform.python_version()}, NumPy {np.__version__}, "
          f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f})")  # fmt: skip
    kinematic = load_config(
        overrides={"run": {"backend": "kinematic"}, "control": {"tolerance": "square"}}
    )
    cases = resolve_suite("random:20:0" if args.quick else "random:100:0").cases
    reference = python_reference(kinematic, cases, repeats)
    engine_speed(load_config(overrides={"run": {"backend": "kinematic"}}), cases, repeats,
                 reference)  # fmt: skip
    run_batch_speed(cases, 10_000 if args.quick else 100_000, repeats, reference)
    if args.kinematic:
        return
    from posectl.sweep.mujoco_batch import BATCH_ROBOTS

    mujoco_batch_against_single(
        "random:16:1" if args.quick else "random:64:1",
        tuple(sorted({16, BATCH_ROBOTS} if args.quick else {16, 64, BATCH_ROBOTS, 256})),
        1 if args.quick else 5,
    )
    chunk_cost()
    dask_against_local(
        kinematic, "random:50:0" if args.quick else "random:200:0", ["k1=0.2:1.2:10", "k3=0.5:5:10"]
    )


if __name__ == "__main__":
    main()
