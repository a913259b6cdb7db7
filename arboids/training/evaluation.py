"""Periodic evaluation: deterministic actions, fixed seed, fixed L_agi, against APF.

Runs on the batched simulator core (`arboids.envs.rollout.play`), separately from the
training episodes, so it neither consumes nor perturbs the env runners' episodes.
"""

from __future__ import annotations

from ray.rllib.core.rl_module.rl_module import RLModule

from arboids.envs.config import EnvConfig
from arboids.envs.rollout import count_outcomes, play
from arboids.envs.scripted import ScriptedController
from arboids.policies.snapshot import ModuleController

from .config import EvalSettings


def evaluate(module: RLModule, env: EnvConfig, settings: EvalSettings) -> dict:
    """Success rate, outcome counts and mean theta of `settings.episodes` episodes."""
    cfg = env.model_copy(update={"agility": settings.agility})
    controller = ModuleController(module)
    codes = play(cfg, controller, ScriptedController("apf"), settings.episodes, settings.seed,
                 batch=settings.episodes)
    return {**count_outcomes(codes).as_dict(), "mean_theta": controller.mean_theta}
