"""Staged perception of thesis section 4.6 (Tables 1 and 2).

Stages reveal state entries by content (state order of section 4.3:
[opponent_y, ball_x, ball_y, sin, cos, paddle_y]); hidden entries read 0.5. The stage is a
function of a :class:`FrameCounter` that belongs to the training run, not to an env: the
training wrapper advances it by the number of envs per step, and a test env can share it
without advancing it.
"""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper
from stable_baselines3.common.vec_env.base_vec_env import VecEnvStepReturn

HIDDEN_VALUE = 0.5
THESIS_STAGE_FRAMES = (350_000, 700_000, 1_500_000)

# Table 1, by content: 1 ball_y + paddle_y; 2 adds ball_x; 3 adds sin, cos; 4 adds opponent_y.
STAGE_MASKS = np.array(
    [
        [0, 0, 1, 0, 0, 1],
        [0, 1, 1, 0, 0, 1],
        [0, 1, 1, 1, 1, 1],
        [1, 1, 1, 1, 1, 1],
    ],
    dtype=bool,
)
N_STAGES = len(STAGE_MASKS)


def apply_stage(obs: np.ndarray, stage: int) -> np.ndarray:
    """Copy of obs (..., 6) with the entries hidden at this stage (1-4) set to 0.5."""
    if not 1 <= stage <= N_STAGES:
        raise ValueError(f"stage must be in 1..{N_STAGES}, got {stage}")
    return np.where(STAGE_MASKS[stage - 1], obs, np.float32(HIDDEN_VALUE)).astype(np.float32)


@dataclass(frozen=True)
class StageSchedule:
    """Global frame counts at which stages 2, 3 and 4 begin (Table 2)."""

    boundaries: tuple[int, ...] = THESIS_STAGE_FRAMES

    def __post_init__(self) -> None:
        b = tuple(int(x) for x in self.boundaries)
        if len(b) != N_STAGES - 1 or any(x <= 0 for x in b) or list(b) != sorted(b):
            raise ValueError(f"need {N_STAGES - 1} increasing positive frame counts, got {b}")
        object.__setattr__(self, "boundaries", b)

    def stage_at(self, frames: int) -> int:
        """Stage in effect once `frames` frames have been trained."""
        return 1 + sum(frames >= b for b in self.boundaries)

    def scaled(self, factor: float) -> StageSchedule:
        """The same schedule with every boundary multiplied by factor (for short runs)."""
        return StageSchedule(tuple(max(1, round(b * factor)) for b in self.boundaries))


class FrameCounter:
    """Frames trained so far in one training run (shared by its training and test envs)."""

    def __init__(self, frames: int = 0):
        self.frames = int(frames)


class StagedPerception(gym.ObservationWrapper):
    """Gymnasium wrapper showing the current stage; advances its counter by 1 per step."""

    def __init__(
        self,
        env: gym.Env,
        schedule: StageSchedule | None = None,
        counter: FrameCounter | None = None,
        advance: bool = True,
    ):
        super().__init__(env)
        self.schedule = schedule or StageSchedule()
        self.counter = counter if counter is not None else FrameCounter()
        self.advance = advance

    @property
    def stage(self) -> int:
        return self.schedule.stage_at(self.counter.frames)

    def step(self, action):
        if self.advance:
            self.counter.frames += 1
        return super().step(action)

    def observation(self, observation: np.ndarray) -> np.ndarray:
        return apply_stage(observation, self.stage)


class VecStagedPerception(VecEnvWrapper):
    """SB3 VecEnv wrapper showing the current stage; advances its counter by num_envs per step.

    Terminal observations are masked with the stage in effect at that step.
    """

    def __init__(
        self,
        venv: VecEnv,
        schedule: StageSchedule | None = None,
        counter: FrameCounter | None = None,
        advance: bool = True,
    ):
        super().__init__(venv)
        self.schedule = schedule or StageSchedule()
        self.counter = counter if counter is not None else FrameCounter()
        self.advance = advance

    @property
    def stage(self) -> int:
        return self.schedule.stage_at(self.counter.frames)

    def reset(self) -> np.ndarray:
        return apply_stage(self.venv.reset(), self.stage)

    def step_wait(self) -> VecEnvStepReturn:
        obs, reward, done, infos = self.venv.step_wait()
        if self.advance:
            self.counter.frames += self.num_envs
        stage = self.stage
        for i in np.flatnonzero(done):
            infos[i]["terminal_observation"] = apply_stage(infos[i]["terminal_observation"], stage)
        return apply_stage(obs, stage), reward, done, infos
