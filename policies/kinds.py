"""The policy kinds: the learned ones with their module classes and RLModule specs, beside the
scripted ones of `arboids.envs.scripted` (Boids, APF and the attacker zoo).

    kind           side       module             stored action
    arboids        defender   ARBoidsModule      (a_DRL, theta)  Box(3)
    rp             defender   ResidualModule     a_DRL           Box(2)
    sac            defender   VanillaSACModule   a_DRL           Box(2)
    attacker_sac   attacker   AttackerSACModule  a               Box(2)
    (scripted)     either     none               their function of the observation

Specs carry explicit spaces, so a module that no mapping function returns at first can still
be built. The observation space only fixes the team size a spec is *built* for: every module
acts on any n (teammates are averaged).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from arboids.envs.observations import ATTACKER_OBS_DIM, defender_obs_dim
from arboids.envs.scripted import SCRIPTED
from ray.rllib.core.rl_module.rl_module import RLModule, RLModuleSpec

from .arboids import ARBoidsModule
from .residual import ResidualModule
from .sac import AttackerSACModule, VanillaSACModule

MODULES: dict[str, type[RLModule]] = {
    "arboids": ARBoidsModule,
    "rp": ResidualModule,
    "sac": VanillaSACModule,
    "attacker_sac": AttackerSACModule,
}
SIDES = {"arboids": "defender", "rp": "defender", "sac": "defender", "attacker_sac": "attacker",
         **{kind: policy.side for kind, policy in SCRIPTED.items()}}
ROLES = ("defender", "attacker")  # the two sides of the game


def other_side(side: str) -> str:
    """The side that plays against `side`."""
    return "attacker" if side == "defender" else "defender"


def check_kind(kind: str) -> str:
    """`kind` if it is a learned kind (one with a module and snapshots)."""
    if kind not in MODULES:
        what = "scripted and has no module" if kind in SCRIPTED else "unknown"
        raise ValueError(f"policy kind {kind!r} is {what}; learned kinds: {sorted(MODULES)}")
    return kind


def observation_space(side: str, n_defenders: int) -> gym.spaces.Box:
    dim = defender_obs_dim(n_defenders) if side == "defender" else ATTACKER_OBS_DIM
    return gym.spaces.Box(-np.inf, np.inf, (dim,), np.float32)


def module_spec(kind: str, model_config: dict | None = None, n_defenders: int = 3,
                inference_only: bool | None = None) -> RLModuleSpec:
    """None lets RLlib choose (inference-only copies on env runners, full ones on learners)."""
    module_class = MODULES[check_kind(kind)]
    return RLModuleSpec(
        module_class=module_class,
        observation_space=observation_space(SIDES[kind], n_defenders),
        action_space=module_class.stored_action_space,
        model_config=dict(model_config or {}),
        inference_only=inference_only,
    )
