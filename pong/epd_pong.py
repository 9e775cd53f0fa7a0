"""Gymnasium env ``pong/EPDPong-v0``: the Pong of thesis chapter 4 with the agent on the right."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding

from pong.game import BatchedPong, PongParams
from pong.render import draw_frame


class EPDPongEnv(gym.Env):
    """Pong against a speed-limited scripted opponent, state as in thesis section 4.3.

    The env is a batch of one :class:`pong.game.BatchedPong` game, so it behaves exactly like one
    game of :func:`pong.make_vec_env`. An episode is one point.

    ## Observation space (``Box(0, 1, (6,), float32)``)

    | idx | name        | meaning                                              |
    |-----|-------------|------------------------------------------------------|
    | 0   | opponent_y  | opponent paddle centre y / field_height              |
    | 1   | ball_x      | ball centre x / field_width                          |
    | 2   | ball_y      | ball centre y / field_height                         |
    | 3   | sin_angle   | (sin(ball direction) + 1) / 2, direction with y up   |
    | 4   | cos_angle   | (cos(ball direction) + 1) / 2 (1 = towards the agent) |
    | 5   | paddle_y    | agent paddle centre y / field_height                 |

    Pixel y grows downwards, so 0 is the top of the field.

    ## Action space (``Discrete(3)``)

    | action | meaning                                   |
    |--------|-------------------------------------------|
    | 0      | Up: paddle moves paddle_step px up        |
    | 1      | Stay                                      |
    | 2      | Down: paddle moves paddle_step px down    |

    The paddle stops at the walls (its centre stays in [h/2, field_height - h/2]).

    ## Rewards (every term is in ``info``)

    | term                 | value                                                     |
    |----------------------|-----------------------------------------------------------|
    | reward_score         | win_reward (+1) ball passes the opponent,                 |
    |                      | loss_reward (-1) ball passes the agent                    |
    | reward_frame_limit   | frame_limit_reward (-1) when max_frames is reached         |
    | reward_move          | -move_cost (-1e-4) for Up or Down, 0 for Stay              |

    The episode ends on either score or at the frame limit. Reaching the frame limit is a loss
    (as in the thesis) and is reported as ``terminated=True``; ``truncated`` is always False.

    ## Arguments

    | argument             | default | meaning                                          |
    |----------------------|---------|--------------------------------------------------|
    | field_width          | 200     | field width in px                                |
    | field_height         | 160     | field height in px                               |
    | paddle_height        | 30      | paddle length in px                              |
    | paddle_width         | 4       | paddle thickness in px                           |
    | paddle_margin        | 8       | gap between a paddle and its side wall, px       |
    | paddle_step          | 12      | px moved per Up/Down (Delta, section 4.3)        |
    | ball_size            | 4       | ball side in px                                  |
    | ball_speed           | 5       | ball speed in px/frame (constant)                |
    | max_bounce_angle_deg | 60      | return angle when hit at the paddle's tip        |
    | max_serve_angle_deg  | 30      | serves are uniform in +/- this angle, random side |
    | opponent_speed       | 3       | opponent paddle speed limit in px/frame          |
    | max_frames           | 2000    | frame limit of an episode                        |
    | win_reward           | 1       | reward when the agent scores                     |
    | loss_reward          | -1      | reward when the opponent scores                  |
    | frame_limit_reward   | -1      | reward when the frame limit is reached           |
    | move_cost            | 1e-4    | cost of each Up or Down                          |
    | render_mode          | None    | None or "rgb_array"                              |
    | render_scale         | 2       | integer upscaling of rendered frames             |

    ## Info

    ``agent_paddle_y``, ``opponent_paddle_y``, ``ball_x``, ``ball_y`` (pixels), ``frame`` (frames
    played in this episode) and the reward terms above.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(self, render_mode: str | None = None, render_scale: int = 2, **params: Any):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"unsupported render_mode {render_mode!r}; use None or 'rgb_array'")
        self.params = PongParams(**params)
        self.game = BatchedPong(1, self.params)
        self.render_mode = render_mode
        self.render_scale = int(render_scale)
        self.observation_space = spaces.Box(0.0, 1.0, shape=(6,), dtype=np.float32)
        self.action_space = spaces.Discrete(3)
        self._needs_reset = True

    def reset(
        self, *, seed: int | None = None, options: dict | None = None
    ) -> tuple[np.ndarray, dict]:
        if seed is not None or self._np_random is None:
            self._np_random, self._np_random_seed = seeding.np_random(seed)
        self.game.reset([0], rngs=[self.np_random])
        self._needs_reset = False
        return self.game.observation()[0], self.game.info(0)

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict]:
        if self._needs_reset:
            raise RuntimeError("call reset() before step() (the episode is over or not started)")
        reward, terminated, terms = self.game.step(np.array([action]))
        info = self.game.info(0)
        info.update({k: v[0].item() for k, v in terms.items()})
        self._needs_reset = bool(terminated[0])
        return self.game.observation()[0], float(reward[0]), bool(terminated[0]), False, info

    def render(self) -> np.ndarray | None:
        if self.render_mode == "rgb_array":
            return draw_frame(self.game, 0, self.render_scale)
        return None
