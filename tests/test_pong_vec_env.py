"""The batched VecEnv equals n single envs seeded seed + i, with DummyVecEnv auto-reset."""

import numpy as np
from stable_baselines3.common.vec_env import VecEnv

import pong


def test_vec_env_equals_single_envs():
    n, seed, steps = 5, 11, 700
    venv = pong.make_vec_env(n, seed=seed)
    assert isinstance(venv, VecEnv) and venv.num_envs == n
    singles = [pong.EPDPongEnv() for _ in range(n)]
    single_obs = np.array([env.reset(seed=seed + i)[0] for i, env in enumerate(singles)])
    np.testing.assert_array_equal(venv.reset(), single_obs)
    rng = np.random.default_rng(0)
    episodes_done = 0
    for _ in range(steps):
        actions = rng.integers(0, 3, size=n)
        obs, rewards, dones, infos = venv.step(actions)
        for i, env in enumerate(singles):
            s_obs, s_rew, s_term, s_trunc, s_info = env.step(int(actions[i]))
            assert rewards[i] == np.float32(s_rew) and dones[i] == (s_term or s_trunc)
            for key, value in s_info.items():
                assert infos[i][key] == value, key
            if s_term or s_trunc:
                episodes_done += 1
                np.testing.assert_array_equal(infos[i]["terminal_observation"], s_obs)
                s_obs, _ = env.reset()
            else:
                assert "terminal_observation" not in infos[i]
            np.testing.assert_array_equal(obs[i], s_obs)
    assert episodes_done > 3 * n  # auto-reset was exercised many times


def test_different_seeds_give_different_games():
    a = pong.make_vec_env(3, seed=0).reset()
    b = pong.make_vec_env(3, seed=1).reset()
    assert not np.array_equal(a[:, 3:5], b[:, 3:5])
    np.testing.assert_array_equal(a[1], pong.make_vec_env(1, seed=1).reset()[0])


def test_env_kwargs_reach_the_game():
    venv = pong.make_vec_env(2, seed=0, max_frames=3)
    venv.reset()
    for _ in range(2):
        _, _, dones, _ = venv.step(np.array([1, 1]))
        assert not dones.any()
    _, rewards, dones, infos = venv.step(np.array([1, 1]))
    assert dones.all() and (rewards == -1).all() and infos[0]["reward_frame_limit"] == -1
