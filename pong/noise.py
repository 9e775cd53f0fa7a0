"""Observation noise of thesis section 4.5: s' ~ N(s, sigma^2 I), sigma^2 = 0.015.

By default noisy values are not clipped (the noise model stays exactly Gaussian, so values can
leave [0, 1]); ``clip=True`` clips them to [0, 1] instead.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper
from stable_baselines3.common.vec_env.base_vec_env import VecEnvStepReturn

THESIS_NOISE_VARIANCE = 0.015


def add_observation_noise(
    obs: np.ndarray, rng: np.random.Generator, variance: float, clip: bool
) -> np.ndarray:
    """obs plus independent N(0, variance) noise on every entry (optionally clipped to [0, 1])."""
    noisy = obs + rng.normal(0.0, np.sqrt(variance), size=obs.shape)
    if clip:
        noisy = np.clip(noisy, 0.0, 1.0)
    return noisy.astype(np.float32)


def _noisy_space(space: spaces.Box, clip: bool) -> spaces.Box:
    low, high = (0.0, 1.0) if clip else (-np.inf, np.inf)
    return spaces.Box(low, high, shape=space.shape, dtype=np.float32)


class ObservationNoise(gym.ObservationWrapper):
    """Gymnasium wrapper adding Gaussian observation noise; seeded by ``seed`` (own generator)."""

    def __init__(
        self,
        env: gym.Env,
        variance: float = THESIS_NOISE_VARIANCE,
        clip: bool = False,
        seed: int | None = None,
    ):
        super().__init__(env)
        self.variance, self.clip = float(variance), bool(clip)
        self.noise_rng = np.random.default_rng(seed)
        self.observation_space = _noisy_space(env.observation_space, self.clip)

    def observation(self, observation: np.ndarray) -> np.ndarray:
        return add_observation_noise(observation, self.noise_rng, self.variance, self.clip)


class VecObservationNoise(VecEnvWrapper):
    """SB3 VecEnv wrapper adding Gaussian observation noise (also to terminal observations)."""

    def __init__(
        self,
        venv: VecEnv,
        variance: float = THESIS_NOISE_VARIANCE,
        clip: bool = False,
        seed: int | None = None,
    ):
        super().__init__(venv, observation_space=_noisy_space(venv.observation_space, clip))
        self.variance, self.clip = float(variance), bool(clip)
        self.noise_rng = np.random.default_rng(seed)

    def _noisy(self, obs: np.ndarray) -> np.ndarray:
        return add_observation_noise(obs, self.noise_rng, self.variance, self.clip)

    def reset(self) -> np.ndarray:
        return self._noisy(self.venv.reset())

    def step_wait(self) -> VecEnvStepReturn:
        obs, reward, done, infos = self.venv.step_wait()
        for i in np.flatnonzero(done):
            infos[i]["terminal_observation"] = self._noisy(infos[i]["terminal_observation"])
        return self._noisy(obs), reward, done, infos
