"""Writes an MP4 of one episode with imageio-ffmpeg, for a scripted or a saved SB3 policy."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pong.epd_pong import EPDPongEnv
from pong.policies import follow_ball

SCRIPTED = ("follow", "random")


def episode_frames(
    policy: str = "follow", seed: int = 0, max_frames: int | None = None, deterministic: bool = True
) -> list[np.ndarray]:
    """RGB frames of one episode (the serve, then one per step) played by `policy`: 'follow',
    'random' or the path of a saved SB3 PPO model (fed the plain, noise-free state)."""
    kwargs = {} if max_frames is None else {"max_frames": max_frames}
    env = EPDPongEnv(render_mode="rgb_array", **kwargs)
    rng = np.random.default_rng(seed)
    model = None
    if policy not in SCRIPTED:
        if not Path(policy).exists():
            raise FileNotFoundError(f"policy file {policy} not found")
        from stable_baselines3 import PPO

        model = PPO.load(policy, device="cpu")
    obs, _ = env.reset(seed=seed)
    frames, done = [env.render()], False
    while not done:
        if model is not None:
            action = int(model.predict(obs, deterministic=deterministic)[0])
        elif policy == "follow":
            action = int(follow_ball(obs, env.params))
        else:
            action = int(rng.integers(0, 3))
        obs, _, done, _, _ = env.step(action)
        frames.append(env.render())
    return frames
