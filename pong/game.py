"""The Pong game logic, written once and vectorised in numpy over a batch of games.

Coordinates are pixels with the origin at the top-left corner of the field, x to the right and
y downwards (image convention). The agent's paddle is on the right, the opponent's on the left.
Everything the single env, the vector env and the renderer know about the game comes from here.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

UP, STAY, DOWN = 0, 1, 2
ACTION_NAMES = ("up", "stay", "down")
STATE_NAMES = ("opponent_y", "ball_x", "ball_y", "sin_angle", "cos_angle", "paddle_y")


@dataclass(frozen=True)
class PongParams:
    """Geometry, dynamics and reward weights of one game (all lengths in pixels)."""

    field_width: int = 200
    field_height: int = 160
    paddle_height: int = 30
    paddle_width: int = 4
    paddle_margin: int = 8  # gap between a paddle's back and the side wall
    paddle_step: float = 12.0  # Delta of thesis section 4.3
    ball_size: int = 4
    ball_speed: float = 5.0
    max_bounce_angle_deg: float = 60.0
    max_serve_angle_deg: float = 30.0
    opponent_speed: float = 3.0
    max_frames: int = 2000
    win_reward: float = 1.0
    loss_reward: float = -1.0
    frame_limit_reward: float = -1.0
    move_cost: float = 1e-4

    def __post_init__(self) -> None:
        if self.paddle_height >= self.field_height:
            raise ValueError("paddle_height must be smaller than field_height")
        if min(self.field_width, self.field_height, self.ball_speed, self.max_frames) <= 0:
            raise ValueError("field size, ball_speed and max_frames must be positive")

    @property
    def ball_radius(self) -> float:
        return self.ball_size / 2

    @property
    def agent_contact_x(self) -> float:
        """Ball-centre x at which the ball touches the agent's paddle face."""
        return self.field_width - self.paddle_margin - self.paddle_width - self.ball_radius

    @property
    def opponent_contact_x(self) -> float:
        """Ball-centre x at which the ball touches the opponent's paddle face."""
        return self.paddle_margin + self.paddle_width + self.ball_radius

    def to_dict(self) -> dict:
        return asdict(self)


class BatchedPong:
    """n independent Pong games stepped together; no auto-reset (callers reset finished games).

    Each game has its own random generator (used only when serving), so game i of a batch
    behaves exactly like a batch of one seeded the same way.
    """

    def __init__(self, n_games: int, params: PongParams | None = None):
        self.n = int(n_games)
        self.p = params or PongParams()
        p = self.p
        self.rngs: list[np.random.Generator] = [np.random.default_rng() for _ in range(self.n)]
        self.agent_y = np.full(self.n, p.field_height / 2)
        self.opponent_y = np.full(self.n, p.field_height / 2)
        self.ball_x = np.full(self.n, p.field_width / 2)
        self.ball_y = np.full(self.n, p.field_height / 2)
        self.ball_vx = np.zeros(self.n)
        self.ball_vy = np.zeros(self.n)
        self.frame = np.zeros(self.n, dtype=np.int64)
        self._half_paddle = p.paddle_height / 2
        self._y_lo, self._y_hi = self._half_paddle, p.field_height - self._half_paddle
        self._moves = np.array([-p.paddle_step, 0.0, p.paddle_step])
        self._max_bounce = np.deg2rad(p.max_bounce_angle_deg)
        self._hit_reach = self._half_paddle + p.ball_radius

    def reset(self, indices: np.ndarray | list[int], rngs: list | None = None) -> None:
        """Serve a new point in the given games; rngs (one per index) replace their generators."""
        p = self.p
        max_serve = np.deg2rad(p.max_serve_angle_deg)
        for k, i in enumerate(indices):
            if rngs is not None:
                self.rngs[i] = rngs[k]
            u_angle, u_side = self.rngs[i].random(2)
            angle = (2 * u_angle - 1) * max_serve
            side = 1.0 if u_side < 0.5 else -1.0
            self.ball_vx[i] = side * p.ball_speed * np.cos(angle)
            self.ball_vy[i] = p.ball_speed * np.sin(angle)
        idx = np.asarray(indices, dtype=np.int64)
        self.agent_y[idx] = p.field_height / 2
        self.opponent_y[idx] = p.field_height / 2
        self.ball_x[idx] = p.field_width / 2
        self.ball_y[idx] = p.field_height / 2
        self.frame[idx] = 0

    def opponent_target(self) -> np.ndarray:
        """Paddle-centre y the opponent moves towards (thesis section 4.1, Figure 4).

        Ball in the lower half: paddle centre on the ball. Ball in the upper half: the centre of
        the paddle's upper half on the ball, i.e. paddle centre a quarter paddle below the ball.
        """
        lower_half = self.ball_y >= self.p.field_height / 2
        return np.where(lower_half, self.ball_y, self.ball_y + self._half_paddle / 2)

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        """Advance every game one frame; returns (reward, terminated, reward terms)."""
        p = self.p
        actions = np.asarray(actions, dtype=np.int64).reshape(self.n)
        self.agent_y = np.clip(self.agent_y + self._moves[actions], self._y_lo, self._y_hi)
        gap = self.opponent_target() - self.opponent_y
        self.opponent_y = np.clip(
            self.opponent_y + np.clip(gap, -p.opponent_speed, p.opponent_speed),
            self._y_lo,
            self._y_hi,
        )

        x = self.ball_x + self.ball_vx
        y = self.ball_y + self.ball_vy
        vx, vy = self.ball_vx, self.ball_vy
        top, bottom = p.ball_radius, p.field_height - p.ball_radius
        hit_top, hit_bottom = y < top, y > bottom
        y = np.where(hit_top, 2 * top - y, np.where(hit_bottom, 2 * bottom - y, y))
        vy = np.where(hit_top | hit_bottom, -vy, vy)

        at_agent = (vx > 0) & (x >= p.agent_contact_x)
        at_opponent = (vx < 0) & (x <= p.opponent_contact_x)
        agent_offset = (y - self.agent_y) / self._hit_reach
        opponent_offset = (y - self.opponent_y) / self._hit_reach
        agent_hit = at_agent & (np.abs(agent_offset) <= 1)
        opponent_hit = at_opponent & (np.abs(opponent_offset) <= 1)
        offset = np.where(agent_hit, agent_offset, opponent_offset)
        hit = agent_hit | opponent_hit
        angle = offset * self._max_bounce
        out_dir = np.where(agent_hit, -1.0, 1.0)
        contact_x = np.where(agent_hit, p.agent_contact_x, p.opponent_contact_x)
        x = np.where(hit, 2 * contact_x - x, x)
        vx = np.where(hit, out_dir * p.ball_speed * np.cos(angle), vx)
        vy = np.where(hit, p.ball_speed * np.sin(angle), vy)
        self.ball_x, self.ball_y, self.ball_vx, self.ball_vy = x, y, vx, vy
        self.frame += 1

        agent_scores = at_opponent & ~opponent_hit
        opponent_scores = at_agent & ~agent_hit
        point_over = agent_scores | opponent_scores
        frame_limit = ~point_over & (self.frame >= p.max_frames)
        score_term = np.where(agent_scores, p.win_reward, 0.0) + np.where(
            opponent_scores, p.loss_reward, 0.0
        )
        limit_term = np.where(frame_limit, p.frame_limit_reward, 0.0)
        move_term = np.where(actions != STAY, -p.move_cost, 0.0)
        reward = score_term + limit_term + move_term
        terms = {
            "reward_score": score_term,
            "reward_frame_limit": limit_term,
            "reward_move": move_term,
            "agent_scored": agent_scores,
            "opponent_scored": opponent_scores,
            "frame_limit_reached": frame_limit,
        }
        return reward, point_over | frame_limit, terms

    def observation(self) -> np.ndarray:
        """State of thesis section 4.3, each entry normalised to [0, 1], shape (n, 6) float32.

        [opponent_y, ball_x, ball_y, sin(angle), cos(angle), paddle_y]: positions divided by the
        field size; the ball angle is measured with y pointing up, and sin/cos map to (v + 1) / 2.
        """
        p = self.p
        speed = np.hypot(self.ball_vx, self.ball_vy)
        speed = np.where(speed > 0, speed, 1.0)
        obs = np.empty((self.n, 6), dtype=np.float32)
        obs[:, 0] = self.opponent_y / p.field_height
        obs[:, 1] = self.ball_x / p.field_width
        obs[:, 2] = self.ball_y / p.field_height
        obs[:, 3] = (-self.ball_vy / speed + 1) / 2
        obs[:, 4] = (self.ball_vx / speed + 1) / 2
        obs[:, 5] = self.agent_y / p.field_height
        return np.clip(obs, 0.0, 1.0, out=obs)

    def info(self, i: int) -> dict:
        """Pixel positions of both paddle centres and the ball, and the frame count, of game i."""
        return {
            "agent_paddle_y": float(self.agent_y[i]),
            "opponent_paddle_y": float(self.opponent_y[i]),
            "ball_x": float(self.ball_x[i]),
            "ball_y": float(self.ball_y[i]),
            "frame": int(self.frame[i]),
        }
