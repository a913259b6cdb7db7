"""The Boids-prior start: a cloned a_DRL plays the prior, and the engine starts from it."""

import numpy as np
import pytest
import torch
from arboids.envs.config import EnvConfig
from arboids.envs.observations import A_BOIDS
from arboids.policies.kinds import module_spec
from pydantic import ValidationError
from ray.rllib.core.columns import Columns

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
    fit = clone_prior(module, EnvConfig(), CLONE, seed=0)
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


def test_the_anchor_fades_linearly_and_needs_a_prior():
    anchor = PriorSettings(anchor_weight=2.0, anchor_steps=1000)
    assert [anchor.anchor_at(s) for s in (0, 250, 1000, 5000)] == [2.0, 1.5, 0.0, 0.0]
    assert PriorSettings(anchor_weight=2.0).anchor_at(10**9) == 2.0  # no anchor_steps: constant
    with pytest.raises(ValidationError, match="no Boids"):
        TrainConfig.model_validate({"defender": "sac", "prior": {"anchor_weight": 1.0}})


def test_the_anchor_adds_its_term_to_the_actor_loss_only(ray_local):
    """Actor loss with the anchor = SAC's actor loss + w(t) mean|Q| |a_DRL - a_Boids|^2, and
    its gradient reaches the actor alone."""
    cfg = TrainConfig.model_validate({
        "total_steps": 4000, "model": {"hidden": 16, "theta_init": 0.5},
        "prior": {"anchor_weight": 2.0, "anchor_steps": 1000},
        "sac": {"batch_size": 16, "warmup_steps": 40, "buffer_size": 5000},
        "runners": {"envs_per_runner": 8, "steps_per_iteration": 200}})
    algo = build_algorithm(cfg, env=cfg.env, side="defender", total_steps=4000,
                           opponents=[{"name": "apf", "kind": "apf", "path": None}])
    try:
        algo.train()
        learner = algo.learner_group._learner
        module = learner.module["defender"]
        batch = {"defender": {k: torch.as_tensor(v) for k, v in algo.replay.sample(16).items()}}

        def losses_at(env_steps: int):
            learner._env_steps = env_steps
            torch.manual_seed(3)  # the same resampled actions in every pass
            fwd = learner.module.forward_train(batch)
            return fwd["defender"], learner.compute_losses(fwd_out=fwd, batch=batch)["defender"]

        fwd, anchored = losses_at(250)  # weight 1.5
        _, plain = losses_at(1000)  # weight 0
        obs = batch["defender"][Columns.OBS]
        distance = (deterministic_a_drl(module, obs) - obs[:, A_BOIDS]).pow(2).sum(-1).mean()
        expected = 1.5 * fwd["q_curr"].detach().abs().mean() * distance
        torch.testing.assert_close(anchored - plain, expected)
        assert expected > 0
        critic = module.critic_parameters()
        assert all(g is None or not g.abs().sum() for g in torch.autograd.grad(
            anchored - plain, critic, allow_unused=True))
    finally:
        algo.stop()
