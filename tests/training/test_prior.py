"""The Boids-prior start: a cloned a_DRL plays the prior, and the engine starts from it."""

import numpy as np
import pytest
import torch
from arboids.envs.config import EnvConfig
from arboids.envs.observations import A_BOIDS
from arboids.policies.kinds import module_spec
from pydantic import ValidationError

from arboids.training.algorithm import build_algorithm
from arboids.training.config import PriorSettings, TrainConfig
from arboids.training.prior import clone_prior, deterministic_a_drl, prior_states

CLONE = PriorSettings(clone_steps=400, clone_episodes=8)


@pytest.mark.parametrize("kind, target", [("arboids", "a_boids"), ("rp", "zero")])
def test_a_cloned_a_drl_matches_the_prior_on_states_it_has_not_seen(kind, target):
    torch.manual_seed(0)
    module = module_spec(kind, {"hidden": 32}).build()
    states = torch.from_numpy(prior_states(EnvConfig(), 4, seed=99))
    expected = states[:, A_BOIDS] if target == "a_boids" else torch.zeros(len(states), 2)
    with torch.no_grad():
        before = (deterministic_a_drl(module, states) - expected).abs().mean()
    fit = clone_prior(module, kind, EnvConfig(), CLONE, seed=0)
    with torch.no_grad():
        after = (deterministic_a_drl(module, states) - expected).abs().mean()
    assert after < 0.05 and after < before / 3 and fit["held_out_mse"] < 0.01


def test_the_engine_starts_a_fresh_learner_at_its_prior_everywhere(ray_local):
    cfg = TrainConfig.model_validate({
        "total_steps": 1000, "model": {"hidden": 32, "theta_init": 0.5},
        "prior": CLONE.model_dump(), "runners": {"envs_per_runner": 8}})
    algo = build_algorithm(cfg, env=cfg.env, side="defender", total_steps=1000,
                           opponents=[{"name": "apf", "kind": "apf", "path": None}])
    try:
        assert algo.prior_fit == {}  # built, not started: a restore would overwrite a clone
        algo.start_at_prior()
        assert algo.prior_fit["held_out_mse"] < 0.01
        states = torch.from_numpy(prior_states(EnvConfig(), 2, seed=7))
        for module in (algo.learner_module(), algo.env_runner.module["defender"]):
            with torch.no_grad():
                error = deterministic_a_drl(module, states) - states[:, A_BOIDS]
            assert error.abs().mean() < 0.08  # any theta now executes ~ the Boids action
    finally:
        algo.stop()


def test_vanilla_sac_has_no_prior_to_clone():
    with pytest.raises(ValidationError, match="no Boids prior"):
        TrainConfig.model_validate({"defender": "sac", "prior": {"clone_steps": 10}})
    assert np.isclose(TrainConfig().prior.clone_steps, 0)  # off unless asked for (paper: random)
