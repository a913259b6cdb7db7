"""The SAC RLModule every learned policy builds on, plus vanilla SAC and the attacker's SAC.

A module has an actor (`pi_encoder` -> `pi`) and twin critics held as one stacked network
(`qf_encoder` -> `qf`, every layer carrying both critics' weights: `networks.StackedLinear`),
and it produces exactly the forward-train outputs RLlib's `SACTorchLearner` continuous loss
reads (`qf_preds`, `qf_twin_preds`, `q_curr`, `q_target_next`, `logp_resampled`,
`logp_next_resampled`). The learner's optimizers are built from these attributes
(`arboids.training.algorithm.LeagueSACLearner`).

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
from ray.rllib.core.rl_module.rl_module import RLModule
from ray.rllib.core.rl_module.torch.torch_rl_module import TorchRLModule
from torch import nn

from .networks import AttackerEncoder, DefenderEncoder, SquashedGaussian, StackedLinear, constant_weights

DEFAULT_MODEL_CONFIG: dict[str, Any] = {
    "hidden": 512,  # H of SPEC section 6 (release size)
    "log_std_min": -20.0,
    "log_std_max": 2.0,
    "theta_noise": 0.1,  # ARBoids: std of the exploration noise on theta
    "theta_init": 0.1,  # ARBoids: theta of the untrained adapter (bias), near the Boids prior
    "theta_min": 0.0,  # ARBoids: lower bound of theta (0: the paper's [0, 1])
    "theta_detached": False,  # ARBoids: theta's gradient reaches the adapter only, not the trunk
    "critic_action": "stored",  # ARBoids: what the critics score, "stored" or "executed"
    "a_drl": "direct",  # ARBoids: a_DRL is the Gaussian's sample, or a_Boids plus it ("residual")
    "critic_layer_norm": False,  # LayerNorm in the critics' trunk (not the paper's)
}

THRUST_SPACE = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
CRITICS = ("qf_encoder", "qf")  # the twin critics' encoder and head, both stacked
# Optional batch keys of the critics' helpers: what an update has already computed.
FEATURES = "features"  # the scaled observation (`networks`)
NEXT_FEATURES = "next_features"  # the scaled next observation
OBSERVED = "observed"  # the twin critics' embedding of the observation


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
            action_dim = self.critic_action_dim()
            self.qf_encoder = self.build_encoder(hidden, action_dim, copies=2,
                                                 layer_norm=self.settings["critic_layer_norm"])
            self.qf = StackedLinear(hidden, 1, copies=2)
        self.uniform_exploration = False

    # ---- what subclasses vary ---------------------------------------------------------------
    def build_encoder(self, hidden: int, action_dim: int, **options) -> nn.Module:
        """The actor's encoder (action_dim 0), or the twin critics' (options: copies=2 and
        layer_norm), passed on to `networks.DefenderEncoder` or `networks.AttackerEncoder`."""
        raise NotImplementedError

    def build_head(self, hidden: int) -> nn.Module:
        return SquashedGaussian(hidden, self.settings["log_std_min"], self.settings["log_std_max"])

    def features(self, obs: torch.Tensor):
        """The scaled inputs every encoder of this module reads (`networks`)."""
        return self.pi_encoder.features(obs)

    def policy(self, obs: torch.Tensor, sample: bool, explore: bool, features=None,
               noise: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """(stored action, log-probability of its a_DRL part); `features` of obs if known, and
        `noise` the Gaussian's draw if already drawn (`gaussian().noise`)."""
        features = self.pi_encoder(self.features(obs) if features is None else features)
        return self.pi(features, sample, noise)

    def gaussian(self) -> SquashedGaussian:
        """The actor's squashed Gaussian over a_DRL."""
        return self.pi

    def env_action(self, obs: torch.Tensor, stored: torch.Tensor) -> torch.Tensor:
        """The executed thrust command for a stored action."""
        return stored

    def critic_action(self, obs: torch.Tensor, stored: torch.Tensor) -> torch.Tensor:
        """The action the critics score: the stored one (ARBoids may choose otherwise)."""
        return stored

    def critic_action_dim(self) -> int:
        return self.stored_action_space.shape[0]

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

    def forward_train(self, batch: dict, **kwargs) -> dict:
        # RLlib's torch module calls `self.train()` on every call: a walk over every submodule,
        # ~0.5 ms of a ~10 ms update here. No layer of ours acts differently in train mode, so
        # the mode is set only when it is not set yet.
        if not self.training:
            self.train()
        # A plain dict: RLlib's SampleBatch records the keys read, and a compiled forward pass
        # (`runners.compile`) would guard on that record and compile again on every change.
        return RLModule.forward_train(self, dict(batch), **kwargs)

    def _forward_train(self, batch: dict, **kwargs) -> dict:
        return self.training_outputs(batch, self.training_inputs(batch))

    def training_noise(self, batch: dict) -> tuple[torch.Tensor, torch.Tensor]:
        """The Gaussian's draws of one update, at the observations and at the next observations,
        in this order: drawn apart from the rest, so that a compiled update (whose graph holds
        no draws) draws what the eager one draws."""
        gaussian = self.gaussian()
        return gaussian.noise(batch[Columns.OBS]), gaussian.noise(batch[Columns.NEXT_OBS])

    def training_inputs(self, batch: dict, noise: tuple[torch.Tensor, torch.Tensor] | None = None) -> dict:
        """What one update reads besides the batch, made first: the Gaussian's draws
        (`training_noise`, drawn here if None) and both observations' scaled features."""
        obs, next_obs = batch[Columns.OBS], batch[Columns.NEXT_OBS]
        noise, next_noise = self.training_noise(batch) if noise is None else noise
        return {"noise": noise, "next_noise": next_noise,
                FEATURES: self.features(obs), NEXT_FEATURES: self.features(next_obs)}

    def training_outputs(self, batch: dict, inputs: dict) -> dict:
        """What SAC's losses read (`forward_train`'s outputs), from `training_inputs`: both
        critics' values of the stored actions; the target critics' value of an action sampled
        at the next observations, and its log-probability; an action sampled at the
        observations, its log-probability and the critics' (smaller) value of it."""
        obs, next_obs = batch[Columns.OBS], batch[Columns.NEXT_OBS]
        observed = self.qf_encoder.observe(inputs[FEATURES])  # computed once, read twice
        values = self.qf(self.qf_encoder.decide(observed, self.critic_action(obs, batch[Columns.ACTIONS])))
        out = dict(zip((QF_PREDS, QF_TWIN_PREDS), values.squeeze(-1)))
        with torch.no_grad():  # the critics' target
            action, out["logp_next_resampled"] = self.policy(
                next_obs, sample=True, explore=False, features=inputs[NEXT_FEATURES],
                noise=inputs["next_noise"])
            out["q_target_next"] = self.forward_target({
                Columns.OBS: next_obs, Columns.ACTIONS: self.critic_action(next_obs, action),
                FEATURES: inputs[NEXT_FEATURES]})
        action, out["logp_resampled"] = self.policy(obs, sample=True, explore=False,
                                                    features=inputs[FEATURES], noise=inputs["noise"])
        # The actor's loss needs dQ/d(action) but must not move the critics, so their weights
        # are constants here (`networks.constant_weights`) and their embedding is data.
        with constant_weights():
            out["q_curr"] = self.compute_q_values({Columns.OBS: obs,
                                                   Columns.ACTIONS: self.critic_action(obs, action),
                                                   OBSERVED: observed.detach()})
        return out

    # ---- critics and target networks --------------------------------------------------------
    def _min_q(self, encoder: nn.Module, head: nn.Module, batch: dict) -> torch.Tensor:
        """The smaller of the twin critics' values; reuses what `batch` already holds of the
        observation's embedding (OBSERVED) or scaling (FEATURES)."""
        if OBSERVED in batch:
            observed = batch[OBSERVED]
        else:
            features = batch[FEATURES] if FEATURES in batch else self.features(batch[Columns.OBS])
            observed = encoder.observe(features)
        return head(encoder.decide(observed, batch[Columns.ACTIONS])).squeeze(-1).min(0).values

    def critic_parameters(self) -> list[nn.Parameter]:
        return [*self.qf_encoder.parameters(), *self.qf.parameters()]

    def compute_q_values(self, batch: dict) -> torch.Tensor:
        return self._min_q(self.qf_encoder, self.qf, batch)

    def make_target_networks(self):
        for name in CRITICS:
            setattr(self, f"target_{name}", make_target_network(getattr(self, name)))

    def get_target_network_pairs(self):
        return [(getattr(self, name), getattr(self, f"target_{name}")) for name in CRITICS]

    def forward_target(self, batch: dict) -> torch.Tensor:
        return self._min_q(self.target_qf_encoder, self.target_qf, batch)

    def get_non_inference_attributes(self) -> list[str]:
        return [*CRITICS, *(f"target_{name}" for name in CRITICS)]


class VanillaSACModule(SACModule):
    """Defender SAC without the Boids prior: state is s_AT and teammates, action is a_DRL."""

    def build_encoder(self, hidden: int, action_dim: int, **options) -> nn.Module:
        return DefenderEncoder(hidden, use_boids=False, action_dim=action_dim, **options)


class AttackerSACModule(SACModule):
    """Attacker SAC on the attacker's row (the privileged a_APF entries are ignored)."""

    def build_encoder(self, hidden: int, action_dim: int, **options) -> nn.Module:
        return AttackerEncoder(hidden, action_dim=action_dim, **options)
