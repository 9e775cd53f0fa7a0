"""Speed benchmarks: the batched game's raw steps/s, the VecEnv with lean and full infos, and PPO
training steps/s of this project's setup against the previous setup and stable-baselines3's
defaults, each printed next to its baseline, all on one thread.

Rates are steps per CPU second of this process (``time.process_time``), so they measure one
thread's throughput even on a machine shared with other jobs; the wall-clock rate is printed
beside each PPO figure. The PPO setups are trained in alternating rounds and each one's best
round is reported.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np
import torch

from pong.agents import PREVIOUS_PPO_SETTINGS, PPOSettings, configure_torch, make_ppo
from pong.epd_pong import EPDPongEnv
from pong.game import BatchedPong
from pong.vec_env import make_vec_env

RAW_TARGET = 1_000_000
PPO_TARGET = 60_000


@dataclass(frozen=True)
class Rate:
    """Steps per CPU second and per wall second of one measurement."""

    cpu: float
    wall: float


@contextmanager
def _validate_args(value: bool) -> Iterator[None]:
    """torch.distributions argument checks on or off, restored afterwards."""
    Distribution = torch.distributions.Distribution
    before = Distribution._validate_args
    Distribution.set_default_validate_args(value)
    try:
        yield
    finally:
        Distribution.set_default_validate_args(before)


def _rate(steps: int, fn: Callable[[], object]) -> Rate:
    cpu, wall = time.process_time(), time.perf_counter()
    fn()
    return Rate(steps / (time.process_time() - cpu), steps / (time.perf_counter() - wall))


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

    return _rate(steps * n_envs, loop).cpu


def vec_env_steps_per_s(
    n_envs: int = 256, steps: int = 1000, seed: int = 0, full_info: bool = False
) -> float:
    """Env steps/s of the SB3 VecEnv (auto-reset; lean or full infos), random play."""
    venv = make_vec_env(n_envs, seed=seed, full_info=full_info)
    venv.reset()
    actions = np.random.default_rng(seed).integers(0, 3, size=(steps, n_envs))
    return _rate(steps * n_envs, lambda: [venv.step(actions[t]) for t in range(steps)]).cpu


def single_env_steps_per_s(steps: int = 20_000, seed: int = 0) -> float:
    """Steps/s of one Gymnasium env stepped from Python (the unbatched baseline)."""
    env = EPDPongEnv()
    env.reset(seed=seed)
    actions = np.random.default_rng(seed).integers(0, 3, size=steps)

    def loop() -> None:
        for t in range(steps):
            if env.step(int(actions[t]))[2]:
                env.reset()

    return _rate(steps, loop).cpu


Trainer = Callable[[int], Rate]


def ppo_trainer(
    settings: PPOSettings, seed: int = 0, full_info: bool = False, validate_args: bool = False
) -> Trainer:
    """A PPO model on the batched VecEnv after one warm-up rollout and update; the function
    returned trains it for n more steps and gives the rate. ``full_info`` and ``validate_args``
    (torch's checks of distribution arguments) select the previous, slower path."""
    with _validate_args(validate_args):
        model = make_ppo(
            make_vec_env(settings.n_envs, seed=seed, full_info=full_info), settings, seed
        )
        model.learn(settings.n_envs * settings.n_steps)

    def train(timesteps: int) -> Rate:
        with _validate_args(validate_args):
            return _rate(timesteps, lambda: model.learn(timesteps, reset_num_timesteps=False))

    return train


def sb3_default_trainer(seed: int = 0) -> Trainer:
    """PPO with SB3's defaults on one plain env (DummyVecEnv of one env), after a warm-up."""
    from stable_baselines3 import PPO

    with _validate_args(True):
        model = PPO("MlpPolicy", EPDPongEnv(), seed=seed, device="cpu")
        model.learn(2048)

    def train(timesteps: int) -> Rate:
        with _validate_args(True):
            return _rate(timesteps, lambda: model.learn(timesteps, reset_num_timesteps=False))

    return train


def best_rates(trainers: dict[str, tuple[Trainer, int]], rounds: int = 2) -> dict[str, Rate]:
    """Train each (trainer, steps per round) in turn, round after round, so that a change of load
    on a shared machine hits every setup alike; each setup's best round."""
    rates: dict[str, list[Rate]] = {name: [] for name in trainers}
    for _ in range(rounds):
        for name, (train, steps) in trainers.items():
            rates[name].append(train(steps))
    return {name: max(r, key=lambda x: x.cpu) for name, r in rates.items()}


def _ppo_line(name: str, rate: Rate, note: str) -> str:
    return f"  {name:<26}{rate.cpu:>10,.0f} steps/s   (wall {rate.wall:>8,.0f})   {note}"


def run_benchmarks(quick: bool = False) -> dict[str, float]:
    """Run every benchmark on one thread and print each figure beside its baseline."""
    configure_torch()
    scale = 4 if quick else 1
    raw = raw_game_steps_per_s(steps=4000 // scale)
    lean = vec_env_steps_per_s(steps=1000 // scale)
    full = vec_env_steps_per_s(steps=1000 // scale, full_info=True)
    single = single_env_steps_per_s(steps=20_000 // scale)
    print("Batched game, 256 envs, one thread (steps per CPU second)")
    print(
        f"  raw game                  {raw:>10,.0f} steps/s   target {RAW_TARGET:,}   "
        f"ratio {raw / RAW_TARGET:.2f}x"
    )
    print(
        f"  SB3 VecEnv, lean infos    {lean:>10,.0f} steps/s   full infos {full:,.0f} steps/s   "
        f"ratio {lean / full:.1f}x"
    )
    print(
        f"  SB3 VecEnv, full infos    {full:>10,.0f} steps/s   single Gymnasium env "
        f"{single:,.0f} steps/s   ratio {full / single:.1f}x"
    )
    new = PPOSettings()
    old = PREVIOUS_PPO_SETTINGS
    steps = 131_072 // scale
    rates = best_rates(
        {
            "project": (ppo_trainer(new), steps),
            "previous": (ppo_trainer(old, full_info=True, validate_args=True), steps),
            "default": (sb3_default_trainer(), 4096 // (2 if quick else 1)),
        }
    )
    project, previous, default = rates["project"], rates["previous"], rates["default"]
    print("PPO training, one thread (steps per CPU second, best of 2 alternating rounds; wall")
    print("clock rate in brackets)")
    print(
        _ppo_line(
            "this project",
            project,
            f"{new.n_envs} envs x {new.n_steps} steps, batch {new.batch_size}, "
            f"{new.n_epochs} epochs, lean infos (target {PPO_TARGET:,})",
        )
    )
    print(
        _ppo_line(
            "previous setup",
            previous,
            f"{old.n_envs} envs x {old.n_steps} steps, batch {old.batch_size}, "
            f"{old.n_epochs} epochs, full infos, checked distributions",
        )
    )
    print(_ppo_line("SB3 defaults, one env", default, "n_steps 2048, batch 64, 10 epochs"))
    print(
        f"  ratios: this project / previous {project.cpu / previous.cpu:.2f}x, "
        f"this project / SB3 defaults {project.cpu / default.cpu:.1f}x, "
        f"previous / SB3 defaults {previous.cpu / default.cpu:.1f}x"
    )
    return {
        "raw_game": raw,
        "vec_env": lean,
        "vec_env_full_info": full,
        "single_env": single,
        "ppo_project": project.cpu,
        "ppo_previous": previous.cpu,
        "ppo_sb3_default": default.cpu,
    }
