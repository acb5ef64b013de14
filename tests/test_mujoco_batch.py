"""MuJoCo in batches: robots packed into MuJoCo models and stepped together, closed by
the one loop, end as they end alone (a batch of one): on the reference cases the same
reasons and steps, the same final poses (1e-6 m asked; about 1e-14 m measured), the same
traces."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from posectl import load_config
from posectl.backends.mujoco import MujocoBackend, from_config, settle
from posectl.bench import resolve_suite
from posectl.errors import BackendError
from posectl.evaluate.runs import case_config
from posectl.geometry import Pose
from posectl.jobs import make_controller, make_progress, run
from posectl.loop import drive_batch

ANGLES = ("yaw", "e_yaw", "theta", "yaw_true")  # trace columns that are angles, rad


# The reference cases for the ground truth; random ones for odometry, because the
# reference's (0, 0, 0) -> (2, 0, 180) ends with a dead-reckoned heading error of pi
# within the last bits, where a batch may turn the other way than the single run (the
# mirror image: the same reason, steps and errors). Dead reckoning feeds the last bits'
# differences back through the controller, and random:20:6 drives up to 900 m from the
# origin, where rounding is 1e-13 m: final poses differ by up to 2e-8 m there (the
# issue asks 1e-6 m), a measured wheel speed by 1.5e-6 rad/s.
@pytest.mark.parametrize(
    ("threads", "group", "localization", "suite", "close"),
    [(1, 16, "truth", "reference", 1e-11), (2, 4, "truth", "reference", 1e-11),
     (2, 8, "odometry", "random:20:6", 1e-6)],
)  # fmt: skip
def test_a_batch_ends_every_case_as_a_single_run_does(
    threads: int, group: int, localization: str, suite: str, close: float
) -> None:
    base = load_config(overrides={"run": {"backend": "mujoco", "time_limit": 40.0},
                                  "mujoco": {"localization": localization}})  # fmt: skip
    configs = [case_config(base, case) for case in resolve_suite(suite).cases]
    singles = [run(config) for config in configs]
    # The poses a single run drives between (the configuration's, headings wrapped).
    starts = np.vstack([config.start.as_row() for config in configs])
    goals = np.vstack([config.goal.as_row() for config in configs])
    backend = from_config(base, threads=threads, group=group)
    try:
        batch = drive_batch(backend, make_controller(base, backend.robot), goals, starts=starts,
                            time_limit=base.run.time_limit, progress=make_progress(base),
                            record=True)  # fmt: skip
    finally:
        backend.close()
    trace_bound = 10 * close if close > 1e-9 else 1e-9  # rad/s, N m, m, rad
    for i, single in enumerate(singles):
        name = configs[i].run.start, configs[i].run.goal
        assert batch.reason[i] == single.reason, name
        assert batch.steps[i] == single.steps, name
        final = single.final.as_row().reshape(3)
        if _mirrored(batch.final[i], final, configs[i]):
            continue  # the same run turned the other way at the goal (below)
        assert np.hypot(*(batch.final[i, :2] - final[:2])) < 1e-6, name
        assert abs(batch.final[i, 2] - final[2]) < 1e-6, name
        # A group's robots share the solver's iterations: the last bits differ, no more.
        assert np.abs(batch.final[i] - final).max() < close, name
        trace = batch.run(i).trace
        assert len(trace) == len(single.trace) == single.steps + 1, name
        assert trace.columns == single.trace.columns, name  # the MuJoCo extras too
        for column in trace.columns:
            gap = np.asarray(trace[column], dtype=float) - single.trace[column]
            if column in ANGLES:  # -pi and pi are one bearing (a goal straight behind)
                gap = np.remainder(gap + np.pi, 2 * np.pi) - np.pi
            assert np.abs(gap).max() < trace_bound, (name, column)
    assert batch.reached.sum() >= len(configs) - 2


def _mirrored(batch: np.ndarray, single: np.ndarray, config: Any) -> bool:
    """Whether a batch's final pose is the mirror image of its single run's about the
    start's heading line, for a goal straight ahead turned round (the reference's u-turn,
    (0, 0, 0) -> (2, 0, 180)): the last turn starts at a heading error of pi within the
    last bits, where a 1e-14 difference picks the side (seen on MuJoCo 4.2 with groups
    of 16). Reason and steps are still the single run's; anything else is compared in
    full."""
    start, goal = config.start.as_row().reshape(3), config.goal.as_row().reshape(3)
    if not (start[1] == goal[1] == start[2] == 0.0 and abs(goal[2]) == np.pi):
        return False
    gap = batch - single * np.array([1.0, -1.0, -1.0])
    gap[2] = np.remainder(gap[2] + np.pi, 2 * np.pi) - np.pi
    return bool(np.abs(gap).max() < 1e-6 and abs(batch[1] - single[1]) > 1e-6)


@pytest.mark.parametrize("group", [16, 2, 1])
def test_retired_robots_stand_still_while_the_others_go_on(group: int) -> None:
    base = load_config(overrides={"run": {"backend": "mujoco"}})
    backend = from_config(base, threads=2, group=group)
    try:
        backend.reset(np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]]))
        backend.command(np.full((3, 2), 5.0))
        backend.step()
        moved = backend.localize().copy()
        backend.retire(np.array([False, True, False]))
        backend.step()
        after = backend.localize()
        assert np.array_equal(after[1], moved[1])  # not simulated any more
        assert np.all(after[[0, 2], 0] > moved[[0, 2], 0])  # still driving
        assert backend.time == pytest.approx(2 * backend.dt)
        backend.retire(np.ones(3, dtype=bool))
        backend.step()  # nobody left: nothing to simulate
        assert np.array_equal(backend.localize(), after)
    finally:
        backend.close()
    backend.stop()  # after the close: nothing to command, no error
    with pytest.raises(BackendError, match="closed"):
        backend.step()


@pytest.mark.parametrize(
    ("law", "grid", "close"),
    [("lecture", ["k1=0.3:1.2:2", "k3=1:3:2"], 1e-9), ("polar", ["k_rho=1:3:2"], 1e-9),
     # fastest plans at the plant's wheel limits at every step, which carries the last
     # bits' differences further: 5e-11 m, 2e-7 degrees, 2e-6 degrees of total rotation
     ("fastest", ["e_tol=0.005:0.02:2"], 1e-5)],
)  # fmt: skip
def test_the_sweeps_batches_give_every_run_a_single_runs_metrics(
    law: str, grid: list[str], close: float
) -> None:
    from posectl.evaluate.metrics import MACHINE_DEPENDENT
    from posectl.sweep import plan_sweep
    from posectl.sweep.chunks import run_chunk

    base = load_config(overrides={"run": {"backend": "mujoco", "time_limit": 20.0},
                                  "control": {"law": law}})  # fmt: skip
    columns, one_by_one = {}, {}
    for engine in ("runs", "mujoco-batch"):
        plan = plan_sweep(base, resolve_suite("random:4:5"), grid=grid, engine=engine,
                          chunk_runs=16)  # fmt: skip
        (chunk,) = plan.chunks()
        result = run_chunk(chunk)
        columns[engine], one_by_one[engine] = result.columns, result.one_by_one
    single, batch = columns["runs"], columns["mujoco-batch"]
    for name in single:
        if name not in MACHINE_DEPENDENT and name != "wall_time_s":
            if single[name].dtype.kind == "f":
                assert np.allclose(single[name], batch[name], rtol=close, atol=close,
                                   equal_nan=True), name  # fmt: skip
            else:
                assert np.array_equal(single[name], batch[name]), name
    assert np.abs(single["position_error_m"] - batch["position_error_m"]).max() < 1e-9
    assert one_by_one == {"runs": len(single["steps"]), "mujoco-batch": 0}  # all in batches


def test_the_threads_do_not_change_a_batchs_results() -> None:
    base = load_config(overrides={"run": {"backend": "mujoco", "time_limit": 15.0}})
    configs = [case_config(base, case) for case in resolve_suite("random:24:3").cases]
    starts = np.vstack([config.start.as_row() for config in configs])
    goals = np.vstack([config.goal.as_row() for config in configs])
    results = []
    for threads in (1, 2):
        backend = from_config(base, threads=threads, group=5)
        assert backend.threads == threads
        try:
            results.append(drive_batch(backend, make_controller(base, backend.robot), goals,
                                       starts=starts, time_limit=base.run.time_limit,
                                       progress=make_progress(base)))  # fmt: skip
        finally:
            backend.close()
    one, two = results
    assert np.array_equal(one.steps, two.steps)
    assert np.array_equal(one.final, two.final)  # the same groups: bit for bit


def test_a_packed_model_has_the_single_models_contacts_and_refuses_a_world_that_moves() -> None:
    from posectl.backends.mujoco.packed import contact_parameters, packed_model

    single = from_config(load_config(overrides={"run": {"backend": "mujoco"}}))
    model = packed_model(single.model, single.xml, 3)
    assert model.nq == 3 * single.model.nq and model.nu == 3 * single.model.nu
    assert model.opt.timestep == single.model.opt.timestep
    ranges = np.tile(single.model.actuator_ctrlrange, (3, 1))
    assert np.array_equal(model.actuator_ctrlrange, ranges)
    assert not np.any(model.geom_contype) and not np.any(model.geom_conaffinity)
    floor = single.model.geom("floor").id
    tyres = ("right_tyre", "left_tyre", "caster_tyre")  # the P3DX's colliding geoms
    assert model.npair == 3 * len(tyres)
    for p in range(model.npair):  # each robot's tyres touch the floor as in the single model
        assert model.pair_geom1[p] == model.geom("floor").id
        name = model.geom(model.pair_geom2[p]).name
        assert name == f"r{p // 3}/{tyres[p % 3]}"
        wanted = contact_parameters(single.model, floor, single.model.geom(tyres[p % 3]).id)
        assert model.pair_dim[p] == wanted["condim"]
        for field in ("friction", "solref", "solreffriction", "solimp", "adhesion"):
            assert np.array_equal(getattr(model, f"pair_{field}")[p], wanted[field]), field
    _assert_packed_contacts_are_single(single, model, 3)
    moving = single.xml.replace(
        "<worldbody>",
        '<worldbody><body name="crate" pos="3 0 0.2">'
        '<freejoint/><geom type="box" size="0.1 0.1 0.1"/></body>',
        1,
    )
    with pytest.raises(BackendError, match="does not pack"):
        packed_model(single.model, moving, 2)


# Floors that MuJoCo mixes with the tyres in each of its ways: by priority, by solmix at
# equal priority (standard and direct solref), with a margin, a gap and adhesion. The
# packed model's pairs must give every contact the parameters the single model's bits give.
MIXED_FLOORS = (
    'priority="1" friction="0.7 0.01 0.0002" solref="0.03 0.9" solimp="0.8 0.9 0.002 0.4 3"',
    'solmix="3" friction="1.3 0.002 0.0003" solref="0.01 1.2" solimp="0.85 0.97 0.001 0.6 2"',
    'solmix="0" solref="-20000 -300" margin="0.002" gap="0.001" condim="4"',
    'margin="0.003" adhesion="2"',
    'priority="-1" friction="0.4 0.001 0.0001" adhesion="3"',
)


@pytest.mark.parametrize("floor", MIXED_FLOORS)
def test_packed_pairs_take_mujocos_own_mixing_of_the_contact_parameters(floor: str) -> None:
    import mujoco

    from posectl.backends.mujoco.packed import packed_model

    single = from_config(load_config(overrides={"run": {"backend": "mujoco"}}))
    if not hasattr(single.model, "geom_solmix"):  # MuJoCo 4.1 dropped the attribute
        floor = re.sub(r'solmix="[^"]*" ?', "", floor)
    stock = re.search(r'<geom name="floor"[^>]*/>', single.xml)
    assert stock is not None
    mixed = f'<geom name="floor" type="plane" size="0 0 0.05" contype="1" conaffinity="1" {floor}/>'
    xml = single.xml.replace(stock.group(0), mixed, 1)
    model = mujoco.MjModel.from_xml_string(xml)
    _assert_packed_contacts_are_single(single, packed_model(model, xml, 2), 2, model)


def _assert_packed_contacts_are_single(
    single: MujocoBackend, model: Any, robots: int, alone_model: Any = None
) -> None:
    """The contacts found by the single model's bits and by the packed model's pairs, a
    robot at rest on the floor in each: the same parameters on every contact."""
    import mujoco

    rest = mujoco.MjData(single.model)
    settle(single.model, rest, Pose(0.0, 0.0, 0.0))
    one = single.model if alone_model is None else alone_model
    alone = mujoco.MjData(one)
    alone.qpos[:] = rest.qpos
    mujoco.mj_forward(one, alone)
    data = mujoco.MjData(model)
    nq = one.nq
    for k in range(robots):
        data.qpos[k * nq : (k + 1) * nq] = rest.qpos
    mujoco.mj_forward(model, data)
    geoms = sorted(alone.contact.geom2.tolist())  # the floor is geom 0 in both
    assert alone.ncon == 3 and data.ncon == 3 * robots
    for k in range(robots):
        for i, geom in enumerate(geoms):
            name = f"r{k}/{one.geom(geom).name}"
            mine = [c for c in range(data.ncon) if model.geom(data.contact.geom2[c]).name == name]
            (c,) = mine
            j = alone.contact.geom2.tolist().index(geom)
            for field in ("dim", "friction", "solref", "solreffriction", "solimp", "mu",
                          "includemargin", "adhesion"):  # fmt: skip
                want = getattr(alone.contact, field)[j]
                got = getattr(data.contact, field)[c]
                assert np.array_equal(got, want), (name, field, i)


def test_a_batch_stops_stepping_in_every_thread_before_an_interrupt_leaves_step(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import threading

    from posectl.backends.mujoco import backend as batch_module

    real, started, finished = batch_module._step_groups, threading.Event(), []

    def step_groups(groups: list[object], nstep: int) -> None:
        if threading.current_thread() is threading.main_thread():
            assert started.wait(timeout=60)  # the other thread is stepping its groups
            raise KeyboardInterrupt
        started.set()
        real(groups, nstep)  # type: ignore[arg-type]
        finished.append(True)

    base = load_config(overrides={"run": {"backend": "mujoco"}})
    backend = from_config(base, threads=2, group=16)
    try:
        backend.reset(np.column_stack([np.arange(64.0), np.zeros(64), np.zeros(64)]))
        monkeypatch.setattr(batch_module, "_step_groups", step_groups)
        with pytest.raises(KeyboardInterrupt):
            backend.step()
        assert finished == [True]  # the pool's thread was done when step() raised
    finally:
        backend.close()


def test_a_group_gone_unstable_ends_the_batch_in_one_line_and_resets_where_robots_stand(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)  # MuJoCo writes its warning to ./MUJOCO_LOG.TXT
    base = load_config(overrides={"run": {"backend": "mujoco"},
                                  "mujoco": {"localization": "odometry"}})  # fmt: skip
    backend = from_config(base, threads=1)
    try:
        backend.reset(np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 1.0], [2.0, 0.0, -1.0]]))
        backend.command(np.array([[6.0, 5.0], [5.0, 6.0], [4.0, 4.0]]))
        for _ in range(20):
            backend.step()
        truth = backend.ground_truth().copy()
        assert np.abs(backend.localize() - truth).max() > 1e-6  # dead reckoning drifted
        backend.reset(None)  # where they truly stand, as the single backend resets
        assert np.allclose(backend.ground_truth(), truth, rtol=0, atol=1e-12)
        assert np.array_equal(backend.localize(), backend.ground_truth())
        with pytest.raises(ValueError, match=r"shape \(2, 2\): expected \(3, 2\)"):
            backend.command(np.zeros((2, 2)))
        backend.groups[0].data.qvel[10 + 6] = 1e30  # robot 1's right wheel: not finite soon
        with pytest.raises(BackendError, match="unstable") as failed:
            for _ in range(5):
                backend.step()
        assert "\n" not in str(failed.value)
    finally:
        backend.close()


def test_a_reset_is_the_single_runs_whether_its_start_was_settled_before_or_not() -> None:
    import mujoco

    from posectl.backends.mujoco import clear_settled

    base = load_config(overrides={"run": {"backend": "mujoco"}})
    starts = np.array([[0.3, -0.2, 2.1], [5.0, 4.0, -0.7], [0.3, -0.2, 2.1]])
    single = from_config(base)
    data = mujoco.MjData(single.model)
    wanted = []
    for row in starts:  # settled afresh in the single model
        settle(single.model, data, Pose.from_row(row))
        wanted.append(np.concatenate([data.qpos, data.qvel, data.qacc_warmstart]))
    single.close()
    clear_settled()
    for _ in range(2):  # settled anew, then kept
        backend = from_config(base, threads=1)
        try:
            backend.reset(starts)
            (group,) = backend.groups
            qpos, qvel, _, warm, _ = group.blocks
            for k in range(3):
                got = np.concatenate([qpos[k], qvel[k], warm[k]])
                assert np.array_equal(got, wanted[k]), k
        finally:
            backend.close()


def test_a_robots_measured_row_does_not_depend_on_how_many_are_measured() -> None:
    from posectl.backends.mujoco.backend import _ARRAY_ROBOTS, _measured_rows

    rng = np.random.default_rng(20)
    k = 2 * _ARRAY_ROBOTS  # measured on arrays; one by one, on floats
    chassis = rng.normal(size=(k, 7))
    chassis[:, 3:] /= np.linalg.norm(chassis[:, 3:], axis=1)[:, None]
    wheels, torques = rng.normal(size=(k, 2)), rng.normal(size=(k, 2))
    together = _measured_rows(chassis, wheels, torques)
    for i in range(k):
        alone = _measured_rows(chassis[i : i + 1], wheels[i : i + 1], torques[i : i + 1])
        assert np.array_equal(alone[0], together[i]), i
