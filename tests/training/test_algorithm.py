"""The RLlib pipeline: what reaches the env, what is replayed, what learns, what resumes."""

import numpy as np
import pytest
import torch
from ray.rllib.core.columns import Columns

from arboids.training.algorithm import build_algorithm, build_config
from arboids.training.config import TrainConfig
from arboids.training.env import DefenseMultiAgentEnv
from arboids.training.replay import transitions

TINY = {"total_steps": 4000, "model": {"hidden": 16},
        "sac": {"batch_size": 16, "warmup_steps": 40, "buffer_size": 5000},
        "runners": {"rollout_fragment_length": 20, "steps_per_iteration": 200}}


def tiny(**overrides) -> TrainConfig:
    data = {**TINY, **overrides}
    return TrainConfig.model_validate(data)


class RecordingEnv(DefenseMultiAgentEnv):
    def step(self, action_dict):
        self.received = {aid: np.array(a) for aid, a in action_dict.items()}
        self.last_obs = getattr(self, "next_obs", None)
        out = super().step(action_dict)
        self.next_obs = out[0]
        return out

    def reset(self, **kwargs):
        out = super().reset(**kwargs)
        self.next_obs = out[0]
        return out


def weights(module) -> dict:
    return {k: v.detach().clone() for k, v in module.state_dict().items()}


def changed(before: dict, after: dict) -> bool:
    return any(not torch.equal(before[k], after[k]) for k in before)


def test_executed_blend_reaches_env_and_a_drl_theta_is_stored(ray_local):
    config = build_config(tiny()).environment(RecordingEnv, env_config=tiny().env.model_dump(mode="json"),
                                              normalize_actions=False, clip_actions=False)
    algo = config.build_algo()
    try:
        runner = algo.env_runner
        env = runner.env.envs[0].unwrapped
        for _ in range(3):
            episodes = runner.sample(num_timesteps=1, random_actions=False)
            obs = env.last_obs["defender_0"]
            stored = episodes[0].agent_episodes["defender_0"].get_actions(-1)
            assert stored.shape == (3,) and 0 <= stored[2] <= 1
            blend = stored[2] * stored[:2] + (1 - stored[2]) * obs[12:14]
            np.testing.assert_allclose(env.received["defender_0"], blend, rtol=1e-5, atol=1e-6)
    finally:
        algo.stop()


def test_training_updates_the_defender_not_the_frozen_attacker(ray_local):
    algo = build_algorithm(tiny(), attacker="attacker_sac")
    try:
        defender, attacker = algo.learner_module("defender"), algo.learner_module("attacker")
        d0, a0 = weights(defender), weights(attacker)
        runner_d0 = weights(algo.env_runner.module["defender"])
        algo.train()
        assert algo.updates > 0 and set(algo.replays) == {"defender"}
        assert len(algo.replays["defender"]) == 3 * algo.env_steps  # every defender's transition
        assert changed(d0, weights(defender))
        assert not changed(a0, weights(attacker))
        assert changed(runner_d0, weights(algo.env_runner.module["defender"]))  # weights synced
        stored = algo.replays["defender"].data[Columns.ACTIONS][:len(algo.replays["defender"])]
        assert stored.shape[1] == 3 and (stored[:, 2] >= 0).all() and (stored[:, 2] <= 1).all()
    finally:
        algo.stop()


def test_apf_side_has_no_weights_and_is_never_replayed(ray_local):
    algo = build_algorithm(tiny())
    try:
        algo.train()
        assert list(algo.learner_module("attacker").parameters()) == []
        assert "attacker" not in algo.replays
        assert algo.learner_group._learner.get_optimizers_for_module("attacker") == []
    finally:
        algo.stop()


@pytest.mark.parametrize("bootstrap", [True, False])
def test_time_limit_is_bootstrapped_only_when_configured(ray_local, bootstrap):
    cfg = tiny(env={"horizon_s": 1.0}, sac={**TINY["sac"], "bootstrap_truncation": bootstrap})
    algo = build_algorithm(cfg)
    try:
        episodes = algo.env_runner.sample(num_timesteps=30, random_actions=False)
        ends = [e for e in episodes if e.is_done]
        timeouts = [e for e in ends if e.agent_episodes["defender_0"].get_infos(-1)["outcome"] == "timeout"]
        assert timeouts, "a 5-step horizon must time out"
        flags = transitions(timeouts, "defender", bootstrap)[Columns.TERMINATEDS]
        assert flags.sum() == (0 if bootstrap else 3 * len(timeouts))
    finally:
        algo.stop()


def test_resumed_algorithm_continues_steps_buffer_weights_and_curriculum(ray_local, tmp_path):
    cfg = tiny(total_steps=400)
    first = build_algorithm(cfg)
    try:
        first.train()
        first.save_to_path(tmp_path / "ckpt")
        steps, updates = first.env_steps, first.updates
        replay = first.replays["defender"].get_state()
        module = weights(first.learner_module("defender"))
        sample = first.replays["defender"].sample(8)
    finally:
        first.stop()
    second = build_algorithm(cfg)
    try:
        second.restore_from_path(tmp_path / "ckpt")
        assert (second.env_steps, second.updates) == (steps, updates)
        assert not changed(module, weights(second.learner_module("defender")))
        assert not changed({k: v for k, v in module.items() if not k.startswith(("qf", "target"))},
                           weights(second.env_runner.module["defender"]))
        restored = second.replays["defender"]
        assert len(restored) == replay["size"] and restored.cursor == replay["cursor"]
        again = restored.sample(8)  # same contents and the same sampler state
        for key, value in sample.items():
            np.testing.assert_array_equal(again[key], value)
        second.training_step()  # pushes the curriculum stage of the restored step count
        env = second.env_runner.env.envs[0].unwrapped
        assert env.cfg.agility_range == cfg.agility_range(steps) == (2.0, 3.0)  # stage 3 of 4
        assert second.env_steps > steps and second.updates > updates
    finally:
        second.stop()


def test_set_module_weights_reaches_learner_and_env_runner(ray_local):
    from arboids.policies.kinds import module_spec

    from arboids.training.algorithm import set_module_weights

    algo = build_algorithm(tiny(), attacker="attacker_sac")
    try:
        source = module_spec("attacker_sac", {"hidden": 16}).build()
        set_module_weights(algo, "attacker", source.state_dict())
        runner = algo.env_runner.module["attacker"]
        assert not hasattr(runner, "qf")  # env runners hold inference-only copies
        for module in (algo.learner_module("attacker"), runner):
            for key, value in module.state_dict().items():
                if not key.startswith("target_"):
                    assert torch.equal(value, source.state_dict()[key])
    finally:
        algo.stop()


def test_one_backward_pass_gives_the_stock_learners_gradients(ray_local):
    from ray.rllib.algorithms.sac.torch.sac_torch_learner import SACTorchLearner

    algo = build_algorithm(tiny())
    try:
        algo.train()
        learner = algo.learner_group._learner
        sample = algo.replays["defender"].sample(16)
        batch = {"defender": {**{k: torch.as_tensor(v) for k, v in sample.items()},
                              "weights": torch.ones(16), "n_step": torch.ones(16)}}
        losses = learner.compute_losses(fwd_out=learner.module.forward_train(batch), batch=batch)
        stock = {k: g.clone() for k, g in SACTorchLearner.compute_gradients(learner, losses).items()}
        ours = learner.compute_gradients(losses)  # same graph (the stock passes retain it)
        assert set(ours) == set(stock) == set(learner._params)  # every trained parameter, log-alpha too
        for key, grad in stock.items():
            torch.testing.assert_close(ours[key], grad)
        assert any(grad.abs().sum() > 0 for grad in ours.values())
    finally:
        algo.stop()


def test_theta_adapter_waits_for_its_delay_then_learns_at_its_own_rate(ray_local):
    algo = build_algorithm(tiny(sac={**TINY["sac"], "theta_lr": 3e-5, "theta_delay_steps": 300}))
    try:
        learner = algo.learner_group._learner
        optimizers = dict(learner.get_optimizers_for_module("defender"))
        module = algo.learner_module("defender")
        theta_ids = {id(p) for p in module.theta_parameters()}
        assert {id(p) for p in optimizers["theta"].param_groups[0]["params"]} == theta_ids
        assert not theta_ids & {id(p) for p in optimizers["policy"].param_groups[0]["params"]}

        def adapter():
            return [p.detach().clone() for p in module.theta_parameters()]

        start, actor_start = adapter(), weights(module.pi.gaussian)
        algo.train()  # 200 env steps, under the delay: the actor learns, the adapter waits
        assert algo.updates > 0 and algo.env_steps < 300
        assert changed(actor_start, weights(module.pi.gaussian))
        assert all(torch.equal(a, b) for a, b in zip(start, adapter()))
        assert optimizers["theta"].param_groups[0]["lr"] == 0.0
        while algo.env_steps < 600:
            algo.train()
        assert optimizers["theta"].param_groups[0]["lr"] == pytest.approx(3e-5)
        assert optimizers["policy"].param_groups[0]["lr"] == pytest.approx(TrainConfig().sac.actor_lr)
        assert not all(torch.equal(a, b) for a, b in zip(start, adapter()))
    finally:
        algo.stop()


def test_without_theta_settings_the_adapter_learns_with_the_actor(ray_local):
    algo = build_algorithm(tiny())
    try:
        optimizers = dict(algo.learner_group._learner.get_optimizers_for_module("defender"))
        assert set(optimizers) == {"qf", "qf_twin", "policy", "alpha"}
        policy_ids = {id(p) for p in optimizers["policy"].param_groups[0]["params"]}
        assert {id(p) for p in algo.learner_module("defender").theta_parameters()} <= policy_ids
    finally:
        algo.stop()
