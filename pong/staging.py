"""Staged perception of thesis section 4.6 (Tables 1 and 2).

Stages reveal state entries by content (state order of section 4.3:
[opponent_y, ball_x, ball_y, sin, cos, paddle_y]); hidden entries read 0.5. The stage is a
function of a :class:`FrameCounter` that belongs to the training run, not to an env: the
training wrapper advances it by the number of envs per step (and by the episodes that finished
in that step), and a test env can share it without advancing it.

By default the stages switch at global frame counts (Table 2's frame intervals, the thesis's
own rule). ``StageSchedule(..., unit="episodes")`` switches at counts of finished training
episodes instead (Table 2's "episodic training %" column; an option, see docs/deviations.md
P17).
"""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper
from stable_baselines3.common.vec_env.base_vec_env import VecEnvStepReturn

HIDDEN_VALUE = 0.5
THESIS_STAGE_FRAMES = (350_000, 700_000, 1_500_000)
# Table 2's "approx. episodic training %" at the three switches (of 15,000 episodes)
THESIS_STAGE_EPISODE_FRACTIONS = (0.123, 0.188, 0.227)
STAGE_UNITS = ("frames", "episodes")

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
    """Counts at which stages 2, 3 and 4 begin: global training frames (Table 2, the default)
    or, with ``unit="episodes"``, finished training episodes over all games."""

    boundaries: tuple[int, ...] = THESIS_STAGE_FRAMES
    unit: str = "frames"

    def __post_init__(self) -> None:
        b = tuple(int(x) for x in self.boundaries)
        if len(b) != N_STAGES - 1 or any(x <= 0 for x in b) or list(b) != sorted(b):
            raise ValueError(f"need {N_STAGES - 1} increasing positive counts, got {b}")
        if self.unit not in STAGE_UNITS:
            raise ValueError(f"unit must be one of {STAGE_UNITS}, got {self.unit!r}")
        object.__setattr__(self, "boundaries", b)

    def stage_at(self, count: int) -> int:
        """Stage in effect once `count` frames (or episodes, by unit) have been trained."""
        return 1 + sum(count >= b for b in self.boundaries)

    def stage_of(self, counter: FrameCounter) -> int:
        """Stage in effect for a training run's counter."""
        return self.stage_at(counter.episodes if self.unit == "episodes" else counter.frames)

    def scaled(self, factor: float) -> StageSchedule:
        """The same schedule with every boundary multiplied by factor (for short runs)."""
        return StageSchedule(tuple(max(1, round(b * factor)) for b in self.boundaries), self.unit)


class FrameCounter:
    """Frames trained and training episodes finished so far in one training run (shared by its
    training and test envs)."""

    def __init__(self, frames: int = 0, episodes: int = 0):
        self.frames = int(frames)
        self.episodes = int(episodes)


class _Staged:
    """The schedule, the counter it reads and whether this wrapper advances it (shared by the
    single and the vector wrapper)."""

    def _set_stages(self, schedule: StageSchedule | None, counter: FrameCounter | None,
                    advance: bool) -> None:
        self.schedule = schedule or StageSchedule()
        self.counter = counter if counter is not None else FrameCounter()
        self.advance = advance

    @property
    def stage(self) -> int:
        return self.schedule.stage_of(self.counter)


class StagedPerception(_Staged, gym.ObservationWrapper):
    """Gymnasium wrapper showing the current stage; advances its counter by 1 per step."""

    def __init__(
        self,
        env: gym.Env,
        schedule: StageSchedule | None = None,
        counter: FrameCounter | None = None,
        advance: bool = True,
    ):
        super().__init__(env)
        self._set_stages(schedule, counter, advance)

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        if self.advance:
            self.counter.frames += 1
            self.counter.episodes += int(terminated or truncated)
        return self.observation(obs), reward, terminated, truncated, info

    def observation(self, observation: np.ndarray) -> np.ndarray:
        return apply_stage(observation, self.stage)


class VecStagedPerception(_Staged, VecEnvWrapper):
    """SB3 VecEnv wrapper showing the current stage; advances its counter by num_envs per step.

    Terminal observations are masked with the stage in effect at that step (after counting
    that step's frames and finished episodes).
    """

    def __init__(
        self,
        venv: VecEnv,
        schedule: StageSchedule | None = None,
        counter: FrameCounter | None = None,
        advance: bool = True,
    ):
        super().__init__(venv)
        self._set_stages(schedule, counter, advance)

    def reset(self) -> np.ndarray:
        return apply_stage(self.venv.reset(), self.stage)

    def step_wait(self) -> VecEnvStepReturn:
        obs, reward, done, infos = self.venv.step_wait()
        if self.advance:
            self.counter.frames += self.num_envs
            self.counter.episodes += int(np.count_nonzero(done))
        stage = self.stage
        for i in np.flatnonzero(done):
            infos[i]["terminal_observation"] = apply_stage(infos[i]["terminal_observation"], stage)
        return apply_stage(obs, stage), reward, done, infos
