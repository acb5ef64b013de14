"""N P3DX robots in ONE MuJoCo model: what it costs and whether it gives the single runs' results.

The research behind ``MujocoBackend`` (``backends/mujoco/backend.py``), which packs
its robots 16 to a model (``backends/mujoco/packed.py``): instead of one ``MjData`` per
robot, one ``MjModel`` with N copies of the robot's bodies (``mujoco.MjSpec``: each copy
of the shipped P3DX's ``chassis`` subtree, its free joint and its two motors attached
under the prefix ``rK/``) on the one floor, robot-robot contacts off, so that one
``mj_step`` advances all N and MuJoCo's fixed cost per call is shared. :func:`multi_model`
builds the variants measured here (the backend's is islands off, floor pairs):
robot-robot contacts off either by contype bits (the robots' collision geoms get
``contype = 2``, ``conaffinity = 1``: each touches the floor, ``contype = conaffinity =
1``, never another robot) or by explicit floor ``<pair>``s.

It prints, in one run:

1. **Cost**: CPU µs per robot per control step (the ten ``mj_step`` of a 50 ms step at
   5 ms) of the combined model for N = 1, 8, 32, 128, one thread, then with MuJoCo's
   thread pool (``mujoco.mju_threadpool``: islands solved in parallel), against the
   single robot's own model (the shipped one, as ``posectl run`` steps it), and against
   ``posectl run``'s whole control step (the reference cases, run by the library, one
   after the other). Each for the options that matter: the constraint Jacobian (the
   shipped model's ``mjJAC_AUTO`` is dense below nv = 60, i.e. for fewer than 6 robots,
   sparse above) and constraint islands (on by default in MuJoCo 4; ``mjDSBL_ISLAND``
   turns them off). Best of ``--repeats``, CPU time of the process and its threads.
2. **Equality**: the wheel targets of a ``posectl run --backend mujoco --out DIR`` of
   each reference case (``trace.csv``: ``phi_r_n``, ``phi_l_n`` per control step) are
   replayed open loop into (a) the single robot's model (a check: it must give the
   trace's poses bit for bit) and (b) one robot each of a combined model (the 14 cases,
   each case 9 times for N = 126), every robot reset exactly as the single run's
   (``settle``: placed, settled, put back at its start; its positions,
   velocities, warm start and controls copied into its rows of the combined MjData), or
   settled in the combined model itself. For each variant: how many robots end bit for
   bit on the trace's final pose, the largest final-pose and all-run pose differences
   (x, y metres; yaw radians).
3. **Closed loop**: ``MujocoBackend`` at 1, 4, 8, 16, 32 and all robots to a model
   behind posectl's loop (``drive_batch``), ``random:128:1`` and the reference cases:
   control steps per CPU second against the single loop, final poses against
   ``posectl run``'s.

    .venv/bin/python benchmarks/mujoco_multi.py [--quick] [--repeats 3]

The machine is shared (2 cores, other jobs): the ratios within one run are the figures to
trust.
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import NDArray

from posectl import load_config
from posectl.backends.mujoco.backend import (
    load_model,
    model_xml,
    settle,
    shift_free_joint,
    yaw_sine_cosine,
)
from posectl.bench import resolve_suite
from posectl.cases import Case
from posectl.config import Config

FloatArray = NDArray[np.float64]
JACOBIANS = {"auto": mujoco.mjtJacobian.mjJAC_AUTO, "dense": mujoco.mjtJacobian.mjJAC_DENSE,
             "sparse": mujoco.mjtJacobian.mjJAC_SPARSE}  # fmt: skip
NQ, NV, NU = 11, 10, 2  # one P3DX: free joint 7 + 4 hinges; 6 + 4 dofs; two motors
TYRES = ("right_tyre", "left_tyre", "caster_tyre")  # the geoms that touch the floor
SUBSTEPS = 10  # dt 0.05 s / physics_dt 0.005 s, the defaults


def configure(model: mujoco.MjModel, jacobian: str, islands: bool) -> mujoco.MjModel:
    """Set the Jacobian's form and islands on a compiled model (in place)."""
    model.opt.jacobian = JACOBIANS[jacobian]
    if islands:
        model.opt.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_ISLAND)
    else:
        model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_ISLAND)
    return model


def single_model(jacobian: str = "auto", islands: bool = True) -> mujoco.MjModel:
    """The shipped P3DX model, as ``posectl run`` compiles it (physics step 5 ms)."""
    return configure(load_model(0.005), jacobian, islands)


def multi_model(n: int, jacobian: str = "auto", islands: bool = True,
                pairs: bool = False) -> mujoco.MjModel:  # fmt: skip
    """One model with ``n`` P3DX robots (``r0/`` … ``r{n-1}/``) on the shipped model's floor.

    The parent is the shipped model without its robot (floor, light, options, defaults);
    each robot is the shipped model's ``chassis`` subtree attached with a prefix, its
    motors coming with it. Robot geoms that collide get ``contype = 2`` (the floor keeps
    1): a robot touches the floor, never another robot. With ``pairs`` no geom collides
    by its bits (contype = conaffinity = 0): each robot's three tyres get an explicit
    ``<pair>`` with the floor (MuJoCo's pair defaults are the geoms' mixed friction,
    solref, solimp, condim 3), which skips the broad phase.
    """
    xml = model_xml()
    parent = mujoco.MjSpec.from_string(xml)
    parent.delete(parent.body("chassis"))
    for actuator in list(parent.actuators):
        parent.delete(actuator)
    if pairs:
        parent.geom("floor").contype = parent.geom("floor").conaffinity = 0
    for k in range(n):
        child = mujoco.MjSpec.from_string(xml)
        for geom in child.geoms:
            if pairs:
                geom.contype = geom.conaffinity = 0
            elif geom.contype:
                geom.contype = 2  # conaffinity stays 1: the floor (contype 1) only
        parent.worldbody.add_frame().attach_body(child.body("chassis"), f"r{k}/", "")
        if pairs:
            for tyre in TYRES:
                parent.add_pair(geomname1="floor", geomname2=f"r{k}/{tyre}")
    model = parent.compile()
    model.opt.timestep = 0.005
    # Each robot's coordinates are a contiguous block of the shipped model's layout.
    for k in range(n):
        assert model.joint(f"r{k}/chassis").qposadr[0] == k * NQ
        assert model.joint(f"r{k}/chassis").dofadr[0] == k * NV
        assert model.actuator(f"r{k}/right_motor").id == k * NU
    return configure(model, jacobian, islands)


def poses_of(qpos: FloatArray, n: int) -> FloatArray:
    """(n, 3) chassis poses x, y, yaw from a qpos of n robots, read as the backend reads
    them (the free joint, ``math.atan2`` of the quaternion's yaw)."""
    block = qpos.reshape(n, NQ)
    sine, cosine = yaw_sine_cosine(block[:, 3], block[:, 4], block[:, 5], block[:, 6])
    yaw = np.array(list(map(math.atan2, sine.tolist(), cosine.tolist())))
    return np.column_stack([block[:, 0], block[:, 1], yaw])


# ---------------------------------------------------------------------------------------
# The reference runs: posectl run's traces


@dataclass
class Reference:
    """One ``posectl run`` of a case: its start, wheel targets and poses per step."""

    case: Case
    wheels: FloatArray  # (steps, 2): phi_r_n, phi_l_n, rad/s
    poses: FloatArray  # (steps + 1, 3): x, y, yaw after 0 … steps control steps


def posectl_run(case: Case, folder: Path) -> Reference:
    """``posectl run --backend mujoco`` of ``case`` into ``folder``, read back."""
    posectl = Path(sys.executable).with_name("posectl")
    start, goal = (",".join(f"{v:g}" for v in pose) for pose in (case.start, case.goal))
    subprocess.run([str(posectl), "run", "--backend", "mujoco", f"--start={start}",
                    f"--goal={goal}", "--out", str(folder)],
                   check=False, capture_output=True)  # fmt: skip
    with (folder / "trace.csv").open(newline="") as stream:
        rows = list(csv.DictReader(stream))
    wheels = np.array([[float(r["phi_r_n"]), float(r["phi_l_n"])] for r in rows])
    poses = np.array([[float(r["x"]), float(r["y"]), float(r["yaw"])] for r in rows])
    # Row i holds the pose after i steps and the targets sent then; the last row's
    # targets end the run (zero wheels or a last command never stepped).
    return Reference(case, wheels[:-1], poses)


def reset_single(case: Case) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """The single model and a state settled at the case's start, as ``posectl run``
    settles it."""
    model = load_model(0.005)
    data = mujoco.MjData(model)
    settle(model, data, case.start_pose)
    return model, data


def replay_single(ref: Reference, jacobian: str, islands: bool) -> FloatArray:
    """The single robot's model driven open loop by the trace's wheel targets: poses per step."""
    model, data = reset_single(ref.case)
    configure(model, jacobian, islands)
    poses = [poses_of(data.qpos, 1)[0]]
    for phi in ref.wheels:
        data.ctrl[:] = phi
        mujoco.mj_step(model, data, nstep=SUBSTEPS)
        poses.append(poses_of(data.qpos, 1)[0])
    return np.array(poses)


def load_rows(model: mujoco.MjModel, data: mujoco.MjData, refs: list[Reference]) -> None:
    """Each robot k of a combined model reset as ``refs[k]``'s single run: the single
    backend's settled state copied into its block of the combined MjData."""
    for k, ref in enumerate(refs):
        _, single = reset_single(ref.case)
        data.qpos[k * NQ : (k + 1) * NQ] = single.qpos
        data.qvel[k * NV : (k + 1) * NV] = single.qvel
        data.qacc_warmstart[k * NV : (k + 1) * NV] = single.qacc_warmstart
        data.ctrl[k * NU : (k + 1) * NU] = single.ctrl
    data.time = 0.0
    mujoco.mj_forward(model, data)


def settle_rows(model: mujoco.MjModel, data: mujoco.MjData, refs: list[Reference]) -> None:
    """Each robot reset in the combined model itself, as ``reset_pose`` does it one by
    one: placed level at wheel height, settled 0.25 s together, put back at its start."""
    mujoco.mj_resetData(model, data)
    radius = float(model.geom("r0/right_tyre").size[0])
    for k, ref in enumerate(refs):
        x, y, yaw = ref.case.start_pose.as_row()[0]
        data.qpos[k * NQ : k * NQ + 7] = (x, y, radius, math.cos(yaw / 2), 0, 0, math.sin(yaw / 2))
    mujoco.mj_forward(model, data)
    mujoco.mj_step(model, data, nstep=50)
    settled = poses_of(data.qpos, len(refs))
    for k, ref in enumerate(refs):
        x, y, yaw = ref.case.start_pose.as_row()[0]
        shift_free_joint(data.qpos[k * NQ : k * NQ + 7], x - settled[k, 0],
                         y - settled[k, 1], yaw - settled[k, 2])  # fmt: skip
    data.qvel[:] = 0.0
    data.ctrl[:] = 0.0
    data.time = 0.0
    mujoco.mj_forward(model, data)


@dataclass(frozen=True)
class Variant:
    """The MuJoCo options of a combined model."""

    jacobian: str = "auto"
    islands: bool = True
    pairs: bool = False
    threads: int = 0  # > 1: MuJoCo's thread pool on the MjData

    def model(self, n: int) -> mujoco.MjModel:
        return multi_model(n, self.jacobian, self.islands, self.pairs)

    def data(self, model: mujoco.MjModel) -> mujoco.MjData:
        data = mujoco.MjData(model)
        if self.threads > 1:
            mujoco.mju_threadpool(data, self.threads)
        return data

    def __str__(self) -> str:
        return (f"jacobian {self.jacobian:6s} islands {'on ' if self.islands else 'off'} "
                f"{'pairs ' if self.pairs else 'bits  '}"
                f"{f'{self.threads} threads' if self.threads > 1 else '1 thread '}")  # fmt: skip


def replay_multi(refs: list[Reference], variant: Variant, together: bool) -> list[FloatArray]:
    """All references at once in one combined model, each robot its own trace's targets
    (zero once its run has ended); each robot's poses per step of its run."""
    n = len(refs)
    model = variant.model(n)
    data = variant.data(model)
    (settle_rows if together else load_rows)(model, data, refs)
    steps = max(len(ref.wheels) for ref in refs)
    targets = np.zeros((steps, n, NU))
    for k, ref in enumerate(refs):
        targets[: len(ref.wheels), k] = ref.wheels
    poses = [poses_of(data.qpos, n)]
    for i in range(steps):
        data.ctrl[:] = targets[i].ravel()
        mujoco.mj_step(model, data, nstep=SUBSTEPS)
        poses.append(poses_of(data.qpos, n))
    track = np.array(poses)  # (steps + 1, n, 3)
    return [track[: len(ref.wheels) + 1, k] for k, ref in enumerate(refs)]


def differences(got: list[FloatArray], want: list[FloatArray]) -> str:
    """Bit-equal final poses and whole runs, largest final and all-run differences."""
    pairs = list(zip(got, want, strict=True))
    final = np.array([np.abs(g[-1] - w[-1]) for g, w in pairs])
    whole = np.array([np.abs(g - w).max(axis=0) for g, w in pairs])
    exact = sum(bool(np.array_equal(g[-1], w[-1])) for g, w in pairs)
    every = sum(bool(np.array_equal(g, w)) for g, w in pairs)
    return (f"bit-equal final {exact:3d}/{len(pairs)}, whole run {every:3d}/{len(pairs)}; "
            f"largest difference final {final[:, :2].max():.1e} m {final[:, 2].max():.1e} rad, "
            f"over the run {whole[:, :2].max():.1e} m {whole[:, 2].max():.1e} rad")  # fmt: skip


EQUALITY_VARIANTS = (Variant(), Variant("dense"), Variant("sparse"), Variant(islands=False),
                     Variant(pairs=True), Variant(islands=False, pairs=True))  # fmt: skip


def equality(refs: list[Reference], copies: int) -> None:
    print("\n2. Equality, open loop: each trace's wheel targets replayed; poses against "
          "posectl run's trace.csv (the dense single model's) and against the single model "
          "with the same Jacobian form")  # fmt: skip
    trace = [ref.poses for ref in refs]
    singles: dict[tuple[str, bool], list[FloatArray]] = {}
    for jacobian in ("auto", "sparse"):
        for islands in (True, False):
            got = singles[jacobian, islands] = [replay_single(r, jacobian, islands) for r in refs]
            label = f"single model, jacobian {jacobian:6s} islands {'on ' if islands else 'off'}"
            print(f"  {label:66s} vs trace: {differences(got, trace)}")
    for n_copies in (1, copies):
        many = refs * n_copies
        for variant in (*EQUALITY_VARIANTS, Variant(threads=len(os.sched_getaffinity(0)))):
            for together in (False, True) if variant == Variant() else (False,):
                got = replay_multi(many, variant, together)
                how = "settled together" if together else "reset as single"
                label = f"N={len(many):3d} one model, {variant} {how}"
                print(f"  {label:66s} vs trace: {differences(got, trace * n_copies)}")
                # the sparse single model (N >= 6 robots make auto sparse), same islands
                same = singles["sparse", variant.islands] * n_copies
                print(f"  {'':66s} vs single sparse: {differences(got, same)}")


# ---------------------------------------------------------------------------------------
# Cost


def commands(refs: list[Reference], n: int, steps: int) -> FloatArray:
    """(steps, n * 2) wheel targets: robot k replays reference k mod 14 from its start
    (cycled), so the robots drive as the reference runs do."""
    out = np.zeros((steps, n, NU))
    for k in range(n):
        wheels = refs[k % len(refs)].wheels
        out[:, k] = wheels[np.arange(steps) % len(wheels)]
    return out.reshape(steps, n * NU)


def time_model(model: mujoco.MjModel, variant: Variant, n: int, targets: FloatArray,
               refs: list[Reference], repeats: int) -> tuple[float, float]:  # fmt: skip
    """Best CPU and wall µs per robot per control step over ``repeats``."""
    best_cpu = best_wall = math.inf
    for _ in range(repeats):
        data = variant.data(model)
        load_rows(model, data, [refs[k % len(refs)] for k in range(n)])
        cpu, wall = time.process_time(), time.perf_counter()
        for row in targets:
            data.ctrl[:] = row
            mujoco.mj_step(model, data, nstep=SUBSTEPS)
        cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
        best_cpu = min(best_cpu, cpu * 1e6 / (n * len(targets)))
        best_wall = min(best_wall, wall * 1e6 / (n * len(targets)))
    return best_cpu, best_wall


def posectl_loop(refs: list[Reference], repeats: int) -> float:
    """CPU µs per control step of ``posectl run`` (the library's run, no files), the
    reference cases one after the other; best of ``repeats``."""
    from posectl.evaluate.runs import case_config
    from posectl.jobs import run

    base = load_config(overrides={"run": {"backend": "mujoco"}})
    best = math.inf
    for _ in range(repeats):
        cpu, steps = time.process_time(), 0
        for ref in refs:
            steps += run(case_config(base, ref.case)).steps
        best = min(best, (time.process_time() - cpu) * 1e6 / steps)
    return best


COST_VARIANTS = (Variant(), Variant("dense"), Variant(islands=False), Variant(pairs=True),
                 Variant(islands=False, pairs=True))  # fmt: skip


def cost(refs: list[Reference], sizes: tuple[int, ...], steps: int, repeats: int) -> float:
    """Section 1; returns the single loop's µs per control step."""
    cpus = len(os.sched_getaffinity(0))
    loop = posectl_loop(refs, repeats)
    print("1. Cost: CPU µs per robot per control step (10 mj_step), best of "
          f"{repeats}; {steps} control steps each (128 robots: a quarter)")  # fmt: skip
    print(f"  {'posectl run, whole control step (reference cases)':66s} {loop:6.1f} µs  (1.00x)")
    for jacobian, islands in (("auto", True), ("sparse", True), ("auto", False)):
        model = configure(single_model(), jacobian, islands)
        c, _ = time_model(model, Variant(), 1, commands(refs, 1, steps), refs, repeats)
        label = f"single robot's model, jacobian {jacobian}, islands {'on' if islands else 'off'}"
        print(f"  {label:66s} {c:6.1f} µs  ({loop / c:.2f}x the loop)")
    for n in sizes:
        targets = commands(refs, n, steps if n <= 32 else max(steps // 4, 50))
        for variant in (*COST_VARIANTS, Variant(threads=cpus), Variant(pairs=True, threads=cpus)):
            if variant.jacobian == "dense" and n > 32:
                continue  # a dense J of 128 robots (nefc x 1280 doubles a step): see N = 32
            c, w = time_model(variant.model(n), variant, n, targets, refs, repeats)
            label = f"N={n:3d} one model, {variant}"
            print(f"  {label:66s} {c:6.1f} µs  ({loop / c:.2f}x the loop; wall {w:.1f} µs)")
    return loop


# ---------------------------------------------------------------------------------------
# Closed loop: the combined model as a backend of posectl's loop


def closed_loop(loop_us: float, n: int, repeats: int) -> None:
    """posectl's MuJoCo backend (``MujocoBackend``, the packed models of
    ``backends/mujoco/packed.py``) behind the one loop (``drive_batch``) for n robots of
    ``random:n:1`` (the sweep's suite) and for the reference cases, at several robots to
    a model (1: one MjData per robot): control steps per CPU second against the single
    loop, final poses against ``posectl run``'s of the same cases."""
    from posectl.backends.mujoco import MujocoBackend, clear_settled, from_config
    from posectl.evaluate.runs import case_config
    from posectl.jobs import run, run_batch

    base = load_config(overrides={"run": {"backend": "mujoco", "time_limit": 30.0}})

    def drive(backend: MujocoBackend, configs: list[Config]) -> tuple[int, FloatArray]:
        starts = np.vstack([c.start.as_row() for c in configs])
        goals = np.vstack([c.goal.as_row() for c in configs])
        try:
            result = run_batch(base, starts, goals, traces=True, backend=backend)
        finally:
            backend.close()
        return int(result.steps.sum()), result.final

    print(
        f"\n3. Closed loop (posectl's drive_batch, lecture law, record on, every CPU): control "
        f"steps per CPU second against the single loop's {1e6 / loop_us:,.0f} ({loop_us:.1f} µs "
        "a step); final poses against posectl run's"
    )
    for suite in (f"random:{n}:1", "reference"):
        configs = [case_config(base, case) for case in resolve_suite(suite).cases]
        singles = np.vstack([run(config).final.as_row() for config in configs])
        for group in sorted({min(g, len(configs)) for g in (1, 4, 8, 16, 32, len(configs))}):
            best, final = 0.0, singles
            for _ in range(repeats):  # models compiled in the first
                clear_settled()  # every start settled anew, as a single run settles it
                backend = from_config(base, group=group)
                cpu = time.process_time()
                steps, final = drive(backend, configs)
                best = max(best, steps / (time.process_time() - cpu))
            gap = np.abs(final - singles)
            gap[:, 2] = np.abs(np.remainder(gap[:, 2] + math.pi, 2 * math.pi) - math.pi)
            same = int(np.all(final == singles, axis=1).sum())
            print(f"  {suite:12s} {min(group, len(configs)):3d} robots a model "
                  f"{best:7,.0f} /CPU s ({best * loop_us / 1e6:.2f}x); final poses bit-equal "
                  f"{same}/{len(configs)}, largest difference {gap[:, :2].max():.1e} m "
                  f"{gap[:, 2].max():.1e} rad")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer steps, sizes and copies")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--sections", default="123", help="which of 1 (cost), 2 (equality), "
                        "3 (closed loop) to run, e.g. 13")  # fmt: skip
    args = parser.parse_args()
    print(f"MuJoCo {mujoco.__version__}, {len(os.sched_getaffinity(0))} CPUs, "
          f"load average {os.getloadavg()[0]:.1f}")  # fmt: skip
    with tempfile.TemporaryDirectory() as tmp:
        refs = [
            posectl_run(case, Path(tmp) / case.name) for case in resolve_suite("reference").cases
        ]
    print(f"{len(refs)} reference runs (posectl run --backend mujoco), "
          f"{sum(len(r.wheels) for r in refs)} control steps")  # fmt: skip
    repeats = 1 if args.quick else args.repeats
    sizes = (1, 8, 32) if args.quick else (1, 8, 32, 128)
    if "1" in args.sections:
        loop = cost(refs, sizes, 100 if args.quick else 400, repeats)
    else:
        loop = posectl_loop(refs, repeats)
    if "3" in args.sections:
        closed_loop(loop, 32 if args.quick else 128, repeats)
    if "2" in args.sections:
        equality(refs, 3 if args.quick else 9)


if __name__ == "__main__":
    main()
