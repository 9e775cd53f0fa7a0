"""Speed benchmarks: the batched game's raw steps/s and PPO training steps/s of this project's
setup against stable-baselines3's defaults, each printed next to its baseline."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
import torch

from pong.agents import PPOSettings, make_ppo
from pong.epd_pong import EPDPongEnv
from pong.game import BatchedPong
from pong.vec_env import make_vec_env

RAW_TARGET = 1_000_000
PPO_TARGET_RATIO = 10.0


def _rate(steps: int, fn: Callable[[], None]) -> float:
    start = time.perf_counter()
    fn()
    return steps / (time.perf_counter() - start)


def raw_game_steps_per_s(n_envs: int = 256, steps: int = 4000, seed: int = 0) -> float:
    """Game steps/s of BatchedPong (step, reset of finished games, observation), random play."""
    game = BatchedPong(n_envs)
    game.reset(np.arange(n_envs), rngs=[np.random.default_rng(seed + i) for i in range(n_envs)])
    actions = np.random.default_rng(seed).integers(0, 3, size=(steps, n_envs))

    def loop() -> None:
        for t in range(steps):
            _, done, _ = game.step(actions[t])
            finished = np.flatnonzero(done)
            if finished.size:
                game.reset(finished)
            game.observation()

    return _rate(steps * n_envs, loop)


def vec_env_steps_per_s(n_envs: int = 256, steps: int = 1000, seed: int = 0) -> float:
    """Env steps/s of the SB3 VecEnv (with info dicts and auto-reset), random play."""
    venv = make_vec_env(n_envs, seed=seed)
    venv.reset()
    actions = np.random.default_rng(seed).integers(0, 3, size=(steps, n_envs))
    return _rate(steps * n_envs, lambda: [venv.step(actions[t]) for t in range(steps)])


def single_env_steps_per_s(steps: int = 20_000, seed: int = 0) -> float:
    """Steps/s of one Gymnasium env stepped from Python (the unbatched baseline)."""
    env = EPDPongEnv()
    env.reset(seed=seed)
    actions = np.random.default_rng(seed).integers(0, 3, size=steps)

    def loop() -> None:
        for t in range(steps):
            if env.step(int(actions[t]))[2]:
                env.reset()

    return _rate(steps, loop)


def ppo_project_steps_per_s(timesteps: int = 262_144, seed: int = 0) -> float:
    """PPO training steps/s (rollouts and updates) with this project's batched setup."""
    settings = PPOSettings()
    model = make_ppo(make_vec_env(settings.n_envs, seed=seed), settings, seed)
    model.learn(settings.n_envs * settings.n_steps)  # warm-up iteration, not timed
    return _rate(timesteps, lambda: model.learn(timesteps, reset_num_timesteps=False))


def ppo_sb3_default_steps_per_s(timesteps: int = 6144, seed: int = 0) -> float:
    """PPO training steps/s with SB3's defaults on one plain env (DummyVecEnv of one env)."""
    from stable_baselines3 import PPO

    model = PPO("MlpPolicy", EPDPongEnv(), seed=seed, device="cpu")
    model.learn(2048)  # warm-up iteration, not timed
    return _rate(timesteps, lambda: model.learn(timesteps, reset_num_timesteps=False))


def run_benchmarks(quick: bool = False) -> dict[str, float]:
    """Run every benchmark on one thread and print each figure beside its baseline."""
    torch.set_num_threads(1)
    scale = 4 if quick else 1
    raw = raw_game_steps_per_s(steps=4000 // scale)
    vec = vec_env_steps_per_s(steps=1000 // scale)
    single = single_env_steps_per_s(steps=20_000 // scale)
    print("Batched game, 256 envs, one thread")
    print(
        f"  raw game          {raw:>12,.0f} steps/s   target {RAW_TARGET:,}   "
        f"ratio {raw / RAW_TARGET:.2f}x"
    )
    print(
        f"  SB3 VecEnv        {vec:>12,.0f} steps/s   single Gymnasium env "
        f"{single:,.0f} steps/s   ratio {vec / single:.1f}x"
    )
    project = ppo_project_steps_per_s(262_144 // scale)
    default = ppo_sb3_default_steps_per_s(6144 // (2 if quick else 1))
    print("PPO training, one thread")
    print(
        f"  this project      {project:>12,.0f} steps/s   SB3 defaults on one env "
        f"{default:,.0f} steps/s   ratio {project / default:.1f}x (target "
        f"{PPO_TARGET_RATIO:.0f}x)"
    )
    return {
        "raw_game": raw,
        "vec_env": vec,
        "single_env": single,
        "ppo_project": project,
        "ppo_sb3_default": default,
    }
