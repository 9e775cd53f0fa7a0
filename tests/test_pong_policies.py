"""A scripted ball-following player beats a random one by a wide margin."""

from pong.policies import play_episodes


def test_ball_follower_beats_random_player():
    follow = play_episodes("follow", 200, seed=0)
    rand = play_episodes("random", 200, seed=0)
    assert follow["win_rate"] > 0.5 and rand["win_rate"] < 0.1
    assert follow["mean_return"] - rand["mean_return"] > 1.0
    assert follow["mean_length"] > 5 * rand["mean_length"]
