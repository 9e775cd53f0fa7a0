"""PPO's policies with a model-based mean action: about the body's holding torque (deviation R14),
or with the MTP's inside what the foot can deliver (R18).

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
from squatsim.physics.dynamics import GRAVITY, chain_terms
from squatsim.physics.sim import support_bounds


def holding_torque(body: BodyModel, obs: torch.Tensor) -> torch.Tensor:
    """The normalised torques (B, 3) that hold each observed state (q, qd: the first 6 columns)
    against gravity and the velocity products: zero joint acceleration with no push."""
    q, qd = obs[:, :3].T, obs[:, 3:6].T
    terms = chain_terms(body, list(q), list(qd), 0.0, sin=torch.sin, cos=torch.cos,
                        sqrt=torch.sqrt)
    limits = torch.as_tensor(body.torque_limits, dtype=obs.dtype, device=obs.device)
    return -torch.stack(list(terms.bias), dim=1) / limits


def support_bounds_torch(body: BodyModel, obs: torch.Tensor, knee_hip: torch.Tensor,
                         gain: float, backward_push: bool) -> tuple[torch.Tensor, torch.Tensor]:
    """The normalised MTP torques (B,) ``[low, high]`` the foot can deliver in each observed
    state with the knee and hip torques ``knee_hip`` (B, 2; normalised) and the push of ``gain``:
    the simulator's support bounds (:func:`squatsim.physics.sim.support_bounds`) from the
    chain's equations of motion, ``M qdd = tau + bias``, at the start of the control step."""
    q, qd = obs[:, :3].T, obs[:, 3:6].T
    terms = chain_terms(body, list(q), list(qd), gain, backward_only=backward_push,
                        sin=torch.sin, cos=torch.cos, sqrt=torch.sqrt)
    limits = torch.as_tensor(body.torque_limits, dtype=obs.dtype, device=obs.device)
    mass = torch.stack([torch.stack(row, dim=-1) for row in terms.mass_matrix], dim=-2)
    bias = torch.stack(list(terms.bias), dim=1)
    forces = bias + torch.cat([torch.zeros_like(knee_hip[:, :1]), knee_hip * limits[1:]], dim=1)
    unit = torch.zeros_like(forces)
    unit[:, 0] = 1.0
    qdd = torch.linalg.solve(mass, torch.stack([forces, unit], dim=2))  # (B, 3, 2)
    jac_z = torch.stack(list(terms.com_jac[1]), dim=1)  # (B, 3)
    chain = sum(seg.mass for seg in body.segments)
    fz0 = chain * (GRAVITY + terms.com_acc0[1] + (jac_z * qdd[..., 0]).sum(1))
    dfz = chain * (jac_z * qdd[..., 1]).sum(1)
    low, high = support_bounds(fz0, dfz, body.heel_x, body.toe_x, where=torch.where)
    return low / limits[0], high / limits[0]


class BodyMeanPolicy(ActorCriticPolicy):
    """SB3's actor-critic whose Gaussian's mean is computed from the network's output and the
    body's mechanics (:meth:`_mean`, for a subclass); ``body`` is a policy keyword argument."""

    def __init__(self, *args: Any, body: BodyModel = REFERENCE_BODY, **kwargs: Any) -> None:
        self.body = body
        super().__init__(*args, **kwargs)

    def _mean(self, latent_pi: torch.Tensor, obs: torch.Tensor) -> torch.Tensor:
        raise NotImplementedError

    def _distribution(self, latent_pi: torch.Tensor, obs: torch.Tensor) -> Distribution:
        mean = self._mean(latent_pi, obs)
        if isinstance(self.action_dist, DiagGaussianDistribution):
            return self.action_dist.proba_distribution(mean, self.log_std)
        if isinstance(self.action_dist, StateDependentNoiseDistribution):
            return self.action_dist.proba_distribution(mean, self.log_std, latent_pi)
        raise ValueError(f"{type(self).__name__}: a continuous (Gaussian) action space only")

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


class HoldingTorquePolicy(BodyMeanPolicy):
    """The action mean ``network(obs) + holding_torque(obs)``, for the policy's ``body``."""

    def _mean(self, latent_pi: torch.Tensor, obs: torch.Tensor) -> torch.Tensor:
        return self.action_net(latent_pi) + holding_torque(self.body, obs.float())


class SupportTorquePolicy(BodyMeanPolicy):
    """SB3's actor-critic whose mean MTP torque lies inside what the foot can deliver (R18): the
    network's MTP output ``y`` places it at ``mid + half tanh(y)`` of the support's bounds
    (:func:`support_bounds_torch`, for the mean knee and hip torques, which are the network's own,
    as in SB3's policy). With SB3's policy the mean MTP command sits where the support clips it,
    and there neither the motion nor the exploration noise gives it a gradient. The env is
    unchanged: the action is the torque command. ``perturbation_gain`` and ``backward_push`` are
    the env's push (policy keyword arguments, beside ``body``)."""

    def __init__(self, *args: Any, perturbation_gain: float = 30.0, backward_push: bool = True,
                 **kwargs: Any) -> None:
        self.perturbation_gain, self.backward_push = float(perturbation_gain), bool(backward_push)
        super().__init__(*args, **kwargs)

    def _mean(self, latent_pi: torch.Tensor, obs: torch.Tensor) -> torch.Tensor:
        out = self.action_net(latent_pi)
        with torch.no_grad():  # the bounds are the state's, not something to learn through
            low, high = support_bounds_torch(self.body, obs[:, :6].double(),
                                             out[:, 1:].double().clamp(-1.0, 1.0),
                                             self.perturbation_gain, self.backward_push)
        mid, half = ((low + high) / 2).to(out.dtype), ((high - low) / 2).to(out.dtype)
        mtp = (mid + half * torch.tanh(out[:, 0])).clamp(-1.0, 1.0)
        return torch.cat([mtp[:, None], out[:, 1:]], dim=1)
