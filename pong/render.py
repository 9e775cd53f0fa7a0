"""Draws a game frame as an RGB array with plain numpy (no pygame)."""

from __future__ import annotations

import numpy as np

from pong.game import BatchedPong

BACKGROUND = np.array([0, 0, 0], dtype=np.uint8)
AGENT_COLOUR = np.array([92, 186, 92], dtype=np.uint8)
OPPONENT_COLOUR = np.array([213, 130, 74], dtype=np.uint8)
BALL_COLOUR = np.array([236, 236, 236], dtype=np.uint8)
LINE_COLOUR = np.array([90, 90, 90], dtype=np.uint8)


def _fill(img: np.ndarray, x0: float, x1: float, y0: float, y1: float, colour: np.ndarray) -> None:
    h, w = img.shape[:2]
    xa, xb = max(int(round(x0)), 0), min(int(round(x1)), w)
    ya, yb = max(int(round(y0)), 0), min(int(round(y1)), h)
    img[ya:yb, xa:xb] = colour


def draw_frame(game: BatchedPong, i: int = 0, scale: int = 2) -> np.ndarray:
    """RGB frame (height*scale, width*scale, 3) uint8 of game i: paddles, ball, centre line."""
    p = game.p
    img = np.empty((p.field_height, p.field_width, 3), dtype=np.uint8)
    img[:] = BACKGROUND
    mid = p.field_width // 2
    for y in range(0, p.field_height, 8):
        _fill(img, mid - 1, mid + 1, y, y + 4, LINE_COLOUR)
    half = p.paddle_height / 2
    ax1 = p.field_width - p.paddle_margin
    _fill(
        img, ax1 - p.paddle_width, ax1, game.agent_y[i] - half, game.agent_y[i] + half, AGENT_COLOUR
    )
    ox0 = p.paddle_margin
    _fill(
        img,
        ox0,
        ox0 + p.paddle_width,
        game.opponent_y[i] - half,
        game.opponent_y[i] + half,
        OPPONENT_COLOUR,
    )
    r = p.ball_radius
    _fill(
        img,
        game.ball_x[i] - r,
        game.ball_x[i] + r,
        game.ball_y[i] - r,
        game.ball_y[i] + r,
        BALL_COLOUR,
    )
    if scale > 1:
        img = np.repeat(np.repeat(img, scale, axis=0), scale, axis=1)
    return img
