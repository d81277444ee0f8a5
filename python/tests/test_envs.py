"""The Gymnasium environments: the checker, the registry, resets, steps, images."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import tawdi
from tawdi.envs import ExcavationEnv, ReachingEnv

IDS = ["tawdi/Reaching-v0", "tawdi/Excavation-v0"]


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("render_mode", [None, "rgb_array"])
def test_gymnasiums_own_checker_passes(env_id, render_mode):
    env = gymnasium.make(env_id, render_mode=render_mode).unwrapped
    check_env(env, skip_render_check=False)


@pytest.mark.parametrize("env_id,cls", [(IDS[0], ReachingEnv), (IDS[1], ExcavationEnv)])
def test_make_after_import_gives_the_task_with_its_horizon(env_id, cls):
    env = gymnasium.make(env_id)
    assert isinstance(env.unwrapped, cls)
    info = tawdi.task_info(env.unwrapped.task_name)
    assert env.spec.max_episode_steps == info["horizon"]
    assert env.observation_space.shape == (info["obs_dim"],)
    assert env.action_space.shape == (info["action_dim"],)


def test_resets_equal_the_rust_tasks_for_the_same_seeds(reaching_resets, excavation_resets):
    for env_id, expected in [(IDS[0], reaching_resets), (IDS[1], excavation_resets)]:
        env = gymnasium.make(env_id)
        for seed, obs0 in expected.items():
            obs, info = env.reset(seed=seed)
            assert obs.dtype == np.float32
            np.testing.assert_array_equal(obs, obs0, err_msg=f"{env_id} seed {seed}")
            assert info["t"] == 0
        assert len({tuple(v) for v in expected.values()}) == len(expected), "the seeds give different states"


def test_an_unseeded_reset_follows_the_last_seed():
    env = gymnasium.make(IDS[0])
    env.reset(seed=3)
    a = [env.reset()[0] for _ in range(3)]
    env.reset(seed=3)
    b = [env.reset()[0] for _ in range(3)]
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a[0], a[1])


def test_the_return_is_the_task_achievement_and_info_has_the_metrics():
    env = gymnasium.make(IDS[1]).unwrapped
    obs, info = env.reset(seed=0)
    assert set(info) >= {"achievement", "moved_soil_kg", "deepest_cut_m", "depth_violation", "t"}
    expert = env.demonstrator("optimal")
    total, steps, done = 0.0, 0, False
    while not done:
        obs, reward, terminated, truncated, info = env.step(expert.act(obs))
        total += reward
        steps += 1
        done = terminated or truncated
        if not done:
            assert reward == 0.0
    assert truncated and not terminated and steps == tawdi.task_info("excavation")["horizon"]
    assert total == info["achievement"] == info["moved_soil_kg"]
    # The optimal demonstrator strips soil into the bin and cuts below the surface.
    assert info["moved_soil_kg"] > 1000 and info["deepest_cut_m"] > 0.5
    assert env.observation_space.contains(obs)


def expert_episode(env, name, seed):
    obs, _ = env.reset(seed=seed)
    expert = env.demonstrator(name)
    path, done = [obs], False
    while not done:
        action = expert.act(obs)
        assert np.all(np.abs(action) <= env.action_space.high), action
        obs, reward, terminated, truncated, info = env.step(action)
        path.append(obs)
        done = terminated or truncated
    return np.array(path), reward


def test_the_experts_act_through_the_environment_as_the_demonstrators_do():
    env = ReachingEnv()
    a, r_opt = expert_episode(env, "optimal", 5)
    b, again = expert_episode(env, "optimal", 5)
    np.testing.assert_array_equal(a, b)
    assert r_opt == again
    # The optimal demonstrator ends within its threshold of the goal, the
    # sub-optimal one short of it (reaching: R = −distance to the goal).
    threshold = tawdi.task_info("reaching")["optimal_threshold"]
    for seed in range(5):
        _, r_opt = expert_episode(env, "optimal", seed)
        _, r_sub = expert_episode(env, "sub_optimal", seed)
        assert r_opt > threshold > r_sub, (seed, r_opt, r_sub)
    # Its demonstrations in the rollout helper's arrays score the same way.
    taus = tawdi.rollout("reaching", "sub_optimal", seed=9, episodes=3)
    assert all(t.achievement < threshold for t in taus)


def test_render_draws_the_scene_and_follows_the_state():
    env = gymnasium.make(IDS[0], render_mode="rgb_array", width=320, height=240)
    env.reset(seed=0)
    first = env.render()
    assert first.shape == (240, 320, 3) and first.dtype == np.uint8
    for _ in range(10):
        env.step(np.array([1.0, 0.0], dtype=np.float32))
    assert not np.array_equal(env.render(), first)
    assert (first == 255).all(axis=2).any(), "the white point is drawn"
    assert ReachingEnv().render() is None, "no image without render_mode"
