"""The batched vector env behaves exactly like n single envs seeded seed + i."""

import numpy as np
import pytest
from stable_baselines3.common.vec_env import DummyVecEnv

from squatsim.envs.squat_to_stand import SquatToStandEnv
from squatsim.envs.vec_env import make_vec_env

KW = dict(omega=0.6, time_limit=1.0)
LEAN_END = {"terminal_observation", "TimeLimit.truncated", "success", "termination_reason",
            "nonfinite"}


def _dummy(n, seed):
    env = DummyVecEnv([lambda: SquatToStandEnv(**KW) for _ in range(n)])
    env.seed(seed)
    return env


@pytest.mark.slow
@pytest.mark.parametrize("full_info", [True, False])
def test_vector_env_equals_single_envs(full_info):
    n, seed = 5, 11
    vec, ref = make_vec_env(n, seed=seed, full_info=full_info, **KW), _dummy(n, seed)
    np.testing.assert_array_equal(vec.reset(), ref.reset())
    rng = np.random.default_rng(0)
    n_done = 0
    for _ in range(120):  # several auto-resets at 1 s episodes, plus falls
        action = rng.uniform(-1, 1, (n, 3)).astype(np.float32)
        o1, r1, d1, i1 = vec.step(action)
        o2, r2, d2, i2 = ref.step(action)
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(r1, r2)
        np.testing.assert_array_equal(d1, d2)
        for a, b, done in zip(i1, i2, d1):
            if done:
                n_done += 1
                np.testing.assert_array_equal(a["terminal_observation"], b["terminal_observation"])
                assert a["termination_reason"] == b["termination_reason"]
                assert a["success"] == b["success"]
            if full_info:
                np.testing.assert_array_equal(a["com"], b["com"])
                assert a["reward_effort"] == b["reward_effort"]
            else:  # lean: only what SB3 and the training's monitor read
                assert set(a) == (LEAN_END if done else set())
    assert n_done >= n


def test_different_seeds_differ_and_get_attr():
    a, b = make_vec_env(3, seed=1, **KW), make_vec_env(3, seed=2, **KW)
    assert not np.array_equal(a.reset(), b.reset())
    assert a.get_attr("omega") == [0.6, 0.6, 0.6]
    with pytest.raises(ValueError):
        make_vec_env(0)
