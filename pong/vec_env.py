"""Batched stable-baselines3 VecEnv: all games stepped together in numpy, auto-reset like
DummyVecEnv, and game i equal to a single :class:`EPDPongEnv` seeded with seed + i."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from stable_baselines3.common.vec_env import VecEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvStepReturn

from pong.game import BatchedPong, PongParams
from pong.render import draw_frame


class BatchedPongVecEnv(VecEnv):
    """n Pong games in one numpy batch (SB3 ``VecEnv``).

    Like DummyVecEnv: a finished game is reset at once, its last observation is in
    ``infos[i]["terminal_observation"]`` and the returned observation is the new serve.
    """

    def __init__(
        self, n_envs: int, render_mode: str | None = None, render_scale: int = 2, **params: Any
    ):
        self.params = PongParams(**params)
        self.game = BatchedPong(n_envs, self.params)
        self.render_mode = render_mode
        self.render_scale = int(render_scale)
        self._actions = np.full(n_envs, 1, dtype=np.int64)
        super().__init__(
            n_envs,
            spaces.Box(0.0, 1.0, shape=(6,), dtype=np.float32),
            spaces.Discrete(3),
        )

    def reset(self) -> np.ndarray:
        rngs = [
            seeding.np_random(s)[0] if s is not None else self.game.rngs[i]
            for i, s in enumerate(self._seeds)
        ]
        self.game.reset(np.arange(self.num_envs), rngs=rngs)
        self.reset_infos = [self.game.info(i) for i in range(self.num_envs)]
        self._reset_seeds()
        self._reset_options()
        return self.game.observation()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions, dtype=np.int64).reshape(self.num_envs)

    def step_wait(self) -> VecEnvStepReturn:
        game = self.game
        reward, done, terms = game.step(self._actions)
        infos: list[dict[str, Any]] = []
        for i in range(self.num_envs):
            info = game.info(i)
            for key, values in terms.items():
                info[key] = values[i].item()
            info["TimeLimit.truncated"] = False
            infos.append(info)
        obs = game.observation()
        finished = np.flatnonzero(done)
        if finished.size:
            for i in finished:
                infos[i]["terminal_observation"] = obs[i].copy()
            game.reset(finished)
            fresh = game.observation()
            obs[finished] = fresh[finished]
            for i in finished:
                self.reset_infos[i] = game.info(i)
        return obs, reward.astype(np.float32), done.copy(), infos

    def close(self) -> None:
        pass

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [draw_frame(self.game, i, self.render_scale) for i in range(self.num_envs)]

    def _indices(self, indices: VecEnvIndices) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        if isinstance(indices, int):
            return [indices]
        return list(indices)

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        value = getattr(self, attr_name)
        return [value for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        raise AttributeError(
            "BatchedPongVecEnv games share one configuration; set_attr is not supported"
        )

    def env_method(self, method_name: str, *args, indices: VecEnvIndices = None, **kwargs):
        raise AttributeError(f"BatchedPongVecEnv has no per-env method {method_name!r}")

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None):
        return [False for _ in self._indices(indices)]


def make_vec_env(n_envs: int, seed: int | None = None, **env_kwargs: Any) -> BatchedPongVecEnv:
    """Batched vector env of n_envs games; game i is seeded with seed + i at the first reset."""
    venv = BatchedPongVecEnv(n_envs, **env_kwargs)
    if seed is not None:
        venv.seed(seed)
    return venv
