"""The RLModules: any team size, the ARBoids blend, theta learning through the critic."""

import numpy as np
import pytest
import torch
from arboids.envs import core
from arboids.envs.config import EnvConfig
from arboids.envs.observations import A_BOIDS
from arboids.policies.kinds import MODULES, SIDES, module_spec
from ray.rllib.core.columns import Columns

MODEL = {"hidden": 32}


def observations(kind: str, n: int, batch: int = 5) -> torch.Tensor:
    _, obs = core.reset(EnvConfig(n_defenders=n), np.random.default_rng(n), batch)
    rows = obs.defender.reshape(-1, obs.defender.shape[-1]) if SIDES[kind] == "defender" else obs.attacker
    return torch.from_numpy(rows)


@pytest.mark.parametrize("kind", sorted(MODULES))
def test_one_set_of_weights_acts_for_any_team_size(kind):
    module = module_spec(kind, MODEL, n_defenders=3).build()
    for n in (1, 3, 6):
        obs = observations(kind, n)
        for forward in (module.forward_inference, module.forward_exploration):
            out = forward({Columns.OBS: obs})
            executed = out[Columns.ACTIONS_FOR_ENV]
            assert executed.shape == (obs.shape[0], 2)
            assert torch.isfinite(executed).all() and executed.abs().max() <= 1.0
            assert out[Columns.ACTIONS].shape == (obs.shape[0], module.stored_action_space.shape[0])


def test_arboids_executes_the_theta_blend_and_stores_a_drl_theta():
    module = module_spec("arboids", MODEL).build()
    obs = observations("arboids", 3)
    for forward in (module.forward_inference, module.forward_exploration):
        out = forward({Columns.OBS: obs})
        a_drl, theta = out[Columns.ACTIONS][:, :2], out[Columns.ACTIONS][:, 2:]
        assert ((0 <= theta) & (theta <= 1)).all()
        blend = theta * a_drl + (1 - theta) * obs[:, A_BOIDS]
        torch.testing.assert_close(out[Columns.ACTIONS_FOR_ENV], blend)


def test_residual_executes_clipped_sum():
    module = module_spec("rp", MODEL).build()
    obs = observations("rp", 3)
    out = module.forward_inference({Columns.OBS: obs})
    expected = (out[Columns.ACTIONS] + obs[:, A_BOIDS]).clamp(-1, 1)
    torch.testing.assert_close(out[Columns.ACTIONS_FOR_ENV], expected)


def test_inference_is_deterministic_and_exploration_is_not():
    module = module_spec("arboids", MODEL).build()
    obs = observations("arboids", 3)
    first = module.forward_inference({Columns.OBS: obs})[Columns.ACTIONS]
    torch.testing.assert_close(first, module.forward_inference({Columns.OBS: obs})[Columns.ACTIONS])
    explored = module.forward_exploration({Columns.OBS: obs})[Columns.ACTIONS]
    assert not torch.allclose(first, explored)


def test_uniform_exploration_covers_the_stored_space():
    module = module_spec("arboids", MODEL).build()
    module.uniform_exploration = True
    obs = observations("arboids", 3, batch=400)
    stored = module.forward_exploration({Columns.OBS: obs})[Columns.ACTIONS]
    assert stored[:, :2].min() < -0.9 and stored[:, :2].max() > 0.9
    assert stored[:, 2].min() >= 0 and stored[:, 2].min() < 0.1 and stored[:, 2].max() > 0.9


def test_vanilla_sac_ignores_s_boids():
    module = module_spec("sac", MODEL).build()
    obs = observations("sac", 3)
    changed = obs.clone()
    changed[:, 6:14] += 7.0
    torch.testing.assert_close(module.forward_inference({Columns.OBS: obs})[Columns.ACTIONS],
                               module.forward_inference({Columns.OBS: changed})[Columns.ACTIONS])


@pytest.mark.parametrize("better", ["a_drl", "a_boids"])
def test_theta_learns_through_the_critic_toward_the_better_action(better):
    """Constructed critic: Q = -|executed - a_good|^2 with a_good either a_DRL or a_Boids.
    The actor loss of `_forward_train` must move theta toward 1, resp. 0."""
    torch.manual_seed(0)
    module = module_spec("arboids", {**MODEL, "theta_init": 0.5}).build()
    module.make_target_networks()
    obs = observations("arboids", 3, batch=20)
    a_boids = obs[:, A_BOIDS]
    a_drl_fixed = -a_boids.clamp(-0.8, 0.8)  # a_DRL differs from a_Boids

    def constructed_q(batch):
        stored = batch[Columns.ACTIONS]
        theta = stored[:, 2:]
        executed = theta * a_drl_fixed + (1 - theta) * a_boids  # a_DRL pinned: only theta matters
        good = a_drl_fixed if better == "a_drl" else a_boids
        return -((executed - good) ** 2).sum(-1)

    module.compute_q_values = constructed_q
    adapter = list(module.pi.adapter_out.parameters()) + list(module.pi.adapter_in.parameters())
    optimizer = torch.optim.Adam(adapter, lr=1e-2)

    def mean_theta():
        with torch.no_grad():
            return module.forward_inference({Columns.OBS: obs})[Columns.ACTIONS][:, 2].mean().item()

    start = mean_theta()
    batch = {Columns.OBS: obs, Columns.NEXT_OBS: obs,
             Columns.ACTIONS: torch.zeros(obs.shape[0], 3)}
    for step in range(60):
        out = module.forward_train(batch)
        actor_loss = (0.1 * out["logp_resampled"] - out["q_curr"]).mean()
        optimizer.zero_grad()
        actor_loss.backward()
        if step == 0:
            grad = module.pi.adapter_out.weight.grad
            assert grad is not None and grad.abs().sum() > 0
        optimizer.step()
    end = mean_theta()
    if better == "a_drl":
        assert end > start + 0.2 and end > 0.8
    else:
        assert end < start - 0.2 and end < 0.2


@pytest.mark.parametrize("detached", [False, True])
def test_detached_theta_sends_its_gradient_to_the_adapter_only(detached):
    module = module_spec("arboids", {**MODEL, "theta_detached": detached}).build()
    obs = observations("arboids", 3, batch=8)
    stored, _ = module.policy(obs, sample=False, explore=False)
    stored[:, 2].sum().backward()
    trunk = [*module.pi_encoder.parameters(), *module.pi.gaussian.parameters()]
    assert all(p.grad is not None and p.grad.abs().sum() > 0 for p in module.theta_parameters())
    trunk_grad = sum(p.grad.abs().sum().item() for p in trunk if p.grad is not None)
    assert (trunk_grad == 0) == detached


def test_theta_min_keeps_theta_and_its_noise_above_the_bound():
    module = module_spec("arboids", {**MODEL, "theta_min": 0.3, "theta_init": 0.35,
                                     "theta_noise": 0.5}).build()
    obs = observations("arboids", 3, batch=200)
    with torch.no_grad():
        mean = module.forward_inference({Columns.OBS: obs})[Columns.ACTIONS][:, 2]
        explored = module.forward_exploration({Columns.OBS: obs})[Columns.ACTIONS][:, 2]
    assert (mean >= 0.3).all() and (explored >= 0.3).all() and (explored <= 1).all()
    assert (explored == 0.3).any()  # the noise is clipped at the bound, not at 0
    assert abs(mean.mean().item() - 0.35) < 0.05  # theta_init is within [theta_min, 1]
    paper = module_spec("arboids", {**MODEL, "theta_noise": 0.5}).build()
    with torch.no_grad():
        assert (paper.forward_exploration({Columns.OBS: obs})[Columns.ACTIONS][:, 2] < 0.3).any()


@pytest.mark.parametrize("critic_action", ["stored", "executed"])
def test_critic_action_says_what_the_critics_score(critic_action):
    """Two stored ARBoids actions that execute the same thrust (a_DRL = a_Boids, any theta)
    get the same Q exactly when the critics score the executed action."""
    torch.manual_seed(0)
    module = module_spec("arboids", {**MODEL, "critic_action": critic_action}).build()
    module.make_target_networks()
    obs = observations("arboids", 3, batch=8)
    a_boids = obs[:, A_BOIDS]

    def q_of(theta: float) -> torch.Tensor:
        stored = torch.cat([a_boids, torch.full((len(obs), 1), theta)], -1)
        out = module.forward_train({Columns.OBS: obs, Columns.NEXT_OBS: obs, Columns.ACTIONS: stored})
        return out["qf_preds"]

    assert module.qf_encoder.action[0].weight.shape[1] == (2 if critic_action == "executed" else 3)
    same = torch.allclose(q_of(0.2), q_of(0.9))
    assert same == (critic_action == "executed")


def test_a_residual_a_drl_starts_at_boids_for_any_theta():
    """With `a_drl: residual`, a zero sample executes a_Boids whatever theta; the direct a_DRL
    (the paper's) executes the sample itself at theta = 1."""
    obs = observations("arboids", 3, batch=8)
    a_boids = obs[:, A_BOIDS]
    residual = module_spec("arboids", {**MODEL, "a_drl": "residual"}).build()
    direct = module_spec("arboids", MODEL).build()
    for theta in (0.2, 0.7, 1.0):
        zero = torch.cat([torch.zeros(len(obs), 2), torch.full((len(obs), 1), theta)], -1)
        torch.testing.assert_close(residual.env_action(obs, zero), a_boids)
        torch.testing.assert_close(residual.prior_sample(obs), torch.zeros_like(a_boids))
    one = torch.cat([torch.full((len(obs), 2), 0.5), torch.ones(len(obs), 1)], -1)
    torch.testing.assert_close(residual.env_action(obs, one), (a_boids + 0.5).clamp(-1, 1))
    torch.testing.assert_close(direct.env_action(obs, one), torch.full_like(a_boids, 0.5))
    torch.testing.assert_close(direct.prior_sample(obs, 0.9), a_boids.clamp(-0.9, 0.9))


def test_critic_action_is_arboids_only():
    """RP's critics score its stored residual whatever `critic_action` says."""
    obs = observations("rp", 3, batch=8)
    stored = torch.full((len(obs), 2), 0.3)
    q = {}
    for setting in ("stored", "executed"):
        torch.manual_seed(0)
        module = module_spec("rp", {**MODEL, "critic_action": setting}).build()
        module.make_target_networks()
        q[setting] = module.forward_train(
            {Columns.OBS: obs, Columns.NEXT_OBS: obs, Columns.ACTIONS: stored})["qf_preds"]
    torch.testing.assert_close(q["stored"], q["executed"])


@pytest.mark.parametrize("kind", sorted(MODULES))
def test_critic_layer_norm_normalises_the_critics_trunk_only(kind):
    """With the switch, each critic's two FC(H) outputs have zero mean and unit variance per
    row before the activation; the actor and the switch-off critics have no LayerNorm."""
    obs = observations(kind, 3, batch=8)
    modules = {on: module_spec(kind, {**MODEL, "critic_layer_norm": on}).build() for on in (False, True)}
    for on, module in modules.items():
        norms = [m for m in module.qf_encoder.trunk.modules() if isinstance(m, torch.nn.LayerNorm)]
        assert len(norms) == (2 if on else 0)
        assert not any(isinstance(m, torch.nn.LayerNorm) for m in module.pi_encoder.modules())
    module = modules[True]
    seen = []
    # A copy: the activation after the LayerNorm works in place.
    hooks = [layer[1].register_forward_hook(lambda _m, _i, out: seen.append(out.clone()))
             for layer in module.qf_encoder.trunk]
    stored = module.forward_exploration({Columns.OBS: obs})[Columns.ACTIONS]
    module.make_target_networks()
    module.forward_train({Columns.OBS: obs, Columns.NEXT_OBS: obs, Columns.ACTIONS: stored})
    for hook in hooks:
        hook.remove()
    assert seen and all(out.shape[0] == 2 for out in seen)  # both twins
    for out in seen:
        torch.testing.assert_close(out.mean(-1), torch.zeros_like(out.mean(-1)), atol=1e-5, rtol=0)
        torch.testing.assert_close(out.var(-1, unbiased=False), torch.ones_like(out.mean(-1)),
                                   atol=1e-3, rtol=0)


def test_constant_weights_hold_the_critics_still_in_this_thread_only():
    """Inside `constant_weights`, a stacked layer passes its gradient to its input and none to
    its weights; outside it, and in another thread meanwhile, it trains as usual."""
    import threading

    from arboids.policies.networks import StackedLinear, constant_weights

    layer = StackedLinear(4, 3, copies=2)
    x = torch.randn(2, 5, 4, requires_grad=True)

    def gradients() -> tuple[torch.Tensor | None, torch.Tensor | None]:
        layer.zero_grad(set_to_none=True)
        x.grad = None
        layer(x).sum().backward()
        return layer.weight.grad, x.grad

    seen_elsewhere = []
    with constant_weights():
        weight_grad, input_grad = gradients()
        other = threading.Thread(target=lambda: seen_elsewhere.append(gradients()[0]))
        other.start()
        other.join()
    assert weight_grad is None and input_grad is not None and input_grad.abs().sum() > 0
    assert seen_elsewhere[0] is not None and seen_elsewhere[0].abs().sum() > 0
    assert gradients()[0] is not None  # the block has ended


@pytest.mark.parametrize("kind", ["arboids", "rp", "sac", "attacker_sac"])
def test_forward_train_takes_its_draws_from_training_noise(kind):
    """`forward_train` draws the Gaussian's noise first (`training_noise`), so an update that
    draws it apart and passes it in (the SAC step, whose compiled graph holds no draws) gets the
    same outputs from the same seed; other draws give other samples."""
    module = module_spec(kind, MODEL, 3).build()
    module.make_target_networks()
    obs = observations(kind, 3, batch=8)
    stored = torch.rand(obs.shape[0], module.stored_action_space.shape[0])
    batch = {Columns.OBS: obs, Columns.NEXT_OBS: obs.flip(0), Columns.ACTIONS: stored}
    torch.manual_seed(5)
    whole = module.forward_train(batch)
    torch.manual_seed(5)
    noise = module.training_noise(batch)
    parts = module.training_outputs(batch, module.training_inputs(batch, noise))
    other = module.training_outputs(batch, module.training_inputs(batch, tuple(n + 1 for n in noise)))
    assert not torch.equal(other["logp_resampled"], whole["logp_resampled"])
    assert whole.keys() == parts.keys()
    for key, value in whole.items():
        assert torch.equal(value, parts[key]), key
    assert whole["q_curr"].requires_grad and not whole["q_target_next"].requires_grad
    critics = module.critic_parameters()
    grads = torch.autograd.grad(whole["q_curr"].sum(), critics, allow_unused=True)
    assert all(grad is None for grad in grads)  # the actor's loss does not move the critics
