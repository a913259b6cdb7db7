"""RP, the residual policy (SPEC section 6): executes clip(a_DRL + a_Boids, -1, 1), stores a_DRL."""

from __future__ import annotations

import torch
from arboids.envs.observations import A_BOIDS
from torch import nn

from .networks import DefenderEncoder
from .sac import SACModule


class ResidualModule(SACModule):
    def build_encoder(self, hidden: int, action_dim: int, **options) -> nn.Module:
        return DefenderEncoder(hidden, use_boids=True, action_dim=action_dim, **options)

    def env_action(self, obs: torch.Tensor, stored: torch.Tensor) -> torch.Tensor:
        return (stored + obs[..., A_BOIDS]).clamp(-1.0, 1.0)

    def prior_sample(self, obs: torch.Tensor, limit: float = 1.0) -> torch.Tensor:
        """The stored a_DRL with which RP executes the Boids action: 0."""
        return torch.zeros_like(obs[..., A_BOIDS])
