"""Start a learned defender at its Boids prior: behaviour-clone a_DRL before SAC starts.

ARBoids executes theta a_DRL + (1 - theta) a_Boids. With a random a_DRL every theta > 0 mixes
noise into the prior, so the paper's head start (Boids-level play at step 0) holds only while
theta stays near 0, and theta = 0 absorbs: a_DRL then no longer changes what is executed and
stops learning anything useful (docs/results.md). Cloned so that a_DRL ~ a_Boids, ARBoids
plays Boids at *any* theta, and theta can move without cost until the residual is better.
RP executes clip(a_DRL + a_Boids): its clone target is a_DRL = 0, the same start.

The states are the ones the prior visits: defender observations of Boids-vs-APF episodes on
the training env (agility at the start of the curriculum). The loss is the mean squared error
between the deterministic a_DRL (tanh of the Gaussian's mean) and the target; only the
actor's trunk and mean head learn. The log-std head, the critics and theta's adapter are
left as they are.
"""

from __future__ import annotations

import numpy as np
import torch
from ray.rllib.core.rl_module.rl_module import RLModule

from arboids.envs.config import EnvConfig
from arboids.envs.rollout import play
from arboids.envs.scripted import ScriptedController

from .config import PriorSettings


def prior_states(env: EnvConfig, episodes: int, seed: int) -> np.ndarray:
    """Every defender observation of `episodes` Boids-vs-APF episodes, (rows, obs_dim)."""
    seen: list[np.ndarray] = []
    play(env, ScriptedController("boids"), ScriptedController("apf"), episodes, seed, batch=episodes,
         on_observation=lambda obs: seen.append(obs.defender.reshape(-1, obs.defender.shape[-1])))
    return np.concatenate(seen)


def deterministic_a_drl(module: RLModule, obs: torch.Tensor) -> torch.Tensor:
    """The stored a_DRL of the module's inference pass (tanh of the mean), with gradients: the
    Gaussian's sample, which the module's `prior_sample` says how to set for the prior."""
    stored, _ = module.policy(obs, sample=False, explore=False)
    return stored[..., :2]


def clone_prior(module: RLModule, env: EnvConfig, settings: PriorSettings,
                seed: int) -> dict[str, float]:
    """Fit a_DRL of `module` (in place) to the prior action; returns the fit on held-out states.

    Returns {"train_mse", "held_out_mse", "held_out_max_error"} (action units, in [-1, 1]).
    """
    states = torch.from_numpy(prior_states(env, settings.clone_episodes, seed))
    held_out = torch.from_numpy(prior_states(env, max(1, settings.clone_episodes // 4), seed + 1))
    # The deterministic a_DRL reaches only the trunk and the mean head: the other actor
    # parameters (log-std, theta's adapter) get no gradient, and Adam leaves them as they are.
    optimizer = torch.optim.Adam([*module.pi_encoder.parameters(), *module.pi.parameters()],
                                 lr=settings.clone_lr)
    generator = torch.Generator().manual_seed(seed)
    loss = torch.tensor(float("nan"))
    for _ in range(settings.clone_steps):
        rows = states[torch.randint(0, len(states), (settings.clone_batch,), generator=generator)]
        target = module.prior_sample(rows, settings.clone_limit)
        loss = (deterministic_a_drl(module, rows) - target).pow(2).mean()
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
    with torch.no_grad():
        error = (deterministic_a_drl(module, held_out)
                 - module.prior_sample(held_out, settings.clone_limit))
    return {"train_mse": float(loss.detach()), "held_out_mse": float(error.pow(2).mean()),
            "held_out_max_error": float(error.abs().max())}
