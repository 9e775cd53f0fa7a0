"""A stable-baselines3 ``VecEnv`` that steps many squat-to-stand bodies in one MuJoCo model.

Semantics match ``DummyVecEnv([SquatToStandEnv] * n)`` seeded with ``seed + i``: auto-reset on
termination, ``terminal_observation`` in the info of the finished env, and identical
trajectories (the same :class:`~squatsim.physics.batch.SquatBatch` code runs with n = 1 and n > 1).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices

from squatsim.envs.squat_to_stand import SquatToStandEnv
from squatsim.physics.task import RUNNING


class SquatVecEnv(VecEnv):
    """``n_envs`` bodies stepped in one process with one ``mj_step`` per physics substep.

    ``full_info=False`` skips the info dicts' reward terms, COM and torque and keeps only what
    SB3 and the training's monitor need: running envs get ``{}``, finished ones
    ``terminal_observation``, ``TimeLimit.truncated``, ``success``, ``termination_reason`` and
    ``nonfinite``; faster for training. The default gives each env the single env's info.
    """

    def __init__(self, n_envs: int, seed: int | None = None, full_info: bool = True,
                 **env_kwargs: Any) -> None:
        if n_envs < 1:
            raise ValueError(f"n_envs must be >= 1, got {n_envs}")
        self.env_kwargs = dict(env_kwargs)
        template = SquatToStandEnv(**env_kwargs)
        t = template.batch
        self.batch = t.resized(n_envs)
        self.full_info = full_info
        super().__init__(n_envs, template.observation_space, template.action_space)
        self._actions = np.zeros((n_envs, 3))
        self._seeds: list[int | None] = [None] * n_envs
        if seed is not None:
            self.seed(seed)

    @property
    def omega(self) -> float:
        return float(self.batch.task.config.omega)

    def seed(self, seed: int | None = None) -> Sequence[None | int]:
        if seed is None:
            seed = int(np.random.SeedSequence().generate_state(1)[0])
        self._seeds = [seed + i for i in range(self.num_envs)]
        return self._seeds

    def reset(self) -> np.ndarray:
        # Same as Gymnasium's reset(seed=s): default_rng(s) when a seed is pending.
        self.batch.seed(self._seeds)
        self._seeds = [None] * self.num_envs
        self.batch.reset(range(self.num_envs))
        sim = self.batch.sim
        self.reset_infos = [{"com": sim.com[i], "com_velocity": sim.com_velocity[i], "time": 0.0}
                            for i in range(self.num_envs)]
        return self.batch.observation()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions, dtype=float)

    def step_wait(self):
        batch = self.batch
        reward, code, info = batch.step(self._actions)
        done = code != RUNNING
        obs = batch.observation()
        finished = np.flatnonzero(done)
        if self.full_info:
            infos = batch.infos(info, code, range(self.num_envs))
        else:
            infos = [{} for _ in range(self.num_envs)]
            for i in finished:
                infos[i] = batch.ending(int(code[i]))
        if len(finished):
            for i in finished:
                infos[i]["terminal_observation"] = obs[i].copy()
                infos[i]["TimeLimit.truncated"] = False
            batch.reset(finished)
            obs[finished] = batch.observation()[finished]
        return obs, reward.astype(np.float32), done, infos

    def close(self) -> None:
        pass

    # -- VecEnv plumbing: attributes refer to the single-env settings shared by all envs -----
    def _indices(self, indices: VecEnvIndices) -> Iterable[int]:
        if indices is None:
            return range(self.num_envs)
        if isinstance(indices, int):
            return [indices]
        return indices

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        value = {"omega": self.omega, "render_mode": None}.get(attr_name)
        if value is None and attr_name in self.env_kwargs:
            value = self.env_kwargs[attr_name]
        if value is None and hasattr(self.batch, attr_name):
            value = getattr(self.batch, attr_name)
        return [value for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        raise AttributeError(f"SquatVecEnv does not support setting {attr_name!r}")

    def env_method(self, method_name: str, *args, indices: VecEnvIndices = None, **kwargs):
        raise AttributeError(f"SquatVecEnv has no per-env method {method_name!r}")

    def env_is_wrapped(self, wrapper_class, indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None for _ in range(self.num_envs)]


def make_vec_env(n_envs: int, seed: int | None = None, full_info: bool = True,
                 **env_kwargs: Any) -> SquatVecEnv:
    """Batched ``squatsim/SquatToStand``: n envs equal to single envs seeded ``seed + i``; the
    class's keyword defaults are v1's (a noise-free body), and
    ``**squatsim.envs.versions.version_kwargs(ID)`` gives any registered version, such as the
    default task ``squatsim.ENV_ID`` (v2, the noisy body)."""
    return SquatVecEnv(n_envs, seed=seed, full_info=full_info, **env_kwargs)

