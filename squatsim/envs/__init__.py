"""Gymnasium environments of squatsim (one env per file)."""

from squatsim.envs.squat_to_stand import SquatToStandEnv

__all__ = ["SquatToStandEnv"]
