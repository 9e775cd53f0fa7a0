"""PPO's policy with its mean action about the body's holding torque (deviation R14).

With SB3's default policy a zero output is zero torque: the body starts limp, and from the squat it
drops at about 0.8 g, so that a knee or hip torque of 10 % of its limit in the wrong direction
lifts the feet off the floor within two control steps (``docs/results.md``, "PPO on the noisy
body"). Here the Gaussian's mean is the network's output plus the torque that holds the current
state against gravity and the velocity products (MuJoCo's ``qfrc_bias``, the chain's
:func:`~squatsim.physics.dynamics.chain_terms` with no push), normalised by the torque limits:
a fixed, model-based term (gravity compensation, as in robot control), learned from nothing. The
env, its torque limits, its noise and its reward are unchanged: the action is still the torque
command, clipped to [-1, 1] and charged as before, so a policy saved with this class is used like
any other (``PPO.load``; evaluations take its mean action).
"""

from __future__ import annotations

from typing import Any

import torch
from stable_baselines3.common.distributions import (
    DiagGaussianDistribution,
    Distribution,
    StateDependentNoiseDistribution,
)
from stable_baselines3.common.policies import ActorCriticPolicy

from squatsim.physics.body import REFERENCE_BODY, BodyModel
from squatsim.physics.dynamics import chain_terms


def holding_torque(body: BodyModel, obs: torch.Tensor) -> torch.Tensor:
    """The normalised torques (B, 3) that hold each observed state (q, qd: the first 6 columns)
    against gravity and the velocity products: zero joint acceleration with no push."""
    q, qd = obs[:, :3].T, obs[:, 3:6].T
    terms = chain_terms(body, list(q), list(qd), 0.0, sin=torch.sin, cos=torch.cos,
                        sqrt=torch.sqrt)
    limits = torch.as_tensor(body.torque_limits, dtype=obs.dtype, device=obs.device)
    return -torch.stack(list(terms.bias), dim=1) / limits


class HoldingTorquePolicy(ActorCriticPolicy):
    """SB3's actor-critic with the action mean ``network(obs) + holding_torque(obs)``; ``body``
    (a policy keyword argument) is the body the holding torque is computed for."""

    def __init__(self, *args: Any, body: BodyModel = REFERENCE_BODY, **kwargs: Any) -> None:
        self.body = body
        super().__init__(*args, **kwargs)

    def _distribution(self, latent_pi: torch.Tensor, obs: torch.Tensor) -> Distribution:
        mean = self.action_net(latent_pi) + holding_torque(self.body, obs.float())
        if isinstance(self.action_dist, DiagGaussianDistribution):
            return self.action_dist.proba_distribution(mean, self.log_std)
        if isinstance(self.action_dist, StateDependentNoiseDistribution):
            return self.action_dist.proba_distribution(mean, self.log_std, latent_pi)
        raise ValueError("HoldingTorquePolicy: a continuous (Gaussian) action space only")

    def _latents(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        features = self.extract_features(obs)
        if self.share_features_extractor:
            return self.mlp_extractor(features)
        pi_features, vf_features = features
        return (self.mlp_extractor.forward_actor(pi_features),
                self.mlp_extractor.forward_critic(vf_features))

    def forward(self, obs: torch.Tensor, deterministic: bool = False):
        latent_pi, latent_vf = self._latents(obs)
        distribution = self._distribution(latent_pi, obs)
        actions = distribution.get_actions(deterministic=deterministic)
        log_prob = distribution.log_prob(actions)
        return actions.reshape((-1, *self.action_space.shape)), self.value_net(latent_vf), log_prob

    def evaluate_actions(self, obs: torch.Tensor, actions: torch.Tensor):
        latent_pi, latent_vf = self._latents(obs)
        distribution = self._distribution(latent_pi, obs)
        return self.value_net(latent_vf), distribution.log_prob(actions), distribution.entropy()

    def get_distribution(self, obs: torch.Tensor) -> Distribution:
        features = super(ActorCriticPolicy, self).extract_features(obs,
                                                                   self.pi_features_extractor)
        return self._distribution(self.mlp_extractor.forward_actor(features), obs)
