"""Motor noise: the body executes a noisy copy of each commanded torque (signal-dependent noise).

Every control step each joint's applied torque is the command plus Gaussian noise whose SD grows
with the command (Harris & Wolpert 1998; docs/deviations.md S21), in the normalised units of the
action (1 = the joint's torque limit):

    applied = clip(u + (signal * |u| + floor) * z, -1, 1),   z_k = a z_(k-1) + sqrt(1 - a^2) e_k,

``e_k ~ N(0, 1)`` per joint and control step, ``a = exp(-dt / lowpass)``: the noise enters at
the neural drive and passes the muscles' first-order activation dynamics (``lowpass`` in
seconds; 0 gives white noise, one independent draw a control step). ``z`` has unit variance at
every step (its first value is drawn from the stationary law), so the SD law holds whatever the
time constant. The draws come from the body's own generator (the env's seed), so a seeded
episode, a vector env and a Monte-Carlo evaluation meet the same noise. The effort cost is paid
on the command. ``MotorNoise()`` (all 0) is the noise-free body of the earlier env versions.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

#: the noisy body's coefficients (env keyword arguments of ``squatsim/SquatToStand-v2``; the
#: sources in docs/deviations.md S21)
NOISY_BODY = {"motor_noise_signal": 0.02, "motor_noise_floor": 0.005, "motor_noise_lowpass": 0.04}


@dataclass(frozen=True)
class MotorNoise:
    """Coefficients of the torque noise: SD = ``signal * |u| + floor`` (normalised units),
    low-passed with time constant ``lowpass`` (s)."""

    signal: float = 0.0  # SD per unit of commanded torque (a coefficient of variation)
    floor: float = 0.0  # SD at zero command, as a fraction of the torque limit
    lowpass: float = 0.0  # time constant of the noise's activation low-pass (s); 0: white

    def __post_init__(self) -> None:
        for name in ("signal", "floor"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
                    math.isfinite(value) and 0 <= value < 1):
                raise ValueError(f"motor noise: {name} must be a number in [0, 1), got {value!r}")
        value = self.lowpass
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
                math.isfinite(value) and 0 <= value <= 1):
            raise ValueError(f"motor noise: lowpass must be a time constant in [0, 1] s, got "
                             f"{value!r}")

    @property
    def active(self) -> bool:
        return self.signal > 0 or self.floor > 0

    @classmethod
    def from_env_kwargs(cls, kwargs: dict) -> MotorNoise:
        """The noise an env's keyword arguments give (none where they name none)."""
        return cls(float(kwargs.get("motor_noise_signal", 0.0)),
                   float(kwargs.get("motor_noise_floor", 0.0)),
                   float(kwargs.get("motor_noise_lowpass", 0.0)))

    def env_kwargs(self) -> dict:
        """The env's keyword arguments for this noise (:meth:`from_env_kwargs`'s inverse)."""
        return {"motor_noise_signal": self.signal, "motor_noise_floor": self.floor,
                "motor_noise_lowpass": self.lowpass}

    def record(self) -> dict:
        """The coefficients, for a run's record."""
        return {"signal": self.signal, "floor": self.floor, "lowpass": self.lowpass}

    def sd(self, command: np.ndarray) -> np.ndarray:
        """The noise SD of each commanded (normalised) torque."""
        return self.signal * np.abs(command) + self.floor

    def carry(self, dt: float) -> float:
        """The share ``a`` of each step's unit noise carried into the next, for steps of ``dt``."""
        return math.exp(-dt / self.lowpass) if self.lowpass > 0 else 0.0

    def start(self, rng: np.random.Generator, joints: int = 3) -> np.ndarray:
        """The unit noise before an episode's first step (the stationary law; zeros if white)."""
        if not self.active or self.lowpass == 0:
            return np.zeros(joints)
        return rng.standard_normal(joints)

    def apply(self, command: np.ndarray, rngs: Sequence[np.random.Generator],
              state: np.ndarray | None = None, dt: float = 0.02) -> np.ndarray:
        """The applied torques (n, 3) of commands (n, 3), body ``i`` drawing from ``rngs[i]``;
        with a low-pass, ``state`` (n, 3) is each body's unit noise, advanced in place."""
        if not self.active:
            return command
        e = np.empty((len(rngs), command.shape[1]))
        for row, rng in zip(e, rngs):  # in place: a third of the cost of stacking new arrays
            rng.standard_normal(out=row)
        a = self.carry(dt)
        if a > 0:
            if state is None:
                raise ValueError("motor noise: a low-passed noise needs each body's state")
            state *= a
            state += math.sqrt(1.0 - a * a) * e
            e = state
        return np.clip(command + self.sd(command) * e, -1.0, 1.0)
