"""Run episodes of the single env with a policy and record what a researcher looks at."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from comtraj import Episode
from squatsim.envs.squat_to_stand import SquatToStandEnv

Policy = Callable[[np.ndarray], np.ndarray]


def zero_policy(obs: np.ndarray) -> np.ndarray:
    return np.zeros(3, dtype=np.float32)


def random_policy(seed: int | None = None) -> Policy:
    rng = np.random.default_rng(seed)
    return lambda obs: rng.uniform(-1, 1, 3).astype(np.float32)


def load_policy(spec: str | Path | None, seed: int | None = None) -> Policy:
    """``None``/``"zero"``: no torque; ``"random"``: uniform torques; else an SB3 PPO zip file
    (deterministic actions)."""
    if spec is None or str(spec) == "zero":
        return zero_policy
    if str(spec) == "random":
        return random_policy(seed)
    path = Path(spec)
    if not path.exists():
        raise FileNotFoundError(f"{path}: policy file not found")
    from stable_baselines3 import PPO

    model = PPO.load(path, device="cpu")
    return lambda obs: model.predict(obs, deterministic=True)[0]


def run_episode(
    env: SquatToStandEnv,
    policy: Policy,
    seed: int | None = None,
    frame_callback: Callable[[np.ndarray], None] | None = None,
) -> Episode:
    """Play one episode; pass ``frame_callback`` to receive rendered frames (render_mode set)."""
    obs, info = env.reset(seed=seed)
    times, xs, ys, torques = [0.0], [info["com"][0]], [info["com"][1]], [np.zeros(3)]
    total, done = 0.0, False
    if frame_callback is not None:
        frame_callback(env.render())
    while not done:
        obs, reward, done, _, info = env.step(policy(obs))
        total += reward
        times.append(info["time"])
        xs.append(info["com"][0])
        ys.append(info["com"][1])
        torques.append(info["torque"])
        if frame_callback is not None:
            frame_callback(env.render())
    return Episode(
        time=np.array(times), com_x=np.array(xs), com_y=np.array(ys), torque=np.array(torques),
        episode_return=float(total), success=bool(info["success"]),
        termination_reason=str(info["termination_reason"]), seed=-1 if seed is None else seed,
    )


def write_mp4(frames: list[np.ndarray], path: str | Path, fps: int) -> Path:
    """Encode RGB frames as H.264 MP4 (imageio-ffmpeg)."""
    import imageio.v2 as imageio

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with imageio.get_writer(path, fps=fps, codec="libx264", macro_block_size=8,
                            ffmpeg_log_level="error") as writer:
        for frame in frames:
            writer.append_data(frame)
    return path


def render_episode(
    env_kwargs: dict, policy: Policy, path: str | Path, seed: int | None = 0,
    width: int = 480, height: int = 480,
) -> tuple[Path, Episode, int]:
    """Play one episode offscreen and write it as MP4; returns (path, record, frame count)."""
    env = SquatToStandEnv(**env_kwargs, render_mode="rgb_array", width=width, height=height)
    frames: list[np.ndarray] = []
    try:
        record = run_episode(env, policy, seed=seed, frame_callback=frames.append)
    finally:
        env.close()
    return write_mp4(frames, path, env.metadata["render_fps"]), record, len(frames)


def simulate(
    n_episodes: int, policy: Policy, env_kwargs: dict | None = None, seed: int = 0
) -> list[Episode]:
    """``n_episodes`` headless episodes with seeds ``seed, seed + 1, ...``."""
    if n_episodes < 1:
        raise ValueError(f"n_episodes must be >= 1, got {n_episodes}")
    env = SquatToStandEnv(**(env_kwargs or {}))
    return [run_episode(env, policy, seed=seed + k) for k in range(n_episodes)]


def to_trajectories(records: list[Episode], subject: str | None = None) -> list:
    """COM paths of episodes as :class:`comtraj.ComTrajectory` (trial = episode number, from 1).

    Validation is relaxed (a falling episode does not rise): these are raw simulator output.
    """
    from comtraj import ComTrajectory

    return [
        ComTrajectory(r.time, r.com_x, r.com_y, subject=subject, trial=k + 1,
                      source="simulation", min_samples=2, min_rise=-np.inf)
        for k, r in enumerate(records)
    ]
