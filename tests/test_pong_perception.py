"""Observation noise (section 4.5) and staged perception (section 4.6, Tables 1-2)."""

import numpy as np
import pytest

import pong
from pong.game import STATE_NAMES
from pong.noise import ObservationNoise, VecObservationNoise, add_observation_noise
from pong.staging import (
    FrameCounter,
    StagedPerception,
    StageSchedule,
    VecStagedPerception,
    apply_stage,
)

REVEALED = {
    1: {"ball_y", "paddle_y"},
    2: {"ball_y", "paddle_y", "ball_x"},
    3: {"ball_y", "paddle_y", "ball_x", "sin_angle", "cos_angle"},
    4: set(STATE_NAMES),
}


@pytest.mark.parametrize("stage", [1, 2, 3, 4])
def test_stage_masks_reveal_table_1_by_content(stage):
    obs = np.random.default_rng(stage).uniform(0.6, 1.0, size=(7, 6)).astype(np.float32)
    seen = apply_stage(obs, stage)
    for j, name in enumerate(STATE_NAMES):
        if name in REVEALED[stage]:
            np.testing.assert_array_equal(seen[:, j], obs[:, j])
        else:
            assert (seen[:, j] == 0.5).all()


def test_bad_stage_and_schedule_are_rejected():
    with pytest.raises(ValueError):
        apply_stage(np.zeros(6), 5)
    with pytest.raises(ValueError):
        StageSchedule((10, 5, 20))


def test_noise_mean_and_variance():
    rng = np.random.default_rng(0)
    obs = np.full((200_000, 6), 0.4, dtype=np.float32)
    noisy = add_observation_noise(obs, rng, 0.015, clip=False)
    assert abs(noisy.mean() - 0.4) < 1e-3
    assert noisy.var() == pytest.approx(0.015, rel=0.02)
    assert np.abs(np.corrcoef(noisy[:, 0], noisy[:, 1])[0, 1]) < 0.01  # independent entries


def test_noise_is_not_clipped_by_default_and_clipped_on_request():
    rng = np.random.default_rng(0)
    edge = np.full((10_000, 6), 0.02, dtype=np.float32)
    assert add_observation_noise(edge, rng, 0.015, clip=False).min() < 0
    clipped = add_observation_noise(edge, rng, 0.015, clip=True)
    assert clipped.min() == 0.0 and clipped.max() <= 1.0


def test_noise_wrappers_perturb_every_observation():
    env = ObservationNoise(pong.EPDPongEnv(), seed=0)
    plain = pong.EPDPongEnv()
    assert not np.allclose(env.reset(seed=4)[0], plain.reset(seed=4)[0], atol=1e-3)
    venv = VecObservationNoise(pong.make_vec_env(4, seed=0, max_frames=2), seed=0)
    base = pong.make_vec_env(4, seed=0, max_frames=2)
    venv.reset(), base.reset()
    venv.step(np.ones(4)), base.step(np.ones(4))
    _, _, dones, infos = venv.step(np.ones(4))
    _, _, _, base_infos = base.step(np.ones(4))
    assert dones.all()
    for info, base_info in zip(infos, base_infos):
        assert not np.allclose(
            info["terminal_observation"], base_info["terminal_observation"], atol=1e-3
        )


def test_stage_switches_at_the_configured_global_frames():
    n_envs, schedule = 8, StageSchedule((40, 96, 200))
    counter = FrameCounter()
    venv = VecStagedPerception(pong.make_vec_env(n_envs, seed=0), schedule, counter)
    test_venv = VecStagedPerception(pong.make_vec_env(3, seed=1), schedule, counter, advance=False)
    obs = venv.reset()
    assert (obs[:, 0] == 0.5).all() and (obs[:, 1] == 0.5).all()  # stage 1 at frame 0
    stages = []
    for step in range(1, 30):
        obs, _, _, _ = venv.step(np.ones(n_envs, dtype=int))
        assert counter.frames == n_envs * step  # global, advanced by all envs together
        stages.append(venv.stage)
        revealed = {name for j, name in enumerate(STATE_NAMES) if not (obs[:, j] == 0.5).all()}
        assert revealed <= REVEALED[venv.stage]
        assert test_venv.stage == venv.stage
    switch_frames = [n_envs * (stages.index(s) + 1) for s in (2, 3, 4)]
    assert switch_frames == [40, 96, 200]
    test_venv.reset()
    test_venv.step(np.ones(3, dtype=int))
    assert counter.frames == n_envs * 29  # the test env does not advance the training count


def test_single_env_staged_wrapper_counts_frames():
    counter = FrameCounter()
    env = StagedPerception(pong.EPDPongEnv(), StageSchedule((3, 5, 7)), counter)
    env.reset(seed=0)
    stages = []
    for _ in range(8):
        obs, _, done, _, _ = env.step(1)
        stages.append(env.stage)
        if done:
            env.reset()
    assert stages == [1, 1, 2, 2, 3, 3, 4, 4] and counter.frames == 8


def test_schedule_scaling():
    assert StageSchedule().boundaries == (350_000, 700_000, 1_500_000)
    assert StageSchedule().scaled(0.1).boundaries == (35_000, 70_000, 150_000)
    assert [StageSchedule().stage_at(f) for f in (0, 349_999, 350_000, 1_500_000)] == [1, 1, 2, 4]


def test_stage_switches_at_finished_training_episodes_with_unit_episodes():
    n_envs = 16
    schedule = StageSchedule((5, 12, 30), unit="episodes")
    counter = FrameCounter()
    venv = VecStagedPerception(pong.make_vec_env(n_envs, seed=0), schedule, counter)
    test_venv = VecStagedPerception(pong.make_vec_env(3, seed=1), schedule, counter, advance=False)
    venv.reset()
    finished, seen = 0, []
    rng = np.random.default_rng(0)
    while finished < 40:
        obs, _, dones, infos = venv.step(rng.integers(0, 3, n_envs))
        finished += int(dones.sum())
        assert counter.episodes == finished and counter.frames % n_envs == 0
        assert venv.stage == schedule.stage_at(finished) == test_venv.stage
        revealed = {name for j, name in enumerate(STATE_NAMES) if not (obs[:, j] == 0.5).all()}
        assert revealed <= REVEALED[venv.stage]
        for i in np.flatnonzero(dones):  # terminal observations carry the stage after the step
            term = infos[i]["terminal_observation"]
            hidden = {name for j, name in enumerate(STATE_NAMES) if term[j] == 0.5}
            assert hidden >= set(STATE_NAMES) - REVEALED[venv.stage]
        seen.append(venv.stage)
    assert seen[0] == 1 and seen[-1] == 4 and sorted(seen) == seen
    test_venv.reset()
    test_venv.step(np.ones(3, dtype=int))
    assert counter.episodes == finished  # the test env does not advance the episode count


def test_single_env_staged_wrapper_counts_episodes():
    counter = FrameCounter()
    env = StagedPerception(
        pong.EPDPongEnv(max_frames=3), StageSchedule((1, 2, 3), unit="episodes"), counter
    )
    env.reset(seed=0)
    stages = []
    for _ in range(9):
        obs, _, done, _, _ = env.step(1)
        stages.append(env.stage)
        if done:
            env.reset()
    assert counter.episodes == 3 and counter.frames == 9
    assert stages == [1, 1, 2, 2, 2, 3, 3, 3, 4]


def test_schedule_unit_is_checked_and_kept_by_scaling():
    with pytest.raises(ValueError, match="unit"):
        StageSchedule((1, 2, 3), unit="seconds")
    scaled = StageSchedule((100, 200, 300), unit="episodes").scaled(0.5)
    assert scaled.boundaries == (50, 100, 150) and scaled.unit == "episodes"
    assert StageSchedule().unit == "frames"
