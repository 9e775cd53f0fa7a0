"""Game rules of the EPD Pong: paddle motion, scoring, frame limit, opponent, state, rewards."""

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.env_checker import check_env

import pong
from pong.game import DOWN, STAY, UP, PongParams

P = PongParams()
H, W, HALF = P.field_height, P.field_width, P.paddle_height / 2


def make_env(**kwargs) -> pong.EPDPongEnv:
    env = pong.EPDPongEnv(**kwargs)
    env.reset(seed=0)
    return env


def place_ball(env, x, y, vx, vy):
    g = env.game
    g.ball_x[0], g.ball_y[0], g.ball_vx[0], g.ball_vy[0] = x, y, vx, vy


def test_registered_on_import():
    env = gym.make("pong/EPDPong-v0")
    assert isinstance(env.unwrapped, pong.EPDPongEnv)
    check_env(env.unwrapped, skip_render_check=True)


@pytest.mark.parametrize("action, dy", [(UP, -12.0), (STAY, 0.0), (DOWN, 12.0)])
def test_paddle_moves_exactly_12_px(action, dy):
    env = make_env()
    place_ball(env, W / 2, H / 2, 0.1, 0.0)
    before = env.game.agent_y[0]
    env.step(action)
    assert env.game.agent_y[0] - before == dy


def test_paddle_stops_at_the_walls():
    env = make_env()
    place_ball(env, W / 2, H / 2, 0.0, 0.0)
    for _ in range(20):
        _, _, done, _, info = env.step(UP)
        assert not done and info["agent_paddle_y"] >= HALF
    assert env.game.agent_y[0] == HALF
    for _ in range(20):
        env.step(DOWN)
    assert env.game.agent_y[0] == H - HALF


def test_ball_passing_the_agent_loses():
    env = make_env()
    env.game.agent_y[0] = HALF  # paddle at the top, ball arrives at the bottom
    place_ball(env, P.agent_contact_x - 1, H - 20, 5.0, 0.0)
    _, reward, terminated, truncated, info = env.step(STAY)
    assert (terminated, truncated) == (True, False)
    assert reward == -1.0 and info["reward_score"] == -1.0 and info["opponent_scored"]


def test_ball_passing_the_opponent_wins():
    env = make_env()
    env.game.opponent_y[0] = H - HALF  # too far to reach a ball at the top in one frame
    place_ball(env, P.opponent_contact_x + 1, 20, -5.0, 0.0)
    _, reward, terminated, _, info = env.step(STAY)
    assert terminated and reward == 1.0 and info["agent_scored"]


def test_ball_hitting_the_agent_paddle_is_returned():
    env = make_env()
    place_ball(env, P.agent_contact_x - 1, env.game.agent_y[0] + 10, 5.0, 0.0)
    _, reward, terminated, _, _ = env.step(STAY)
    assert not terminated and reward == 0.0
    assert env.game.ball_vx[0] < 0 and env.game.ball_vy[0] > 0  # hit low: goes down
    assert np.isclose(np.hypot(env.game.ball_vx[0], env.game.ball_vy[0]), P.ball_speed)


def test_frame_limit_ends_the_episode_as_a_loss():
    env = make_env(max_frames=5)
    place_ball(env, W / 2, H / 2, 1.0, 0.0)
    for frame in range(1, 5):
        _, reward, done, _, info = env.step(STAY)
        assert not done and info["frame"] == frame
    _, reward, terminated, truncated, info = env.step(STAY)
    assert (terminated, truncated) == (True, False)
    assert reward == -1.0 and info["reward_frame_limit"] == -1.0 and info["frame"] == 5


def test_opponent_centres_paddle_on_ball_in_lower_half():
    env = make_env()
    place_ball(env, W / 2, 0.75 * H, -1.0, 0.0)
    env.game.opponent_y[0] = 0.75 * H - 1.0
    env.step(STAY)
    assert env.game.opponent_y[0] == pytest.approx(env.game.ball_y[0])


def test_opponent_aligns_upper_half_of_paddle_with_ball_in_upper_half():
    env = make_env()
    place_ball(env, W / 2, 0.3 * H, -1.0, 0.0)
    env.game.opponent_y[0] = 0.3 * H
    for _ in range(10):
        env.step(STAY)
    upper_half_centre = env.game.opponent_y[0] - HALF / 2
    assert upper_half_centre == pytest.approx(env.game.ball_y[0])


def test_opponent_speed_is_limited():
    env = make_env()
    place_ball(env, W / 2, H - 10, -1.0, 0.0)
    env.game.opponent_y[0] = HALF
    env.step(STAY)
    assert env.game.opponent_y[0] == pytest.approx(HALF + P.opponent_speed)


def test_state_is_normalised_and_in_range():
    env = make_env()
    g = env.game
    g.agent_y[0], g.opponent_y[0] = 40.0, 100.0
    place_ball(env, 50.0, 120.0, 3.0, -4.0)  # moving right and up
    obs = g.observation()[0]
    angle = np.arctan2(4.0, 3.0)
    expected = [100 / H, 50 / W, 120 / H, (np.sin(angle) + 1) / 2, (np.cos(angle) + 1) / 2, 40 / H]
    np.testing.assert_allclose(obs, expected, rtol=1e-6)
    rng = np.random.default_rng(1)
    env.reset(seed=3)
    seen = []
    for _ in range(3000):
        obs, _, done, _, _ = env.step(int(rng.integers(3)))
        seen.append(obs)
        if done:
            seen.append(env.reset()[0])
    seen = np.array(seen)
    assert seen.dtype == np.float32 and seen.min() >= 0.0 and seen.max() <= 1.0
    assert (seen.max(axis=0) - seen.min(axis=0) > 0.3).all()  # every entry actually varies


def test_reward_values_for_moves():
    env = make_env()
    place_ball(env, W / 2, H / 2, 0.5, 0.0)
    for action, expected in [(UP, -1e-4), (STAY, 0.0), (DOWN, -1e-4)]:
        _, reward, done, _, info = env.step(action)
        assert not done and reward == pytest.approx(expected)
        assert info["reward_move"] == pytest.approx(expected)


def test_info_gives_pixel_positions_and_frame():
    env = make_env()
    _, _, _, _, info = env.step(DOWN)
    g = env.game
    assert info["agent_paddle_y"] == g.agent_y[0] and info["opponent_paddle_y"] == g.opponent_y[0]
    assert (info["ball_x"], info["ball_y"], info["frame"]) == (g.ball_x[0], g.ball_y[0], 1)


def test_rgb_render_draws_the_objects():
    env = make_env(render_mode="rgb_array", render_scale=1)
    frame = env.render()
    assert frame.shape == (H, W, 3) and frame.dtype == np.uint8
    x = int(W - P.paddle_margin - 1)
    y = int(env.game.agent_y[0])
    assert frame[y, x].any() and not frame[5, W // 4].any()  # paddle lit, empty field black


def test_bad_render_mode_is_rejected():
    with pytest.raises(ValueError, match="render_mode"):
        pong.EPDPongEnv(render_mode="human")
