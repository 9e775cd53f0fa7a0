"""Pong testbed for emulated perceptual development (EPD), thesis chapter 4."""

from gymnasium.envs.registration import register

from pong.epd_pong import EPDPongEnv
from pong.game import ACTION_NAMES, STATE_NAMES, BatchedPong, PongParams
from pong.vec_env import BatchedPongVecEnv, make_vec_env

register(id="pong/EPDPong-v0", entry_point="pong.epd_pong:EPDPongEnv")

__all__ = [
    "ACTION_NAMES",
    "STATE_NAMES",
    "BatchedPong",
    "BatchedPongVecEnv",
    "EPDPongEnv",
    "PongParams",
    "make_vec_env",
]
