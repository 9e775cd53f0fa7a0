"""The inner RL solver: PPO on the batched env that stands up for a given omega (thesis 5.3).

What makes it fast and reliable (all recorded in :class:`SolverConfig`):
- the numpy-batched :class:`~squatsim.envs.vec_env.SquatVecEnv` (one MuJoCo model, many bodies) with
  large PPO batches and few epochs, one torch thread per process;
- a start curriculum: episodes first start from shallow squats, and the depth grows each time
  the training success rate passes a threshold, until every episode starts from the full squat.
  The reward is untouched, so omega keeps its meaning; evaluation always uses the full squat;
- a constant reward scale (0.01) seen by PPO only: returns of ~1000 made the value loss swamp
  the policy gradient under SB3's global gradient-norm clipping (measured: 0 % deterministic
  success after 2M steps unscaled, 100 % after 1.7M scaled). Scaling by a constant does not
  change which policy is optimal; learning curves report unscaled returns.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from comtraj import Episode
from squatsim.envs.vec_env import SquatVecEnv, make_vec_env
from squatsim.physics.task import RUNNING, TERMINATION_REASONS
from squatsim.seeds import derived_seed

#: the policy's action means (:attr:`SolverConfig.action_mean`)
ACTION_MEANS = ("torque", "holding", "support")
#: how the policy's log-std moves during training (:attr:`SolverConfig.log_std_schedule`)
LOG_STD_SCHEDULES = ("learned", "anneal", "fixed")


@dataclass(frozen=True)
class SolverConfig:
    """PPO and curriculum settings of one training (defaults: the tuned quick recipe)."""

    total_steps: int = 1_200_000
    n_envs: int = 64
    n_steps: int = 128
    batch_size: int = 2048
    n_epochs: int = 5
    learning_rate: float = 3e-4
    gamma: float = 1.0  # undiscounted: a discount adds time pressure that swamps EC (docs R10)
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    ent_coef: float = 0.0
    log_std_init: float = -1.0
    net_arch: tuple[int, ...] = (256, 256)  # actor and critic each (thesis appendix B)
    reward_scale: float = 0.01
    curriculum_start: float = 0.3  # first maximum start depth (1 = full squat)
    curriculum_step: float = 0.1
    curriculum_threshold: float = 0.5  # training success rate that advances the depth
    curriculum_width: float = 0.3  # depths drawn from [max - width, max]
    #: a push curriculum (R19): the push's gain starts at this share of the env's and grows
    #: with the start depth, to the env's own when the curriculum reaches the full squat (1: the
    #: env's gain throughout)
    push_curriculum_start: float = 1.0
    eval_episodes: int = 20
    eval_deterministic: bool = False  # evaluate the stochastic policy PPO learned (see docs)
    env_kwargs: dict = field(default_factory=dict)
    #: the policy's mean action: "torque" (SB3's: zero is limp), "holding" (about the torque
    #: that holds the current state, :class:`~squatsim.ppo.policy.HoldingTorquePolicy`; R14) or
    #: "support" (the MTP's inside the foot's bounds, :class:`~squatsim.ppo.policy.
    #: SupportTorquePolicy`; R18)
    action_mean: str = "torque"
    use_sde: bool = False  # gSDE (Raffin et al.): state-dependent exploration noise
    #: a cap on the policy's log-std that falls linearly from ``log_std_init`` to this by the
    #: end of training (None: PPO's learned log-std alone); the exploration noise is torque noise
    #: the body does not have, so a policy trained with it is optimal for a noisier body
    log_std_final: float | None = None
    #: how the log-std moves (R17): "learned" (PPO's updates, under the cap ``log_std_final`` if
    #: set); "anneal" (PPO's until the curriculum reaches the full squat, then no longer learned:
    #: a line from its value there down to ``log_std_final`` at the last step, the learning rate
    #: scaled with the standard deviation, so that an update moves the mean by as many SDs as
    #: when the fall began); "fixed" (never learned: ``log_std_init`` until the full squat, then
    #: the same line)
    log_std_schedule: str = "learned"
    #: demonstrations, an option (issue 30): a noisy reference grid (``squatsim optimal
    #: stochastic``) whose rises' states start ``reference_share`` of the training episodes
    #: (reference-state initialisation,
    #: :func:`~squatsim.optimal.noisy_reference.reference_states`); None: plain PPO
    reference_starts: str | None = None
    reference_share: float = 0.5

    #: the fields added after records were first written, left out of a record at their defaults
    #: so that runs recorded before them resume
    _LATER_FIELDS = ("action_mean", "use_sde", "log_std_final", "reference_starts",
                     "reference_share", "log_std_schedule", "push_curriculum_start")

    def __post_init__(self) -> None:
        if self.total_steps < 1 or self.n_envs < 1 or self.n_steps < 1:
            raise ValueError("solver: total_steps, n_envs and n_steps must be positive")
        if not 0 < self.curriculum_start <= 1:
            raise ValueError(f"solver: curriculum_start must be in (0, 1], got "
                             f"{self.curriculum_start}")
        if "omega" in self.env_kwargs:
            raise ValueError("solver: pass omega to train_policy, not in env_kwargs")
        if self.log_std_final is not None and (self.use_sde or not (
                -10 <= self.log_std_final <= self.log_std_init)):
            raise ValueError(f"solver: log_std_final must be in [-10, log_std_init] and without "
                             f"use_sde, got {self.log_std_final}")
        if self.log_std_schedule not in LOG_STD_SCHEDULES:
            raise ValueError(f"solver: log_std_schedule must be one of "
                             f"{', '.join(LOG_STD_SCHEDULES)}, got {self.log_std_schedule!r}")
        if self.log_std_schedule != "learned" and self.log_std_final is None:
            raise ValueError(f"solver: log_std_schedule {self.log_std_schedule!r} needs "
                             f"log_std_final")
        if not 0.0 <= self.push_curriculum_start <= 1.0:
            raise ValueError(f"solver: push_curriculum_start must be in [0, 1], got "
                             f"{self.push_curriculum_start}")
        if not 0.0 < self.reference_share <= 1.0:
            raise ValueError(f"solver: reference_share must be in (0, 1], got "
                             f"{self.reference_share}")
        if self.action_mean not in ACTION_MEANS:
            raise ValueError(f"solver: action_mean must be one of {', '.join(ACTION_MEANS)}, "
                             f"got {self.action_mean!r}")

    def to_dict(self) -> dict:
        d = asdict(self)
        d["net_arch"] = list(self.net_arch)
        for name in self._LATER_FIELDS:
            if d[name] == type(self).__dataclass_fields__[name].default:
                del d[name]
        return d

    @classmethod
    def from_dict(cls, d: dict) -> SolverConfig:
        d = dict(d)
        if "net_arch" in d:
            d["net_arch"] = tuple(d["net_arch"])
        return cls(**d)


@dataclass(frozen=True)
class TrainingResult:
    """Outcome of one training: evaluation episodes (full squat), curve, wall time, and the
    success rate of the other action mode (deterministic if episodes are stochastic, and vice
    versa) for the record."""

    omega: float
    seed: int
    episodes: list[Episode]
    learning_curve: list[dict]
    wall_time: float
    steps: int
    other_mode_success_rate: float = float("nan")

    @property
    def success_rate(self) -> float:
        return float(np.mean([e.success for e in self.episodes]))


class _Curriculum:
    """Raises the maximum start depth whenever the recent training success rate is high, and
    with it the push's gain (``push_curriculum_start``)."""

    def __init__(self, env: SquatVecEnv, config: SolverConfig) -> None:
        self.env, self.c = env, config
        self.depth = config.curriculum_start
        self.full_gain = env.batch.sim.perturbation_gain
        self._apply()

    @property
    def push_gain(self) -> float:
        """The push's gain at this depth: from ``push_curriculum_start`` of the env's at the
        first depth, linear in the depth, to the env's at the full squat."""
        start, first = self.c.push_curriculum_start, self.c.curriculum_start
        share = 1.0 if first >= 1.0 else (self.depth - first) / (1.0 - first)
        return self.full_gain * (start + (1.0 - start) * min(1.0, share))

    def _apply(self) -> None:
        full = self.env.batch.start.depth  # depths are fractions of the env's own start squat
        if self.depth >= 1.0 - 1e-9:
            self.depth = 1.0
            self.env.batch.set_depth_range(full, full)
        else:
            low = max(0.05, self.depth - self.c.curriculum_width)
            self.env.batch.set_depth_range(full * low, full * self.depth)
        self.env.batch.sim.perturbation_gain = self.push_gain

    def update(self, success_rate: float) -> None:
        if self.depth < 1.0 and success_rate >= self.c.curriculum_threshold:
            self.depth = min(1.0, self.depth + self.c.curriculum_step)
            self._apply()


def train_policy(
    omega: float,
    seed: int,
    config: SolverConfig = SolverConfig(),
    save_path: str | Path | None = None,
    progress: Callable[[int, int], None] | None = None,
    eval_seed: int | None = None,
) -> tuple[object, TrainingResult]:
    """Train PPO for ``omega``; returns the SB3 model and its :class:`TrainingResult`.

    ``progress(steps_done, total_steps)`` is called after every rollout. The evaluation
    episodes are seeded from ``eval_seed`` (default: the evaluation seed
    :func:`squatsim.seeds.derived_seed` gives ``seed``).
    """
    model, curve, wall = train_only(omega, seed, config, save_path, progress)
    if eval_seed is None:
        eval_seed = derived_seed("evaluation", seed)
    episodes, other_rate = evaluate_trained(model, omega, eval_seed, config, config.env_kwargs)
    return model, TrainingResult(omega, seed, episodes, curve, wall, int(model.num_timesteps),
                                 other_rate)


def evaluate_trained(model, omega: float, seed: int, config: SolverConfig,
                     env_kwargs: dict | None = None) -> tuple[list, float]:
    """The evaluation episodes of a trained policy (seeds ``seed + i``: ``seed`` is its
    evaluation seed, :func:`squatsim.ppo.units.evaluation_seed`) in the configured action mode, and
    the success rate of the other mode (deterministic or sampled) on the same starts."""
    kw = dict(seed=seed, env_kwargs=env_kwargs)
    episodes = evaluate_policy(model, omega, config.eval_episodes,
                               deterministic=config.eval_deterministic, **kw)
    other = evaluate_policy(model, omega, config.eval_episodes,
                            deterministic=not config.eval_deterministic, **kw)
    return episodes, float(np.mean([e.success for e in other]))


def train_only(
    omega: float,
    seed: int,
    config: SolverConfig = SolverConfig(),
    save_path: str | Path | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> tuple[object, list[dict], float]:
    """:func:`train_policy` without the evaluation: (model, learning curve, wall time s)."""
    env = make_vec_env(config.n_envs, seed=seed, full_info=False, omega=omega,
                       **config.env_kwargs)
    return _train_ppo(env, seed, config, save_path, progress)


def top_k_return(episodes: list[Episode], k: int = 10) -> float:
    """Algorithm 4's ranking of a policy: the mean return of its top-``k`` successful episodes
    with a usable path (``-inf`` when there are none)."""
    from comtraj.dataset import process_episodes

    top = process_episodes(episodes, top_k=k)["topk_index"]
    return float(np.mean([episodes[i].episode_return for i in top])) if top.size else -np.inf


def train_conditioned_policy(
    seed: int,
    config: SolverConfig = SolverConfig(),
    omega_range: tuple[float, float] = (0.0, 1.0),
    save_path: str | Path | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> tuple[object, list[dict], float]:
    """Train one PPO policy with omega as an input, omega drawn per episode from ``omega_range``.

    Returns the SB3 model, its learning curve and the training wall time (s). Evaluate it at any
    omega with :func:`evaluate_policy` and ``env_kwargs=conditioned_env_kwargs(config)``.
    """
    env = make_vec_env(config.n_envs, seed=seed, full_info=False,
                       **conditioned_env_kwargs(config, omega_range))
    return _train_ppo(env, seed, config, save_path, progress)


def conditioned_env_kwargs(config: SolverConfig,
                           omega_range: tuple[float, float] = (0.0, 1.0)) -> dict:
    """The env arguments of an omega-conditioned training with ``config``."""
    return {**config.env_kwargs, "omega_range": tuple(omega_range)}


def _train_ppo(
    env: SquatVecEnv, seed: int, config: SolverConfig, save_path: str | Path | None,
    progress: Callable[[int, int], None] | None,
) -> tuple[object, list[dict], float]:
    """PPO with the start curriculum and the reward scale on ``env``: (model, curve, wall s)."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.logger import Logger
    from stable_baselines3.common.vec_env import VecEnvWrapper

    torch.set_num_threads(1)
    if config.reference_starts is not None:  # demonstrations: the env's own omega or range
        from squatsim.optimal.noisy_reference import reference_states

        conditioned = env.batch.omega_range
        states, omegas = reference_states(config.reference_starts,
                                          None if conditioned else env.omega,
                                          conditioned or (0.0, 1.0))
        env.batch.set_reference_starts(states, omegas if conditioned else None,
                                       config.reference_share)
    curriculum = _Curriculum(env, config)

    class ScaledReward(VecEnvWrapper):
        def reset(self):
            return self.venv.reset()

        def step_wait(self):
            obs, reward, done, infos = self.venv.step_wait()
            return obs, reward * config.reward_scale, done, infos

    curve: list[dict] = []
    t0 = time.perf_counter()

    class Monitor(BaseCallback):
        """Learning curve (per rollout) and the curriculum's success signal."""

        def __init__(self) -> None:
            super().__init__()
            self.returns = np.zeros(config.n_envs)
            self.finished: list[tuple[float, bool]] = []

        def _on_step(self) -> bool:
            self.returns += self.locals["rewards"] / config.reward_scale
            for i in np.flatnonzero(self.locals["dones"]):
                self.finished.append((self.returns[i], bool(self.locals["infos"][i]["success"])))
                self.returns[i] = 0.0
            return True

        def _on_rollout_end(self) -> None:
            if self.finished:
                rets, succ = zip(*self.finished)
                rate = float(np.mean(succ))
                curve.append({"steps": self.num_timesteps,
                              "wall_time": round(time.perf_counter() - t0, 3),
                              "episodes": len(succ), "mean_return": float(np.mean(rets)),
                              "success_rate": rate, "start_depth": curriculum.depth,
                              "push_gain": round(curriculum.push_gain, 4),
                              "log_std": round(float(self.model.policy.log_std.detach().mean()),
                                               4)})
                curriculum.update(rate)
            self.finished = []
            if progress is not None:
                progress(self.num_timesteps, config.total_steps)

        def _on_rollout_start(self) -> None:
            self._set_log_std()

        def _on_training_end(self) -> None:
            self._set_log_std()

        def _set_log_std(self) -> None:
            """The exploration noise where training has got to (``log_std_final``): each
            rollout is sampled, and the trained policy left, under it."""
            if config.log_std_final is None:
                return
            log_std = self.model.policy.log_std
            if config.log_std_schedule == "learned":  # a cap on a line over the whole training
                done = min(1.0, self.num_timesteps / config.total_steps)
                cap = config.log_std_init + done * (config.log_std_final - config.log_std_init)
                with torch.no_grad():
                    log_std.clamp_(max=cap)
                return
            if anneal["from"] is None and curriculum.depth >= 1.0:  # the full squat: the fall
                anneal["from"] = self.num_timesteps                  # starts from here
                anneal["start"] = log_std.detach().clone()
                log_std.requires_grad_(False)
            if anneal["from"] is None:
                return
            done = min(1.0, (self.num_timesteps - anneal["from"])
                       / max(1, config.total_steps - anneal["from"]))
            start = anneal["start"]
            with torch.no_grad():
                log_std.copy_(start + done * (config.log_std_final - start))
            anneal["learning_rate"] = config.learning_rate * float(
                torch.exp((log_std - start).mean()))

    torch.manual_seed(seed)
    arch = list(config.net_arch)
    policy_kwargs: dict = dict(net_arch=dict(pi=arch, vf=arch), log_std_init=config.log_std_init)
    policy: object = "MlpPolicy"
    if config.action_mean == "holding":
        from squatsim.ppo.policy import HoldingTorquePolicy

        policy, policy_kwargs["body"] = HoldingTorquePolicy, env.batch.body
    elif config.action_mean == "support":
        from squatsim.ppo.policy import SupportTorquePolicy

        policy = SupportTorquePolicy  # the task's push, not a push curriculum's current one:
        policy_kwargs.update(body=env.batch.body, perturbation_gain=curriculum.full_gain,
                             backward_push=env.batch.sim.backward_push)  # as judged and saved
    model = PPO(
        policy, ScaledReward(env), n_steps=config.n_steps, batch_size=config.batch_size,
        n_epochs=config.n_epochs, learning_rate=config.learning_rate, gamma=config.gamma,
        gae_lambda=config.gae_lambda, clip_range=config.clip_range, ent_coef=config.ent_coef,
        use_sde=config.use_sde, policy_kwargs=policy_kwargs, seed=seed, device="cpu", verbose=0,
    )
    # no log folder: SB3's default logger makes an empty /tmp/SB3-* folder for every model
    model.set_logger(Logger(folder=None, output_formats=[]))
    anneal: dict = {"from": None, "start": None, "learning_rate": config.learning_rate}
    if config.log_std_schedule != "learned":  # the schedule sets the log-std and the step size
        model.lr_schedule = lambda _progress: anneal["learning_rate"]
        if config.log_std_schedule == "fixed":
            model.policy.log_std.requires_grad_(False)
    model.learn(config.total_steps, callback=Monitor())
    wall = time.perf_counter() - t0
    if save_path is not None:
        Path(save_path).parent.mkdir(parents=True, exist_ok=True)
        model.save(save_path)
    return model, curve, wall


def evaluate_policy(
    model, omega: float | np.ndarray, n_episodes: int, seed: int,
    env_kwargs: dict | None = None, deterministic: bool = True,
) -> list[Episode]:
    """Run ``n_episodes`` full-squat episodes in one batch (seeds ``seed + i``) and record them.

    Stochastic actions are drawn from torch's generator, seeded with ``seed`` here. With an
    ``omega_range`` in ``env_kwargs`` (an omega-conditioned policy) every episode gets ``omega``,
    which may then also be an array of one omega per episode.
    """
    import torch

    omegas = np.broadcast_to(np.asarray(omega, dtype=float), (n_episodes,))
    torch.manual_seed(seed)
    template = SquatVecEnv(1, omega=float(omegas[0]), **(env_kwargs or {}))
    t = template.batch
    if t.omega_range is None and np.ptp(omegas) > 0:
        raise ValueError("one omega per episode needs an omega-conditioned policy "
                         "(omega_range in env_kwargs)")
    batch = t.resized(n_episodes, omega_range=None if t.omega_range is None
                      else (float(omegas.min()), float(omegas.max())))
    batch.seed([seed + i for i in range(n_episodes)])
    batch.reset(range(n_episodes))
    if t.omega_range is not None:
        batch.omegas[:] = omegas
    sim = batch.sim
    com, zeros = sim.com, np.zeros((n_episodes, 3))
    times, xs, ys, torques = [np.zeros(n_episodes)], [com[:, 0]], [com[:, 1]], [zeros]
    rewards, codes = [], []
    alive = np.ones(n_episodes, dtype=bool)
    final = np.zeros(n_episodes, dtype=int)
    while alive.any():
        action, _ = model.predict(batch.observation(), deterministic=deterministic)
        action = np.where(alive[:, None], action, 0.0)
        reward, code, info = batch.step(action)
        times.append(info["time"])
        xs.append(info["com"][:, 0])
        ys.append(info["com"][:, 1])
        torques.append(info["torque"])
        rewards.append(np.where(alive, reward, 0.0))
        codes.append(code)
        ended = alive & (code != RUNNING)
        final[ended] = code[ended]
        alive &= code == RUNNING
        if ended.any():  # park finished bodies at the start so none can blow up the model
            batch.reset(np.flatnonzero(ended))
    codes_arr = np.array(codes)
    records = []
    for i in range(n_episodes):
        length = int(np.argmax(codes_arr[:, i] != RUNNING)) + 1
        sl = slice(0, length + 1)
        records.append(Episode(
            time=np.array(times)[sl, i], com_x=np.nan_to_num(np.array(xs)[sl, i]),
            com_y=np.nan_to_num(np.array(ys)[sl, i]), torque=np.array(torques)[sl, i],
            episode_return=float(np.array(rewards)[:length, i].sum()),
            success=bool(final[i] == 1), termination_reason=TERMINATION_REASONS[final[i]],
            seed=seed + i,
        ))
    return records


def write_learning_curve(path: str | Path, curve: list[dict]) -> Path:
    """The learning curve as CSV (one row per PPO rollout)."""
    from plumbing.files import write_rows

    fields = ["steps", "wall_time", "episodes", "mean_return", "success_rate", "start_depth",
              "log_std", "push_gain"]
    return write_rows(path, curve, fields)

