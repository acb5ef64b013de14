"""posectl.gym: the Gymnasium environments, their vector env and the bridge both ways."""

from __future__ import annotations

import math
import warnings
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode

import posectl.gym
from posectl import load_config, run
from posectl.cases import REFERENCE_CASES, random_cases
from posectl.errors import ConfigError
from posectl.evaluate.bounds import tlb_time
from posectl.geometry import Pose
from posectl.gym import (
    ENV_ID,
    ControllerPolicy,
    PolicyController,
    PoseControlEnv,
    PoseControlVectorEnv,
    grade,
)
from posectl.gym.task import goal_vectors
from posectl.jobs import make_controller

gym.register_envs(posectl.gym)


def _lecture(env: Any) -> ControllerPolicy:
    unwrapped = env.unwrapped
    return ControllerPolicy(
        make_controller(unwrapped.config, unwrapped.backend.robot, unwrapped.backend), env
    )


@pytest.mark.parametrize("backend", ["kinematic", "mujoco"])
def test_check_env_passes_without_a_warning(backend: str) -> None:
    env = gym.make(ENV_ID, backend=backend, render_mode="rgb_array")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped, skip_render_check=False)
    env.close()
    assert [str(w.message) for w in caught] == []


def test_make_builds_the_registered_env_with_its_keywords() -> None:
    env = gym.make(ENV_ID, reward="sparse", action="twist")
    assert isinstance(env.unwrapped, PoseControlEnv)
    assert env.unwrapped.task.reward == "sparse" and env.unwrapped.task.action == "twist"
    config = env.unwrapped.config
    assert env.unwrapped.wheel_speed_limit == min(
        config.control.phi_norm, config.robot.max_wheel_speed
    )
    env.close()


def test_the_task_comes_from_the_config_as_posectl_run_has_it() -> None:
    control = {"e_tol": 0.05, "yaw_tol": 3.0, "phi_norm": 6.0}
    config = load_config(
        overrides={"run": {"time_limit": 7.0}, "kinematic": {"dt": 0.02}, "control": control}
    )
    env = PoseControlEnv(config=config)
    task = env.task
    assert (task.dt_s, task.time_limit_s, task.e_tol_m) == (0.02, 7.0, 0.05)
    assert task.yaw_tol_rad == pytest.approx(math.radians(3.0))
    assert env.wheel_speed_limit == min(6.0, config.robot.max_wheel_speed)
    env.reset(seed=1)
    _, _, terminated, truncated, info = env.step(np.zeros(2))
    assert info["time_s"] == pytest.approx(0.02)
    steps = 1
    while not (terminated or truncated):
        _, _, terminated, truncated, info = env.step(np.zeros(2))
        steps += 1
    assert truncated and not terminated and steps == round(7.0 / 0.02)
    env.close()


def test_bad_keywords_and_options_are_one_line_config_errors() -> None:
    with pytest.raises(ConfigError, match="reward 'fast'"):
        PoseControlEnv(reward="fast")
    with pytest.raises(ConfigError, match="action 'torque'"):
        PoseControlEnv(action="torque")
    with pytest.raises(ConfigError, match="backend 'gazebo'"):
        PoseControlEnv(backend="gazebo")
    env = PoseControlEnv()
    with pytest.raises(ConfigError, match=r"options\['start'\]: shape"):
        env.reset(options={"start": (1.0, 2.0)})
    with pytest.raises(ConfigError, match="unknown"):
        env.reset(options={"speed": 3})
    with pytest.raises(ConfigError, match="out of range"):
        env.reset(options={"goal": (1e9, 0.0, 0.0)})
    env.close()


def test_seeded_resets_draw_the_random_suites_cases_in_turn() -> None:
    env = PoseControlEnv()
    cases = random_cases(3, 42)
    for index, case in enumerate(cases):
        observation, _ = env.reset(seed=42 if index == 0 else None)
        start = Pose.from_deg(*case.start).as_row()
        goal = Pose.from_deg(*case.goal).as_row()
        np.testing.assert_allclose(observation["achieved_goal"], goal_vectors(start)[0])
        np.testing.assert_allclose(observation["desired_goal"], goal_vectors(goal)[0])
    env.close()


def test_options_set_start_and_goal_in_degrees() -> None:
    env = PoseControlEnv()
    observation, info = env.reset(options={"start": (1.0, 2.0, 90.0), "goal": (1.0, 2.0, 90.5)})
    np.testing.assert_allclose(observation["achieved_goal"], [1.0, 2.0, 0.0, 1.0], atol=1e-15)
    assert info["is_success"]  # within e_tol and yaw_tol (1 degree)
    env.close()


@pytest.mark.parametrize("case", REFERENCE_CASES, ids=lambda c: c.name)
def test_the_lecture_law_through_the_env_ends_where_posectl_run_ends(case: Any) -> None:
    config = load_config(overrides={"run": {"backend": "kinematic", "start": list(case.start),
                                            "goal": list(case.goal)}})  # fmt: skip
    result = run(config)
    env = gym.make(ENV_ID, config=config)
    observation, _ = env.reset(options={"start": case.start, "goal": case.goal})
    policy = _lecture(env)
    steps, terminated, truncated = 0, False, False
    while not (terminated or truncated):
        observation, _, terminated, truncated, info = env.step(policy(observation))
        steps += 1
    final = env.unwrapped.backend.ground_truth()[0]
    env.close()
    if result.reason == "reached":
        assert terminated and info["is_success"]
    assert result.reason in ("reached", "timeout")
    assert steps == result.steps
    assert info["time_s"] == pytest.approx(result.time_s, abs=1e-12)
    np.testing.assert_allclose(final, result.final.as_row()[0], atol=1e-9, rtol=0)


def test_compute_reward_on_a_batch_equals_the_step_rewards() -> None:
    for reward in ("dense", "sparse"):
        envs = PoseControlVectorEnv(8, reward=reward)
        observation, _ = envs.reset(seed=3, options={"start": (0.0, 0.0, 0.0)})
        envs.reset(options={"reset_mask": np.arange(8) < 4, "goal": (0.05, 0.0, 2.0)})
        rng = np.random.default_rng(0)
        achieved, desired, rewards, ends, infos = [], [], [], [], []
        for _ in range(30):
            observation, r, terminated, _, info = envs.step(rng.uniform(-1, 1, (8, 2)))
            achieved.append(observation["achieved_goal"])
            desired.append(observation["desired_goal"])
            rewards.append(r)
            ends.append(terminated)
            infos.append(info)
        a, d = np.stack(achieved), np.stack(desired)
        batch = envs.compute_reward(a, d, None)
        assert batch.shape == (30, 8)
        fresh = np.array([[info["time_s"][i] == 0.0 for i in range(8)] for info in infos])
        np.testing.assert_array_equal(batch[~fresh], np.stack(rewards)[~fresh])
        np.testing.assert_array_equal(envs.compute_terminated(a, d, None)[~fresh],
                                      np.stack(ends)[~fresh])  # fmt: skip
        # HER relabels: the goal achieved is a success, and a reward of 0 / -0 s
        assert envs.compute_terminated(a, a, None).all()
        assert np.all(envs.compute_reward(a, a, None) == 0.0)
        envs.close()


def test_the_dense_reward_is_minus_the_time_lower_bound_still_to_go() -> None:
    env = PoseControlEnv()
    observation, _ = env.reset(options={"start": (0.0, 0.0, 10.0), "goal": (2.0, 1.0, 120.0)})
    robot, limit = env.task.robot, env.wheel_speed_limit
    expected = tlb_time(Pose.from_deg(0, 0, 10), Pose.from_deg(2, 1, 120), robot, limit)
    reward = env.compute_reward(observation["achieved_goal"], observation["desired_goal"], {})
    assert float(reward) == pytest.approx(-expected, rel=1e-12)
    env.close()


def test_the_vector_env_from_make_vec_has_the_spaces_it_declares() -> None:
    envs = gym.make_vec(ENV_ID, 16, vectorization_mode="vector_entry_point")
    assert isinstance(envs, PoseControlVectorEnv)
    assert envs.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
    observation, info = envs.reset(seed=0)
    assert envs.observation_space.contains(observation)
    for _ in range(3):
        observation, reward, terminated, truncated, info = envs.step(envs.action_space.sample())
        assert envs.observation_space.contains(observation)
        assert reward.shape == (16,) and reward.dtype == np.float64
        assert terminated.shape == truncated.shape == (16,) and terminated.dtype == np.bool_
        assert info["is_success"].shape == (16,) and info["_is_success"].all()
    envs.close()


def test_the_vector_env_resets_an_ended_robot_at_the_next_step() -> None:
    config = load_config(overrides={"run": {"time_limit": 0.2}})
    envs = PoseControlVectorEnv(4, config=config)
    envs.reset(seed=5, options={"start": (1.0, 1.0, 0.0), "goal": (3.0, 1.0, 0.0)})
    # robot 0 starts at its goal: it ends at its first step
    first = np.array([True, False, False, False])
    observation, _ = envs.reset(
        options={"reset_mask": first, "start": (0.0, 0.0, 0.0), "goal": (0.0, 0.0, 0.0)}
    )
    np.testing.assert_array_equal(observation["desired_goal"][1], [3.0, 1.0, 1.0, 0.0])
    forward = np.tile([1.0, 1.0], (4, 1))
    forward[0] = 0.0  # robot 0 stays at its goal
    _, _, terminated, truncated, _ = envs.step(forward)
    assert terminated.tolist() == [True, False, False, False] and not truncated.any()
    observation, reward, terminated, truncated, info = envs.step(forward)
    cases = random_cases(6, 5)  # cases 0-3, then 4 for the mask, 5 for the autoreset
    assert reward[0] == 0.0 and not terminated[0] and not truncated[0]
    assert info["time_s"][0] == 0.0 and info["time_s"][1] == pytest.approx(0.1)
    drawn = goal_vectors(Pose.from_deg(*cases[5].goal).as_row())[0]
    np.testing.assert_allclose(observation["desired_goal"][0], drawn)
    _, _, _, truncated, _ = envs.step(forward)
    _, _, _, truncated, _ = envs.step(forward)
    assert truncated.tolist() == [False, True, True, True]  # 4 steps of 0.05 s
    envs.close()


def test_the_vector_env_is_deterministic_for_a_seed() -> None:
    def rollout(seed: int) -> list[np.ndarray]:
        envs = PoseControlVectorEnv(32, config=load_config(overrides={"run": {"time_limit": 1.0}}))
        observation, _ = envs.reset(seed=seed)
        rng = np.random.default_rng(1)
        out = [observation["observation"]]
        for _ in range(60):  # past the time limit: every robot restarts once
            observation, reward, *_ = envs.step(rng.uniform(-1, 1, (32, 2)))
            out += [observation["observation"], reward]
        envs.close()
        return out

    first, again, other = rollout(7), rollout(7), rollout(8)
    for a, b in zip(first, again, strict=True):
        np.testing.assert_array_equal(a, b)
    assert not np.array_equal(first[-2], other[-2])


def test_a_policy_runs_as_a_posectl_controller_as_it_runs_in_the_env() -> None:
    config = load_config(overrides={"run": {"backend": "kinematic"}})
    envs = PoseControlVectorEnv(6, config=config)
    task = envs.task
    lecture = ControllerPolicy(make_controller(config, task.robot), envs)
    graded = grade(config, "random:6:11", lambda plant: PolicyController(lecture, task))
    direct = grade(config, "random:6:11")  # the lecture law itself, as the bench runs it
    assert graded.success_rate == direct.success_rate == 1.0
    for a, b in zip(graded.metrics, direct.metrics, strict=True):
        assert a.steps == b.steps
        assert a.position_error_m == pytest.approx(b.position_error_m, abs=1e-9)
    # the same policy in the vector env ends each case at the same step
    observation, _ = envs.reset(seed=11)
    lengths = np.zeros(6, dtype=int)
    ended = np.zeros(6, dtype=bool)
    for _ in range(2000):
        observation, _, terminated, truncated, _ = envs.step(lecture(observation))
        lengths += ~ended
        ended |= terminated | truncated
        if ended.all():
            break
    assert lengths.tolist() == [m.steps for m in direct.metrics]
    envs.close()


def test_rgb_array_frames_are_drawn_by_posectls_view() -> None:
    env = PoseControlEnv(render_mode="rgb_array")
    env.reset(options={"start": (0.0, 0.0, 0.0), "goal": (1.0, 0.5, 45.0)})
    first = env.render()
    for _ in range(10):
        env.step(np.array([1.0, 0.6]))
    later = env.render()
    assert first is not None and later is not None
    assert first.dtype == np.uint8 and first.ndim == 3 and first.shape[2] == 3
    assert first.shape == later.shape and not np.array_equal(first, later)
    env.close()


def test_human_rendering_draws_into_a_pyplot_figure() -> None:
    import matplotlib.pyplot as plt

    env = PoseControlEnv(render_mode="human")
    before = len(plt.get_fignums())
    env.reset(seed=0)
    env.step(np.array([0.5, 0.5]))
    assert len(plt.get_fignums()) == before + 1
    env.close()
    assert len(plt.get_fignums()) == before


def test_the_mujoco_vector_env_restarts_one_robot_and_leaves_the_other_alone() -> None:
    def poses(reset_second: bool) -> np.ndarray:
        envs = PoseControlVectorEnv(2, backend="mujoco")
        envs.reset(options={"start": (0.0, 0.0, 0.0), "goal": (2.0, 1.0, 0.0)})
        action = np.array([[0.8, 0.4], [0.5, 0.9]])
        for step in range(6):
            if step == 3 and reset_second:
                observation, _ = envs.reset(options={"reset_mask": np.array([False, True]),
                                                     "start": (5.0, 5.0, 90.0)})  # fmt: skip
                np.testing.assert_allclose(observation["achieved_goal"][1], [5, 5, 0, 1],
                                           atol=2e-3)  # fmt: skip
            observation, *_ = envs.step(action)
        envs.close()
        return np.asarray(observation["achieved_goal"])

    plain, restarted = poses(False), poses(True)
    np.testing.assert_allclose(restarted[0], plain[0], atol=1e-9)
    assert not np.allclose(restarted[1], plain[1])


def test_the_mujoco_vector_env_steps_its_robots_like_single_envs() -> None:
    envs = PoseControlVectorEnv(3, backend="mujoco")
    starts = [(0.0, 0.0, 0.0), (1.0, -1.0, 45.0), (-2.0, 0.5, 180.0)]
    envs.reset(seed=0, options={"start": starts, "goal": (3.0, 3.0, 0.0)})
    actions = np.array([[0.8, 0.4], [0.5, 0.9], [-0.3, 0.7]])
    for _ in range(5):
        vector, *_ = envs.step(actions)
    envs.close()
    for i, start in enumerate(starts):
        env = PoseControlEnv(backend="mujoco")
        env.reset(options={"start": start, "goal": (3.0, 3.0, 0.0)})
        for _ in range(5):
            single, *_ = env.step(actions[i])
        env.close()
        np.testing.assert_allclose(vector["observation"][i], single["observation"], atol=1e-9)


def test_grade_measures_each_case_as_posectl_bench_does() -> None:
    from posectl.bench import parse_settings, resolve_suite, run_bench

    config = load_config(overrides={"run": {"backend": "kinematic"}})
    for law in ("lecture", "fastest"):
        setting = config.updated({"control": {"law": law}})
        graded = grade(setting, "random:4:2")
        bench = run_bench(resolve_suite("random:4:2"), parse_settings([], setting), jobs=1)
        for ours, theirs in zip(graded.metrics, bench.results, strict=True):
            assert (ours.reason, ours.steps) == (theirs.metrics.reason, theirs.metrics.steps)
            assert ours.time_over_tlb == pytest.approx(theirs.metrics.time_over_tlb, rel=1e-12)
            assert ours.position_error_m == pytest.approx(theirs.metrics.position_error_m, abs=1e-9)
