"""ARBoids (SPEC section 6): a Boids prior blended with a SAC residual by a learned weight theta.

    executed = theta(s) * a_DRL + (1 - theta(s)) * a_Boids        stored = (a_DRL, theta)

The actor's decision features give a tanh-squashed Gaussian a_DRL; the adapter embeds
[a_DRL, a_Boids] with FC(H/4), concatenates the decision features and maps them with one layer
to theta = 0.5 tanh(.) + 0.5 in [0, 1]. theta is part of the stored action Box(3), so the twin
critics score (s, a_DRL, theta) and theta learns through the critic's gradient in the actor
loss. The adapter's weights sit in `pi`, under the actor's optimizer unless the training
config gives them their own (`theta_parameters`, `arboids.training.algorithm.LeagueSACLearner`).
The entropy term covers a_DRL only: `policy` returns the log-probability of a_DRL alone.
Exploration adds N(0, theta_noise) to theta and clips to [theta_min, 1], during training only.
`theta_min` (default 0, the paper) keeps a_DRL in play: theta = theta_min + (1 - theta_min) *
(0.5 tanh(.) + 0.5). At theta = 0 the critic's gradient no longer reaches a_DRL (it is scaled
by theta), only the entropy term does, so a_DRL stops learning and theta = 0 absorbs. With
`theta_detached` the adapter reads the decision features and a_DRL without passing theta's
gradient back into them: otherwise the shared trunk, at the actor's rate, moves theta even while
the adapter itself is held still.

`a_drl: residual` (not the paper's) makes a_DRL = clip(a_Boids + sample): the Gaussian then
proposes a change to the Boids action, as RP's does, so an untrained ARBoids plays Boids at any
theta and SAC's entropy term spreads its exploration around the prior, rather than pulling a
cloned a_DRL off Boids' saturated (+-1) commands. Stored is then (sample, theta).

The adapter's output bias starts at atanh(2 theta_init - 1), so an untrained ARBoids starts
near the Boids prior (theta ~ theta_init, default 0.1) rather than at an even blend with a
random residual, as the paper's curves do (ARBoids starts at the Boids success rate).
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import torch
from arboids.envs.observations import A_BOIDS
from torch import nn

from .networks import DefenderEncoder, SquashedGaussian
from .sac import THRUST_SPACE, SACModule


class ARBoidsHead(nn.Module):
    """Squashed Gaussian a_DRL plus the theta adapter."""

    def __init__(self, hidden: int, log_std_min: float, log_std_max: float, theta_init: float,
                 theta_min: float = 0.0):
        super().__init__()
        self.theta_min = theta_min
        self.gaussian = SquashedGaussian(hidden, log_std_min, log_std_max)
        self.adapter_in = nn.Sequential(nn.Linear(4, hidden // 4), nn.LeakyReLU())
        self.adapter_out = nn.Linear(hidden + hidden // 4, 1)
        with torch.no_grad():
            unit = (theta_init - theta_min) / (1.0 - theta_min)  # theta_init within [theta_min, 1]
            self.adapter_out.bias.fill_(math.atanh(2.0 * unit - 1.0))

    def theta(self, features: torch.Tensor, a_drl: torch.Tensor, a_boids: torch.Tensor) -> torch.Tensor:
        embedded = self.adapter_in(torch.cat([a_drl, a_boids], -1))
        unit = 0.5 * torch.tanh(self.adapter_out(torch.cat([features, embedded], -1))) + 0.5
        return self.theta_min + (1.0 - self.theta_min) * unit


class ARBoidsModule(SACModule):
    stored_action_space = gym.spaces.Box(np.array([-1, -1, 0], np.float32), np.ones(3, np.float32))

    def build_encoder(self, hidden: int, action_dim: int, **options) -> nn.Module:
        return DefenderEncoder(hidden, use_boids=True, action_dim=action_dim, **options)

    def build_head(self, hidden: int) -> nn.Module:
        return ARBoidsHead(hidden, self.settings["log_std_min"], self.settings["log_std_max"],
                           self.settings["theta_init"], self.settings["theta_min"])

    def theta_parameters(self) -> list[nn.Parameter]:
        """The adapter's weights (the learner may give them their own optimizer)."""
        return [*self.pi.adapter_in.parameters(), *self.pi.adapter_out.parameters()]

    def gaussian(self) -> SquashedGaussian:
        return self.pi.gaussian

    def policy(self, obs: torch.Tensor, sample: bool, explore: bool, features=None,
               noise: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        features = self.pi_encoder(self.features(obs) if features is None else features)
        sampled, logp = self.pi.gaussian(features, sample, noise)
        a_drl = self.a_drl(obs, sampled)
        if self.settings["theta_detached"]:  # theta's gradient then trains the adapter alone
            theta = self.pi.theta(features.detach(), a_drl.detach(), obs[..., A_BOIDS])
        else:
            theta = self.pi.theta(features, a_drl, obs[..., A_BOIDS])
        if explore:
            theta = (theta + self.settings["theta_noise"] * torch.randn_like(theta)).clamp(
                self.settings["theta_min"], 1.0)
        return torch.cat([sampled, theta], -1), logp

    def a_drl(self, obs: torch.Tensor, sampled: torch.Tensor) -> torch.Tensor:
        """a_DRL from the Gaussian's sample: the sample itself ("direct", the paper), or the
        Boids action plus the sample, clipped ("residual": a_DRL then starts at a_Boids)."""
        if self.settings["a_drl"] == "residual":
            return (obs[..., A_BOIDS] + sampled).clamp(-1.0, 1.0)
        return sampled

    def env_action(self, obs: torch.Tensor, stored: torch.Tensor) -> torch.Tensor:
        a_drl, theta = self.a_drl(obs, stored[..., :2]), stored[..., 2:]
        return theta * a_drl + (1.0 - theta) * obs[..., A_BOIDS]

    def critic_action(self, obs: torch.Tensor, stored: torch.Tensor) -> torch.Tensor:
        """(a_DRL, theta) as stored (the paper), or the executed blend (`critic_action:
        executed`), whose gradient reaches a_DRL and theta by the chain rule."""
        if self.settings["critic_action"] == "executed":
            return self.env_action(obs, stored)
        return stored

    def critic_action_dim(self) -> int:
        executed = self.settings["critic_action"] == "executed"
        return (THRUST_SPACE if executed else self.stored_action_space).shape[0]

    def prior_sample(self, obs: torch.Tensor, limit: float = 1.0) -> torch.Tensor:
        """The Gaussian's sample with which this module executes the Boids action at any theta
        (direct: a_Boids clipped to [-limit, limit]; residual: 0)."""
        if self.settings["a_drl"] == "residual":
            return torch.zeros_like(obs[..., A_BOIDS])
        return obs[..., A_BOIDS].clamp(-limit, limit)
