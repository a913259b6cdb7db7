"""The training engine: what learns, what is replayed, what resumes, where the learner runs."""

import numpy as np
import pytest
import torch
from arboids.envs.config import EnvConfig
from arboids.policies.kinds import module_spec
from arboids.policies.snapshot import save_snapshot
from ray.rllib.core.columns import Columns
from ray.rllib.core.learner.utils import update_target_network
from ray.rllib.policy.sample_batch import MultiAgentBatch, SampleBatch
from ray.rllib.utils.metrics import NUM_ENV_STEPS_SAMPLED_LIFETIME

from arboids.training.algorithm import build_algorithm, build_config, learner_device
from arboids.training.config import TrainConfig

TINY = {"total_steps": 4000, "model": {"hidden": 16},
        "sac": {"batch_size": 16, "warmup_steps": 40, "buffer_size": 5000},
        "runners": {"envs_per_runner": 8, "steps_per_iteration": 200}}
APF = [{"name": "apf", "kind": "apf", "path": None}]


def tiny(compiled: bool = False, **overrides) -> TrainConfig:
    """TINY with `overrides`; `compiled` also turns on `runners.compile` with the prior's anchor
    and theta's own optimizer. Every compiled case builds that one graph, the one with the most
    in play, so that a cold compile cache pays for one compile rather than one per test."""
    cfg = {**TINY, **overrides}
    if compiled:
        cfg |= {"sac": {**cfg["sac"], "theta_lr": 3e-5},
                "prior": {**cfg.get("prior", {}), "anchor_weight": 0.5},
                "runners": {**cfg["runners"], "compile": True}}
    return TrainConfig.model_validate(cfg)


def engine(cfg: TrainConfig, side="defender", opponents=APF, **plan):
    return build_algorithm(cfg, env=cfg.env, side=side, total_steps=cfg.total_steps,
                           opponents=opponents, **plan)


def weights(module) -> dict:
    return {k: v.detach().clone() for k, v in module.state_dict().items()}


def changed(before: dict, after: dict) -> bool:
    return any(not torch.equal(before[k], after[k]) for k in before)


def test_training_updates_the_learner_and_syncs_the_env_runner(ray_local, tmp_path):
    frozen = module_spec("attacker_sac", {"hidden": 16}, 3).build()
    path = save_snapshot(frozen, "attacker_sac", {"hidden": 16}, tmp_path / "frozen")
    before_frozen = weights(frozen)
    algo = engine(tiny(), opponents=[{"name": "frozen", "kind": "attacker_sac", "path": str(path)}])
    try:
        learner, runner = algo.learner_module(), algo.env_runner.module["defender"]
        d0, r0 = weights(learner), weights(runner)
        algo.train()
        assert algo.updates > 0 and algo.env_steps >= 200
        assert len(algo.replay) == 3 * algo.env_steps  # every defender's transition
        assert changed(d0, weights(learner)) and changed(r0, weights(runner))
        assert not hasattr(runner, "qf")  # the env runner holds an inference-only copy
        for key, value in runner.state_dict().items():
            assert torch.equal(value, learner.state_dict()[key]), key
        played = algo.env_runner.opponents._controllers["frozen"].module
        assert not changed(before_frozen, {k: v for k, v in weights(played).items()})
        assert list(algo.learner_group._learner.module.keys()) == ["defender"]
        stored = algo.replay.data[Columns.ACTIONS][:len(algo.replay)]
        assert stored.shape[1] == 3 and (stored[:, 2] >= 0).all() and (stored[:, 2] <= 1).all()
    finally:
        algo.stop()


@pytest.mark.parametrize("bootstrap", [True, False])
def test_time_limit_is_bootstrapped_only_when_configured(ray_local, bootstrap):
    cfg = tiny(env={"horizon_s": 1.0}, sac={**TINY["sac"], "bootstrap_truncation": bootstrap,
                                            "warmup_steps": 10_000})
    algo = engine(cfg)
    try:
        algo.train()  # 5-step episodes: they all time out or end sooner
        flags = algo.replay.data[Columns.TERMINATEDS][:len(algo.replay)]
        counts = algo.env_runner.take_outcome_counts()
        ended_early = sum(counts.values()) - counts.get("timeout", 0)
        assert counts.get("timeout", 0) > 0
        expected = 3 * (ended_early + (0 if bootstrap else counts["timeout"]))
        assert flags.sum() == expected
    finally:
        algo.stop()


@pytest.mark.parametrize("learner", ["eager", "compiled", "two learners"])
def test_resume_is_exact(ray_local, compile_cache, tmp_path, learner):
    """A restored algorithm continues as the original did: same samples, same weights, same
    averaged weights (`sac.eval_polyak`); with the compiled learner, and with two learners
    (whose draws are seeded from the update count the checkpoint holds), too."""
    learners = 2 if learner == "two learners" else 1
    cfg = tiny(learner == "compiled", total_steps=2000, sac={**TINY["sac"], "eval_polyak": 0.5},
               runners={**TINY["runners"], "learners": learners})
    first = engine(cfg)
    try:
        first.train()
        first.save_to_path(tmp_path / "ckpt")
        steps, saved_average = first.env_steps, weights(first.policy_module())
        first.train()
        expected_weights = weights(first.learner_module())
        expected_average = weights(first.policy_module())
        expected_rows = {k: v[:len(first.replay)].copy() for k, v in first.replay.data.items()}
        expected = (first.env_steps, first.updates)
    finally:
        first.stop()
    assert changed(expected_weights, expected_average)
    second = engine(cfg)
    try:
        second.restore_from_path(tmp_path / "ckpt")
        assert second.env_steps == steps
        assert not changed(saved_average, weights(second.policy_module()))
        second.train()
        assert (second.env_steps, second.updates) == expected
        for key, value in expected_rows.items():
            np.testing.assert_array_equal(second.replay.data[key][:len(second.replay)], value)
        assert not changed(expected_weights, weights(second.learner_module()))
        assert not changed(expected_average, weights(second.policy_module()))
    finally:
        second.stop()


def test_two_learners_share_each_batch_and_take_the_same_averaged_step(ray_local):
    """With `runners.learners: 2`, each learner differentiates its own half of every SAC
    batch. Only the averaged gradient keeps them alike: each learner ends with the same
    weights (and differs from where it started), and this process's copy mirrors them."""
    cfg = tiny(runners={**TINY["runners"], "learners": 2})
    algo = engine(cfg)
    try:
        start = weights(algo.learner_module())
        algo.train()
        assert algo.updates > 0
        states = [result.get() for result in algo.learner_group.foreach_learner(
            lambda learner: {key: value.detach().clone() for key, value
                             in learner.module["defender"].state_dict().items()})]
        calls = [result.get() for result in algo.learner_group.foreach_learner(
            lambda learner: learner._update_calls)]
        assert len(states) == 2 and calls[0] == calls[1] > 0
        assert not changed(states[0], states[1])
        assert changed(start, states[0])
        assert not changed(states[0], weights(algo.learner_module()))
        runner = algo.env_runner.module["defender"]
        for key, value in runner.state_dict().items():
            assert torch.equal(value, states[0][key]), key
    finally:
        algo.stop()


def test_the_curriculum_follows_the_learners_steps(ray_local):
    cfg = tiny(total_steps=800)
    algo = engine(cfg)
    try:
        assert algo.agility_range() == (1.5, 2.5)
        while algo.env_steps < 600:
            algo.train()
        algo.training_step()  # pushes the range of the current stage to the env runner
        assert algo.agility_range() == cfg.agility_range(algo.env_steps) == (2.25, 3.25)
        assert algo.env_runner.env_cfg.agility_range == (2.25, 3.25)
    finally:
        algo.stop()


def test_the_learner_runs_where_runners_device_says():
    assert learner_device("auto", cuda_available=False) == "cpu"
    assert learner_device("auto", cuda_available=True) == "cuda"
    assert learner_device("cpu", cuda_available=True) == "cpu"
    with pytest.raises(ValueError, match="no GPU"):
        learner_device("cuda", cuda_available=False)
    cfg = tiny(runners={**TINY["runners"], "device": "cpu"})
    config = build_config(cfg, env=EnvConfig(), side="defender", total_steps=10, opponents=APF)
    assert config.num_gpus_per_learner == 0
    if not torch.cuda.is_available():  # on this machine auto is the CPU path, unchanged
        auto = build_config(tiny(), env=EnvConfig(), side="defender", total_steps=10, opponents=APF)
        assert auto.num_gpus_per_learner == 0


def written_out_losses(learner, cfg, rows, out, anchor: float = 0.0):
    """SAC's three losses of the defender (critics, actor, temperature) written out from its
    training outputs `out`, plus the prior's anchor term on the actor's when `anchor` > 0."""
    from torch.nn import functional

    log_alpha = learner.curr_log_alpha["defender"]
    alpha = log_alpha.exp().detach()
    q_next = out["q_target_next"] - alpha * out["logp_next_resampled"]
    target = (rows[Columns.REWARDS] + cfg.sac.gamma * (1 - rows[Columns.TERMINATEDS]) * q_next).detach()
    critic = (functional.huber_loss(out["qf_preds"], target)
              + functional.huber_loss(out["qf_twin_preds"], target))
    actor = (alpha * out["logp_resampled"] - out["q_curr"]).mean()
    if anchor:
        actor = actor + anchor * learner.anchor_loss("defender", rows, out["q_curr"])
    temperature = -(log_alpha * (out["logp_resampled"].detach() + cfg.sac.target_entropy)).mean()
    return critic, actor, temperature


def test_one_backward_pass_gives_each_optimizer_the_gradient_of_its_own_loss(ray_local):
    """The gradient of the summed loss (`compute_loss_for_module`; one backward pass, as the
    SAC step takes it) equals each SAC loss differentiated alone with respect to its own
    parameters (critics, actor, log-alpha)."""
    cfg = tiny()
    algo = engine(cfg)
    try:
        algo.train()
        learner = algo.learner_group._learner
        module = learner.module["defender"]
        batch = {"defender": {k: torch.as_tensor(v) for k, v in algo.replay.sample(16).items()}}

        def forward():
            torch.manual_seed(3)  # the same resampled actions in both passes
            return learner.module.forward_train(batch)

        summed = learner.compute_losses(fwd_out=forward(), batch=batch)["defender"]
        trained = [param for _, optimizer in learner.get_optimizers_for_module("defender")
                   for group in optimizer.param_groups for param in group["params"]]
        ours = {id(param): grad for param, grad in zip(trained, torch.autograd.grad(
            summed, trained, allow_unused=True)) if grad is not None}

        log_alpha = learner.curr_log_alpha["defender"]
        critic, actor, temperature = written_out_losses(learner, cfg, batch["defender"],
                                                        forward()["defender"])
        actor_params = [*module.pi_encoder.parameters(), *module.pi.parameters()]
        groups = [(critic, module.critic_parameters()), (actor, actor_params), (temperature, [log_alpha])]
        assert sum(len(params) for _, params in groups) == len(ours)  # every trained parameter once
        for loss, params in groups:
            for param, grad in zip(params, torch.autograd.grad(loss, params, retain_graph=True)):
                torch.testing.assert_close(ours[id(param)], grad)
        assert all(grad.abs().sum() > 0 for grad in ours.values())
    finally:
        algo.stop()


def learner_step(algo, rows: dict):
    """SAC steps on the replay rows `rows` (one per batch_size rows), in one learner call, as
    `update_learner` hands them over."""
    batch = MultiAgentBatch({algo.side: SampleBatch({k: v.copy() for k, v in rows.items()})},
                           env_steps=len(rows[Columns.OBS]))
    algo.learner_group.update(batch=batch, minibatch_size=len(rows[Columns.OBS]), num_epochs=1,
                              shuffle_batch_per_epoch=False,
                              timesteps={NUM_ENV_STEPS_SAMPLED_LIFETIME: algo.env_steps})


def plain_sac_step(learner, cfg, rows: dict, anchor: float) -> None:
    """SAC's step on `rows` written out with stock parts: the module's forward pass, the losses
    (`written_out_losses`), each differentiated alone for its own optimizer (as RLlib's SAC
    learner does), the learner's torch Adam optimizers, and RLlib's soft target update."""
    module = learner.module["defender"]
    critic, actor, temperature = written_out_losses(learner, cfg, rows, module.forward_train(rows), anchor)
    loss_of = {"qf": critic, "policy": actor, "theta": actor, "alpha": temperature}
    optimizers = learner.get_optimizers_for_module("defender")
    for name, optimizer in optimizers:
        params = [param for group in optimizer.param_groups for param in group["params"]]
        for param, grad in zip(params, torch.autograd.grad(loss_of[name], params, retain_graph=True,
                                                           allow_unused=True)):
            param.grad = grad
    for _, optimizer in optimizers:
        optimizer.step()
        optimizer.zero_grad(set_to_none=True)
    for main, target in module.get_target_network_pairs():
        update_target_network(main_net=main, target_net=target, tau=cfg.sac.tau)


@pytest.mark.parametrize(("compiled", "anchor"), [(False, 0.0), (False, 0.5), (True, 0.5)],
                         ids=["eager-0.0", "eager-0.5", "compiled-0.5"])
def test_the_sac_step_takes_sacs_plain_steps(ray_local, compile_cache, compiled, anchor):
    """The learner's SAC step (`sac_step.SACStep`; with `runners.compile` one compiled graph)
    against SAC's step written out with stock parts (`plain_sac_step`). From the same weights
    and the same draws, three steps of each end with the same weights, targets, log-alpha and
    Adam moments, up to float rounding, with and without the prior's anchor (and theta's own
    optimizer)."""
    cfg = tiny(compiled, sac={**TINY["sac"], "warmup_steps": 10_000, "theta_lr": 3e-5},
               prior={"anchor_weight": anchor})
    algo = engine(cfg)
    try:
        algo.train()  # fills the replay; no update before the warm-up ends
        assert algo.updates == 0
        learner, module_id = algo.learner_group._learner, algo.side
        module, log_alpha = learner.module[module_id], learner.curr_log_alpha[module_id]
        optimizers = [optimizer for _, optimizer in learner.get_optimizers_for_module(module_id)]
        assert len(optimizers) == 4  # theta's own optimizer too
        start, start_alpha = weights(module), float(log_alpha.detach())
        batches = [{k: torch.as_tensor(v) for k, v in algo.replay.sample(cfg.sac.batch_size).items()}
                   for _ in range(3)]
        results = {}
        for name in ("step", "plain"):
            module.load_state_dict(start)
            with torch.no_grad():
                log_alpha.fill_(start_alpha)
            for optimizer in optimizers:
                optimizer.state.clear()
            torch.manual_seed(7)
            for batch in batches:
                if name == "step":
                    learner._uncompiled_update({module_id: batch})
                else:
                    plain_sac_step(learner, cfg, batch, anchor)
            results[name] = (weights(module), float(log_alpha.detach()),
                             [state["exp_avg"].clone() for optimizer in optimizers
                              for state in optimizer.state.values()],
                             [float(state["step"]) for optimizer in optimizers
                              for state in optimizer.state.values()])
        update = learner._steps[module_id].update
        assert hasattr(update, "_torchdynamo_orig_callable") == compiled
        (stepped, alpha, moments, steps), (plain, plain_alpha, plain_moments, plain_steps) = (
            results["step"], results["plain"])
        assert changed(start, plain) and any(k.startswith("target_") and not torch.equal(
            start[k], plain[k]) for k in start)
        # Eager, the same kernels in another order (a few float32 ulps); compiled, inductor's.
        close = {"atol": 2e-6, "rtol": 1e-4} if compiled else {"atol": 5e-7, "rtol": 1e-6}
        for key, value in plain.items():
            torch.testing.assert_close(stepped[key], value, **close, msg=key)
        assert alpha == pytest.approx(plain_alpha, abs=close["atol"]) and alpha != start_alpha
        assert steps == plain_steps == [3.0] * len(steps)
        for moment, plain_moment in zip(moments, plain_moments):
            torch.testing.assert_close(moment, plain_moment, atol=1e-5, rtol=1e-3)
    finally:
        algo.stop()


def test_the_learner_splits_its_batch_into_sac_batches_and_refuses_a_remainder(ray_local):
    """One learner call of k x batch_size rows is k SAC steps (one per batch_size rows, in
    order); a batch with a remainder is refused rather than stepped on a short batch."""
    cfg = tiny()
    landed, rows = [], None
    for calls in (1, 2):
        torch.manual_seed(0)
        algo = engine(cfg)
        try:
            algo.train()
            rows = algo.replay.sample(2 * cfg.sac.batch_size) if rows is None else rows
            before = weights(algo.learner_module())
            torch.manual_seed(3)
            for part in np.array_split(np.arange(2 * cfg.sac.batch_size), calls):
                learner_step(algo, {k: v[part] for k, v in rows.items()})
            landed.append(weights(algo.learner_module()))
            if calls == 2:
                with pytest.raises(ValueError, match="not a whole number of 16-row SAC batches"):
                    learner_step(algo, {k: v[:24] for k, v in rows.items()})
        finally:
            algo.stop()
    assert changed(before, landed[0]) and not changed(landed[0], landed[1])


def test_theta_adapter_waits_for_its_delay_then_learns_at_its_own_rate(ray_local):
    algo = engine(tiny(sac={**TINY["sac"], "theta_lr": 3e-5, "theta_delay_steps": 300}))
    try:
        learner = algo.learner_group._learner
        optimizers = dict(learner.get_optimizers_for_module("defender"))
        module = algo.learner_module()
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
    algo = engine(tiny())
    try:
        optimizers = dict(algo.learner_group._learner.get_optimizers_for_module("defender"))
        assert set(optimizers) == {"qf", "policy", "alpha"}
        policy_ids = {id(p) for p in optimizers["policy"].param_groups[0]["params"]}
        assert {id(p) for p in algo.learner_module().theta_parameters()} <= policy_ids
    finally:
        algo.stop()


def test_actor_delay_and_policy_warmup_do_what_they_say(ray_local):
    from arboids.training.algorithm import delayed

    assert delayed(3e-4, 0) == 3e-4
    assert delayed(3e-4, 500) == [[0, 0.0], [500, 0.0], [501, 3e-4]]
    assert delayed(3e-4, 500, ramp=1000) == [[0, 0.0], [500, 0.0], [1500, 3e-4]]
    assert delayed(3e-4, 0, ramp=1000) == [[0, 0.0], [1000, 3e-4]]
    cfg = tiny(sac={**TINY["sac"], "actor_delay_steps": 300, "actor_ramp_steps": 2000,
                    "warmup_actions": "policy"})
    algo = engine(cfg)
    try:
        module = algo.learner_module()
        actor, critic = weights(module.pi), weights(module.qf)
        algo.train()  # 200 env steps, under the delay
        assert algo.updates > 0 and changed(critic, weights(module.qf))
        assert not changed(actor, weights(module.pi))  # the critics learned first
        assert algo.env_runner.module["defender"].uniform_exploration is False  # the policy acted
        while algo.env_steps < 600:
            algo.train()
        assert changed(actor, weights(module.pi))
        optimizers = dict(algo.learner_group._learner.get_optimizers_for_module("defender"))
        assert 0 < optimizers["policy"].param_groups[0]["lr"] < cfg.sac.actor_lr / 2  # on the ramp
    finally:
        algo.stop()
