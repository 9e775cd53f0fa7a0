"""Episodes of n bodies at once: physics + task + start poses + clocks.

Both the Gymnasium env (n = 1) and the vector env (n > 1) are thin wrappers around this one
class, so the vector env behaves exactly like n single envs seeded alike.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from squatsim.physics.body import REFERENCE_BODY, BodyModel
from squatsim.physics.model import squat_pose
from squatsim.physics.noise import MotorNoise
from squatsim.physics.sim import BatchedSquatSim
from squatsim.physics.task import RUNNING, TERMINATION_REASONS, SquatTask, TaskConfig

DEFAULT_START_KNEE = np.deg2rad(115.0)
DEFAULT_START_HIP = np.deg2rad(110.0)


@dataclass(frozen=True)
class StartConfig:
    """Start pose: knee and hip flexion (rad) scaled by ``depth`` (1 = the full squat, 0 = upright),
    the MTP angle solved so the COM is over the MTP joint, plus uniform noise of
    ``noise_scale`` (rad, rad/s) on angles and velocities."""

    knee: float = float(DEFAULT_START_KNEE)
    hip: float = float(DEFAULT_START_HIP)
    depth: float = 1.0
    noise_scale: float = 0.01

    def __post_init__(self) -> None:
        if not 0.0 < self.depth <= 1.0:
            raise ValueError(f"start depth must be in (0, 1], got {self.depth}")
        if not self.noise_scale >= 0:  # NaN too
            raise ValueError(f"reset_noise_scale must be >= 0, got {self.noise_scale}")


class SquatBatch:
    """n squat-to-stand episodes stepped together; each body has its own random generator.

    With ``omega_range=(low, high)`` the task is omega-conditioned: every new episode draws its
    own omega uniformly from the range (from the body's generator, after the start pose) and the
    observation gains omega as a last column, so one policy can serve every trade-off.
    """

    def __init__(
        self,
        n: int,
        task: TaskConfig,
        start: StartConfig = StartConfig(),
        body: BodyModel = REFERENCE_BODY,
        *,
        frame_skip: int = 10,
        perturbation_gain: float = 30.0,
        joint_damping: float = 0.0,
        omega_range: tuple[float, float] | None = None,
        support: str = "foot",
        friction: float | None = None,
        backward_push: bool = True,
        motor_noise: MotorNoise = MotorNoise(),
    ) -> None:
        if not isinstance(motor_noise, MotorNoise):
            raise TypeError(f"motor_noise must be a squatsim.physics.noise.MotorNoise, got "
                            f"{type(motor_noise).__name__}")
        self.motor_noise = motor_noise
        if omega_range is not None:
            low, high = (float(v) for v in omega_range)
            if not 0.0 <= low <= high <= 1.0:
                raise ValueError(f"omega_range must satisfy 0 <= low <= high <= 1, got "
                                 f"{omega_range}")
            omega_range = (low, high)
        self.omega_range = omega_range
        self.sim = BatchedSquatSim(n, body, frame_skip=frame_skip,
                                   perturbation_gain=perturbation_gain,
                                   joint_damping=joint_damping, support=support,
                                   friction=friction, backward_push=backward_push)
        self.n, self.body = n, body
        self.task = SquatTask(task, body)
        self.start = start
        self.start_pose = squat_pose(body, start.knee * start.depth, start.hip * start.depth)
        self.depth_range = (start.depth, start.depth)
        self._pose_table: tuple[np.ndarray, np.ndarray] | None = None
        self.time = np.zeros(n)
        self.passed = np.zeros(n, dtype=int)  # steps in a row on which the success test passed
        self.omegas = np.full(n, float(task.omega))
        self.rngs = [np.random.default_rng() for _ in range(n)]
        self.noise_state = np.zeros((n, 3))  # each body's unit motor noise (a low-pass's memory)
        # reference-state initialisation (a training option): states (M, 6), their omegas, share
        self._reference_starts: tuple[np.ndarray, np.ndarray | None, float] | None = None

    def resized(self, n: int, omega_range: tuple[float, float] | None = None) -> SquatBatch:
        """A batch of ``n`` bodies with this batch's settings (and ``omega_range`` if given)."""
        return SquatBatch(n, self.task.config, self.start, self.body,
                          frame_skip=self.sim.frame_skip,
                          perturbation_gain=self.sim.perturbation_gain,
                          joint_damping=float(self.sim.model.dof_damping[0]),
                          omega_range=omega_range or self.omega_range,
                          support=self.sim.support, friction=self.sim.friction,
                          backward_push=self.sim.backward_push, motor_noise=self.motor_noise)

    @property
    def observation_size(self) -> int:
        return 6 if self.omega_range is None else 7

    def seed(self, seeds: list[int | None]) -> None:
        self.rngs = [np.random.default_rng(s) for s in seeds]

    def set_depth_range(self, low: float, high: float) -> None:
        """Draw each new episode's squat depth uniformly from [low, high] (a start curriculum);
        ``low == high == start.depth`` restores the fixed start."""
        if not 0.0 < low <= high <= 1.0:
            raise ValueError(f"depth range must satisfy 0 < low <= high <= 1, got ({low}, {high})")
        self.depth_range = (float(low), float(high))
        if self._pose_table is None:
            depths = np.linspace(0.05, 1.0, 96)
            poses = np.array([squat_pose(self.body, self.start.knee * d, self.start.hip * d)
                              for d in depths])
            self._pose_table = (depths, poses)

    def set_reference_starts(self, states: np.ndarray, omegas: np.ndarray | None,
                             share: float) -> None:
        """Start a ``share`` of the new episodes from a state drawn uniformly from ``states``
        ((M, 6): q, qd; e.g. a reference's rises) with the start noise, and with that state's
        omega from ``omegas`` ((M,)) if the task is omega-conditioned: reference-state
        initialisation (Peng et al. 2018, DeepMimic), a training option. ``share`` 0 (or never
        calling this) leaves every body's random draws as they were."""
        states = np.asarray(states, dtype=float)
        if states.ndim != 2 or states.shape[1] != 6 or not len(states) \
                or not np.isfinite(states).all():
            raise ValueError(f"reference starts: need finite states of shape (M, 6), got "
                             f"{states.shape}")
        if not 0.0 <= share <= 1.0:
            raise ValueError(f"reference starts: share must be in [0, 1], got {share}")
        if omegas is not None:
            omegas = np.asarray(omegas, dtype=float)
            if omegas.shape != (len(states),) or not ((0 <= omegas) & (omegas <= 1)).all():
                raise ValueError(f"reference starts: need one omega in [0, 1] per state, got "
                                 f"shape {omegas.shape}")
        if self.omega_range is not None and omegas is None:
            raise ValueError("reference starts: an omega-conditioned task needs each state's "
                             "omega")
        self._reference_starts = None if share == 0 else (states, omegas, float(share))

    def _start_pose(self, rng: np.random.Generator) -> np.ndarray:
        low, high = self.depth_range
        if low == high == self.start.depth:
            return self.start_pose
        depth = rng.uniform(low, high)
        depths, poses = self._pose_table  # type: ignore[misc]
        return np.array([np.interp(depth, depths, poses[:, j]) for j in range(3)])

    def reset(self, indices: np.ndarray | list[int]) -> None:
        """Start new episodes for the given bodies (noise drawn from each body's generator)."""
        indices = np.asarray(indices, dtype=int)
        s, ref = self.start.noise_scale, self._reference_starts
        states = np.empty((len(indices), 6))  # q, qd of each new episode
        for row, i in zip(states, indices):  # each body's draws from its own generator, in order
            rng = self.rngs[i]
            j = int(rng.integers(len(ref[0]))) if ref is not None and rng.random() < ref[2] \
                else None
            row[:3] = self._start_pose(rng) if j is None else ref[0][j, :3]
            row[3:] = 0.0 if j is None else ref[0][j, 3:]
            row += rng.uniform(-s, s, 6)  # the angles' noise, then the velocities'
            self.noise_state[i] = self.motor_noise.start(rng)
            if self.omega_range is not None:
                self.omegas[i] = rng.uniform(*self.omega_range) if j is None else ref[1][j]
        if len(indices):
            self.sim.set_state(indices, states[:, :3], states[:, 3:])
        self.time[indices] = 0.0
        self.passed[indices] = 0
        self.sim.forward()

    def observation(self) -> np.ndarray:
        parts = [self.sim.qpos, self.sim.qvel]
        if self.omega_range is not None:
            parts.append(self.omegas[:, None])
        obs = np.concatenate(parts, axis=1).astype(np.float32)
        if np.isfinite(obs).all():  # the common case, a tenth of nan_to_num's cost
            return obs
        return np.nan_to_num(obs, nan=0.0, posinf=0.0, neginf=0.0)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        """Advance every body by one control step; returns reward, termination code, info arrays."""
        a = np.clip(np.asarray(action, dtype=float).reshape(self.n, 3), -1.0, 1.0)
        a = np.nan_to_num(a, nan=0.0)
        # the body executes a noisy copy of the command; the task charges the command
        diverged = self.sim.step(self.motor_noise.apply(a, self.rngs, self.noise_state,
                                                        self.sim.dt))
        self.time += self.sim.dt
        sim = self.sim
        com, vel = sim.com, sim.com_velocity
        com[diverged] = np.nan
        charged = sim.delivered if self.task.config.effort_on == "delivered" else a
        reward, code, terms = self.task.evaluate(
            sim.qpos, sim.qvel, com, vel, sim.head_height, charged, self.time,
            None if self.omega_range is None else self.omegas,
            sim.lost_footing if sim.support == "foot" else None, self.passed)
        self.passed = np.where(terms["standing"], self.passed + 1, 0)
        info = {"com": com, "com_velocity": vel, "torque": sim.torque, "omega": self.omegas.copy(),
                "perturbation_force": sim.perturbation.copy(), "time": self.time.copy(), **terms}
        return reward, code, info

    @staticmethod
    def infos(
        info: dict[str, np.ndarray], code: np.ndarray, which: np.ndarray | range
    ) -> list[dict]:
        """Gymnasium ``info`` dicts (NaN-free) of the bodies in ``which``."""
        which = np.asarray(which, dtype=int)
        rows = {k: v[which] for k, v in info.items()}  # only the rows asked for
        rows = {k: (v if np.isfinite(v).all() else np.nan_to_num(v)) for k, v in rows.items()}
        rows = {k: (v if v.ndim > 1 else v.tolist()) for k, v in rows.items()}
        out = []
        for j, i in enumerate(which):
            d = {k: v[j] for k, v in rows.items()}
            if code[i] != RUNNING:
                d.update(SquatBatch.ending(int(code[i])))
            out.append(d)
        return out

    @staticmethod
    def ending(code: int) -> dict:
        """The ``info`` entries of an episode that ended with termination ``code``."""
        reason = TERMINATION_REASONS[code]
        return {"success": reason == "success", "termination_reason": reason,
                "nonfinite": reason == "nonfinite"}
