"""One simulated episode: the raw COM path, joint torques, return and outcome that
``squatsim`` records and :mod:`comtraj.dataset` stores (``episodes.npz`` of a unit)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from comtraj.trajectory import ComTrajectory


@dataclass(frozen=True, eq=False)
class Episode:
    """One simulated episode: raw COM path, joint torques, return and outcome.

    Attributes:
        time: (T,) s. com_x: (T,) m, forward positive. com_y: (T,) m, up.
        torque: (T, J) N m (J = number of actuated joints, 3 in the thesis model).
        episode_return: undiscounted return of the episode.
        success: whether the episode ended in the success condition.
        seed: the episode's reset seed.
        termination_reason: why it ended (e.g. "success", "joint_limit"); "" if unknown.
    """

    time: np.ndarray
    com_x: np.ndarray
    com_y: np.ndarray
    torque: np.ndarray
    episode_return: float
    success: bool
    seed: int = -1
    termination_reason: str = ""

    def __post_init__(self) -> None:
        for name in ("time", "com_x", "com_y", "torque"):
            arr = np.array(getattr(self, name), dtype=np.float64)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        t = self.time
        if t.ndim != 1 or t.shape[0] < 1:
            raise ValueError(f"Episode.time must be a non-empty 1-D array, got shape {t.shape}")
        for name in ("com_x", "com_y"):
            if getattr(self, name).shape != t.shape:
                raise ValueError(
                    f"Episode.{name} shape {getattr(self, name).shape} != time shape {t.shape}"
                )
        if self.torque.ndim == 1 and self.torque.shape[0] == t.shape[0]:
            object.__setattr__(self, "torque", self.torque.reshape(-1, 1))
        if self.torque.ndim != 2 or self.torque.shape[0] != t.shape[0]:
            raise ValueError(f"Episode.torque must be (T={t.shape[0]}, J), got {self.torque.shape}")
        object.__setattr__(self, "episode_return", float(self.episode_return))
        object.__setattr__(self, "success", bool(self.success))
        object.__setattr__(self, "seed", int(self.seed))
        object.__setattr__(self, "termination_reason", str(self.termination_reason))

    def __len__(self) -> int:
        return int(self.time.shape[0])

    def trajectory(self, source: str | None = None) -> ComTrajectory:
        """The episode's COM path as a validated :class:`ComTrajectory`."""
        return ComTrajectory(self.time, self.com_x, self.com_y, source=source)
