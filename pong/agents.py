"""The four agents of thesis section 4.7 and this project's PPO setup (appendix A)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import torch
from stable_baselines3 import PPO
from stable_baselines3.common.logger import Logger
from stable_baselines3.common.vec_env import VecEnv

from pong.kernels import SigmoidTanh, narrow_first_layers
from pong.noise import VecObservationNoise
from pong.staging import FrameCounter, StageSchedule, VecStagedPerception


@dataclass(frozen=True)
class AgentSpec:
    """Which perception an agent trains and is tested with."""

    noisy: bool
    staged: bool


AGENTS: dict[str, AgentSpec] = {
    "AC": AgentSpec(noisy=False, staged=False),
    "PDAC": AgentSpec(noisy=False, staged=True),
    "NAC": AgentSpec(noisy=True, staged=False),
    "NPDAC": AgentSpec(noisy=True, staged=True),
}


KERNELS = ("fast", "torch")
LEGACY_KERNELS = "torch"


@dataclass(frozen=True)
class PPOSettings:
    """PPO hyper-parameters. Appendix A fixes only the network (actor and critic 128x128); the
    rest is this project's choice: many batched games, large minibatches and few epochs for
    speed. The rollout (n_envs x n_steps = 4,096 frames), minibatch and epochs give 16 gradient
    steps of 1,024 frames per 4,096 frames trained."""

    n_envs: int = 256
    n_steps: int = 16
    batch_size: int = 1024
    n_epochs: int = 4
    learning_rate: float = 3e-4
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    ent_coef: float = 0.01
    vf_coef: float = 0.5
    fused_adam: bool = True  # the same Adam update in one kernel (faster on CPU)
    net_arch: dict = field(default_factory=lambda: {"pi": [128, 128], "vf": [128, 128]})
    # "fast": tanh and the first layers' backward in pong.kernels' faster forms (the same
    # functions); "torch": nn.Tanh and nn.Linear, what records without this field were made with
    kernels: str = "fast"

    def __post_init__(self) -> None:
        if self.kernels not in KERNELS:
            raise ValueError(f"PPOSettings: kernels {self.kernels!r} is not one of {KERNELS}")

    def to_dict(self) -> dict:
        return asdict(self)

    @staticmethod
    def from_dict(d: dict) -> PPOSettings:
        """Settings as recorded; a record without ``kernels`` predates them: "torch"."""
        return PPOSettings(**{"kernels": LEGACY_KERNELS, **d})


# The settings before the throughput work of issue 13 (64 games x 64 steps; same rollout size,
# minibatch, epochs and coefficients), kept for benchmarks and comparisons.
PREVIOUS_PPO_SETTINGS = PPOSettings(n_envs=64, n_steps=64, fused_adam=False, kernels="torch")


def configure_torch(threads: int = 1) -> None:
    """torch on `threads` threads, without argument checks in torch.distributions.

    SB3 builds a Categorical for every forward pass; checking its logits costs time and changes
    no number (the checks only raise on invalid input).
    """
    torch.set_num_threads(threads)
    torch.distributions.Distribution.set_default_validate_args(False)


def with_perception(
    venv: VecEnv,
    spec: AgentSpec,
    *,
    noise_variance: float,
    noise_clip: bool,
    noise_seed: int | None,
    schedule: StageSchedule,
    counter: FrameCounter,
    advance: bool,
) -> VecEnv:
    """venv seen through the agent's perception: noise first, then the stage mask (so hidden
    entries are exactly 0.5 even for the noisy staged agent)."""
    if spec.noisy:
        venv = VecObservationNoise(venv, noise_variance, clip=noise_clip, seed=noise_seed)
    if spec.staged:
        venv = VecStagedPerception(venv, schedule, counter, advance=advance)
    return venv


def make_ppo(venv: VecEnv, settings: PPOSettings, seed: int | None) -> PPO:
    """SB3 PPO with actor and critic of 128x128 (appendix A) on CPU; Adam with SB3's eps; tanh
    units, in pong.kernels' faster forms if ``settings.kernels`` is "fast"."""
    policy_kwargs: dict = {"net_arch": dict(settings.net_arch)}
    if settings.fused_adam:
        policy_kwargs["optimizer_kwargs"] = {"eps": 1e-5, "fused": True}
    if settings.kernels == "fast":
        policy_kwargs["activation_fn"] = SigmoidTanh
    model = PPO(
        "MlpPolicy",
        venv,
        n_steps=settings.n_steps,
        batch_size=settings.batch_size,
        n_epochs=settings.n_epochs,
        learning_rate=settings.learning_rate,
        gamma=settings.gamma,
        gae_lambda=settings.gae_lambda,
        clip_range=settings.clip_range,
        ent_coef=settings.ent_coef,
        vf_coef=settings.vf_coef,
        policy_kwargs=policy_kwargs,
        seed=seed,
        device="cpu",
        verbose=0,
    )
    # no log folder: SB3's default logger makes an empty /tmp/SB3-* folder for every model
    model.set_logger(Logger(folder=None, output_formats=[]))
    if settings.kernels == "fast":
        narrow_first_layers(model.policy.mlp_extractor)
    return model
