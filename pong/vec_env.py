"""Batched stable-baselines3 VecEnv: all games stepped together in numpy, auto-reset like
DummyVecEnv, and game i equal to a single :class:`EPDPongEnv` seeded with seed + i.

Infos are lean by default: only a game that finished this step gets an info dict with content
(its last step's full info, ``terminal_observation`` and Monitor-style ``episode`` statistics);
the others get an empty dict. That is all SB3's PPO reads (``terminal_observation`` and
``TimeLimit.truncated`` of finished games, ``episode``). ``full_info=True`` gives every game its
full info dict at every step, as a single :class:`EPDPongEnv` does (slower).
"""

from __future__ import annotations

import time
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
    ``infos[i]["terminal_observation"]`` and the returned observation is the new serve. A
    finished game's info also holds ``episode`` = {"r": return, "l": frames, "t": seconds since
    the env was made}, as SB3's Monitor writes it. With ``full_info=False`` (default) the other
    games' infos are empty; with ``full_info=True`` every game's info holds the pixel positions,
    frame count and reward terms at every step (the same dict as :class:`EPDPongEnv`).
    Observations, rewards and dones do not depend on ``full_info``.
    """

    def __init__(
        self,
        n_envs: int,
        render_mode: str | None = None,
        render_scale: int = 2,
        full_info: bool = False,
        **params: Any,
    ):
        self.params = PongParams(**params)
        self.game = BatchedPong(n_envs, self.params)
        self.render_mode = render_mode
        self.render_scale = int(render_scale)
        self.full_info = bool(full_info)
        self._actions = np.full(n_envs, 1, dtype=np.int64)
        self._returns = np.zeros(n_envs)
        self._start_time = time.time()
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
        self._returns[:] = 0.0
        self.reset_infos = [self.game.info(i) for i in range(self.num_envs)]
        self._reset_seeds()
        self._reset_options()
        return self.game.observation()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions, dtype=np.int64).reshape(self.num_envs)

    def _full_info(self, i: int, terms: dict[str, np.ndarray]) -> dict[str, Any]:
        info = self.game.info(i)
        for key, values in terms.items():
            info[key] = values[i].item()
        info["TimeLimit.truncated"] = False
        return info

    def step_wait(self) -> VecEnvStepReturn:
        game = self.game
        reward, done, terms = game.step(self._actions)
        self._returns += reward
        obs = game.observation()
        finished = np.flatnonzero(done)
        if self.full_info:
            infos = [self._full_info(i, terms) for i in range(self.num_envs)]
        else:
            infos = [{} for _ in range(self.num_envs)]
            for i in finished:
                infos[i] = self._full_info(i, terms)
        if finished.size:
            elapsed = round(time.time() - self._start_time, 6)
            for i in finished:
                infos[i]["terminal_observation"] = obs[i].copy()
                infos[i]["episode"] = {
                    "r": float(self._returns[i]),
                    "l": int(game.frame[i]),
                    "t": elapsed,
                }
            self._returns[finished] = 0.0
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


def make_vec_env(
    n_envs: int, seed: int | None = None, full_info: bool = False, **env_kwargs: Any
) -> BatchedPongVecEnv:
    """Batched vector env of n_envs games; game i is seeded with seed + i at the first reset.

    ``full_info=True`` gives every game its full info dict at every step (see
    :class:`BatchedPongVecEnv`); the default gives infos only to finished games.
    """
    venv = BatchedPongVecEnv(n_envs, full_info=full_info, **env_kwargs)
    if seed is not None:
        venv.seed(seed)
    return venv
