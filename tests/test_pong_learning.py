"""Real (short) PPO training with this project's setup improves play over the random policy."""

import numpy as np
import pytest
import torch

import pong
from pong.agents import PPOSettings, make_ppo
from pong.training import run_test


@pytest.mark.slow
def test_ppo_learns_to_return_the_ball():
    torch.set_num_threads(1)
    settings = PPOSettings()
    model = make_ppo(pong.make_vec_env(settings.n_envs, seed=0), settings, seed=0)
    test_env = pong.make_vec_env(100, seed=10_000)
    before = run_test(model, test_env, deterministic=False)
    model.learn(total_timesteps=300_000)
    after = run_test(model, test_env, deterministic=False)
    # an untrained policy loses within ~60 frames; returning the ball lengthens the game
    assert after["mean_length"] > 2 * before["mean_length"]
    assert after["reward_sum"] > before["reward_sum"] + 5
    assert np.sum(after["action_counts"]) > 0
