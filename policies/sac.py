"""The SAC RLModule every learned policy builds on, plus vanilla SAC and the attacker's SAC.

A module has an actor (`pi_encoder` -> `pi`) and twin critics (`qf_encoder` -> `qf`,
`qf_twin_encoder` -> `qf_twin`), the attribute names RLlib's `SACTorchLearner` builds its four
optimizers from, and it produces exactly the forward-train outputs that learner's continuous
loss reads (`qf_preds`, `qf_twin_preds`, `q_curr`, `q_target_next`, `logp_resampled`,
`logp_next_resampled`). The learner itself stays stock.

Two actions per step:
    Columns.ACTIONS          the *stored* action: what replay holds and the critics score
    Columns.ACTIONS_FOR_ENV  the *executed* thrust command in [-1, 1]^2 sent to env.step
Vanilla SAC stores what it executes; ARBoids stores (a_DRL, theta) and executes the blend
(policies/arboids.py); RP stores a_DRL and executes the clipped sum (policies/residual.py).
RLlib's env runner sends ACTIONS_FOR_ENV to the env and keeps ACTIONS in the episode, provided
the algorithm runs with `normalize_actions=False, clip_actions=False` (otherwise the
NormalizeAndClipActions connector overwrites ACTIONS_FOR_ENV with ACTIONS).

Exploration: the squashed Gaussian is sampled; `uniform_exploration = True` (set by the
trainer during the random warm-up) replaces it with uniform draws over the stored action space.
Inference is deterministic (the tanh of the mean).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import torch
from ray.rllib.algorithms.sac.sac_learner import QF_PREDS, QF_TWIN_PREDS
from ray.rllib.core.columns import Columns
from ray.rllib.core.learner.utils import make_target_network
from ray.rllib.core.rl_module.apis import InferenceOnlyAPI, QNetAPI, TargetNetworkAPI
from ray.rllib.core.rl_module.torch.torch_rl_module import TorchRLModule
from torch import nn

from .networks import AttackerEncoder, DefenderEncoder, SquashedGaussian

DEFAULT_MODEL_CONFIG: dict[str, Any] = {
    "hidden": 512,  # H of SPEC section 6 (release size)
    "log_std_min": -20.0,
    "log_std_max": 2.0,
    "theta_noise": 0.1,  # ARBoids: std of the exploration noise on theta
    "theta_init": 0.1,  # ARBoids: theta of the untrained adapter (bias), near the Boids prior
    "theta_detached": False,  # ARBoids: theta's gradient reaches the adapter only, not the trunk
}

THRUST_SPACE = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)


class SACModule(TorchRLModule, InferenceOnlyAPI, QNetAPI, TargetNetworkAPI):
    """Base SAC module: subclasses choose the encoder and, if needed, the action mapping."""

    framework = "torch"
    stored_action_space: gym.spaces.Box = THRUST_SPACE

    def setup(self):
        self.settings = {**DEFAULT_MODEL_CONFIG, **(self.model_config or {})}
        hidden = self.settings["hidden"]
        self.pi_encoder = self.build_encoder(hidden, action_dim=0)
        self.pi = self.build_head(hidden)
        if not self.inference_only:
            action_dim = self.stored_action_space.shape[0]
            self.qf_encoder = self.build_encoder(hidden, action_dim)
            self.qf = nn.Linear(hidden, 1)
            self.qf_twin_encoder = self.build_encoder(hidden, action_dim)
            self.qf_twin = nn.Linear(hidden, 1)
        self.uniform_exploration = False

    # ---- what subclasses vary ---------------------------------------------------------------
    def build_encoder(self, hidden: int, action_dim: int) -> nn.Module:
        raise NotImplementedError

    def build_head(self, hidden: int) -> nn.Module:
        return SquashedGaussian(hidden, self.settings["log_std_min"], self.settings["log_std_max"])

    def policy(self, obs: torch.Tensor, sample: bool, explore: bool) -> tuple[torch.Tensor, torch.Tensor]:
        """(stored action, log-probability of its a_DRL part)."""
        return self.pi(self.pi_encoder(obs), sample)

    def env_action(self, obs: torch.Tensor, stored: torch.Tensor) -> torch.Tensor:
        """The executed thrust command for a stored action."""
        return stored

    # ---- RLModule forward passes ------------------------------------------------------------
    def _act(self, obs: torch.Tensor, action: torch.Tensor) -> dict[str, torch.Tensor]:
        return {Columns.ACTIONS: action, Columns.ACTIONS_FOR_ENV: self.env_action(obs, action)}

    def _forward_inference(self, batch: dict, **kwargs) -> dict:
        obs = batch[Columns.OBS]
        return self._act(obs, self.policy(obs, sample=False, explore=False)[0])

    def _forward_exploration(self, batch: dict, **kwargs) -> dict:
        obs = batch[Columns.OBS]
        if self.uniform_exploration:
            low = obs.new_tensor(self.stored_action_space.low)
            high = obs.new_tensor(self.stored_action_space.high)
            action = low + (high - low) * torch.rand(*obs.shape[:-1], low.numel(), device=obs.device)
        else:
            action = self.policy(obs, sample=True, explore=True)[0]
        return self._act(obs, action)

    def _forward_train(self, batch: dict, **kwargs) -> dict:
        obs, next_obs = batch[Columns.OBS], batch[Columns.NEXT_OBS]
        out = {
            QF_PREDS: self._q(self.qf_encoder, self.qf, obs, batch[Columns.ACTIONS]),
            QF_TWIN_PREDS: self._q(self.qf_twin_encoder, self.qf_twin, obs, batch[Columns.ACTIONS]),
        }
        action, out["logp_resampled"] = self.policy(obs, sample=True, explore=False)
        # The actor's loss needs dQ/d(action) but must not move the critics.
        critic_params = self.critic_parameters()
        for p in critic_params:
            p.requires_grad_(False)
        out["q_curr"] = self.compute_q_values({Columns.OBS: obs, Columns.ACTIONS: action})
        for p in critic_params:
            p.requires_grad_(True)
        with torch.no_grad():
            next_action, out["logp_next_resampled"] = self.policy(next_obs, sample=True, explore=False)
            out["q_target_next"] = self.forward_target({Columns.OBS: next_obs, Columns.ACTIONS: next_action})
        return out

    # ---- critics and target networks --------------------------------------------------------
    @staticmethod
    def _q(encoder: nn.Module, head: nn.Module, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return head(encoder(obs, action)).squeeze(-1)

    def critic_parameters(self) -> list[nn.Parameter]:
        return [p for m in (self.qf_encoder, self.qf, self.qf_twin_encoder, self.qf_twin)
                for p in m.parameters()]

    def compute_q_values(self, batch: dict) -> torch.Tensor:
        obs, action = batch[Columns.OBS], batch[Columns.ACTIONS]
        return torch.min(self._q(self.qf_encoder, self.qf, obs, action),
                         self._q(self.qf_twin_encoder, self.qf_twin, obs, action))

    def make_target_networks(self):
        for name in ("qf_encoder", "qf", "qf_twin_encoder", "qf_twin"):
            setattr(self, f"target_{name}", make_target_network(getattr(self, name)))

    def get_target_network_pairs(self):
        return [(getattr(self, name), getattr(self, f"target_{name}"))
                for name in ("qf_encoder", "qf", "qf_twin_encoder", "qf_twin")]

    def forward_target(self, batch: dict) -> torch.Tensor:
        obs, action = batch[Columns.OBS], batch[Columns.ACTIONS]
        return torch.min(self._q(self.target_qf_encoder, self.target_qf, obs, action),
                         self._q(self.target_qf_twin_encoder, self.target_qf_twin, obs, action))

    def get_non_inference_attributes(self) -> list[str]:
        return ["qf_encoder", "qf", "qf_twin_encoder", "qf_twin", "target_qf_encoder",
                "target_qf", "target_qf_twin_encoder", "target_qf_twin"]


class VanillaSACModule(SACModule):
    """Defender SAC without the Boids prior: state is s_AT and teammates, action is a_DRL."""

    def build_encoder(self, hidden: int, action_dim: int) -> nn.Module:
        return DefenderEncoder(hidden, use_boids=False, action_dim=action_dim)


class AttackerSACModule(SACModule):
    """Attacker SAC on the attacker's row (the privileged a_APF entries are ignored)."""

    def build_encoder(self, hidden: int, action_dim: int) -> nn.Module:
        return AttackerEncoder(hidden, action_dim=action_dim)
