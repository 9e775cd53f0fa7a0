"""Scripted reference players acting on (batches of) observations."""

from __future__ import annotations

import numpy as np

from pong.game import DOWN, STAY, UP, PongParams


def follow_ball(
    obs: np.ndarray, params: PongParams | None = None, tolerance_px: float = 12.0
) -> np.ndarray:
    """Move the paddle towards the ball's height whenever they are more than tolerance_px apart.

    Letting the ball land off-centre gives angled returns, which beat the speed-limited opponent.
    """
    p = params or PongParams()
    obs = np.asarray(obs)
    gap = (obs[..., 2] - obs[..., 5]) * p.field_height
    return np.where(gap < -tolerance_px, UP, np.where(gap > tolerance_px, DOWN, STAY))


def random_actions(rng: np.random.Generator, n: int) -> np.ndarray:
    """Uniformly random actions for n games."""
    return rng.integers(0, 3, size=n)


def play_episodes(policy: str, n_episodes: int, seed: int = 0, **env_kwargs) -> dict:
    """Win rate, mean return and mean length of the first episode of n games for a scripted
    policy ('follow' or 'random')."""
    from pong.vec_env import make_vec_env

    venv = make_vec_env(n_episodes, seed=seed, **env_kwargs)
    rng = np.random.default_rng(seed)
    obs = venv.reset()
    active = np.ones(n_episodes, dtype=bool)
    returns, lengths = np.zeros(n_episodes), np.zeros(n_episodes)
    wins = np.zeros(n_episodes, dtype=bool)
    while active.any():
        if policy == "follow":
            actions = follow_ball(obs, venv.params)
        elif policy == "random":
            actions = random_actions(rng, n_episodes)
        else:
            raise ValueError(f"unknown scripted policy {policy!r}")
        obs, reward, done, infos = venv.step(actions)
        returns += np.where(active, reward, 0.0)
        for i in np.flatnonzero(done & active):
            lengths[i], wins[i] = infos[i]["frame"], infos[i]["agent_scored"]
        active &= ~done
    return {
        "win_rate": float(wins.mean()),
        "mean_return": float(returns.mean()),
        "mean_length": float(lengths.mean()),
    }
