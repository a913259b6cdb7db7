"""`runners.compile`: the compiled SAC step (`sac_step.SACStep`) keeps the Python values it was
traced with (its guards are tensor-only), so it must refuse to run once any of them has
changed; the eager step takes the new values.

One learner, compiled once per process: every case changes one value (monkeypatch puts it
back), and the step refuses before it draws or moves anything, so the cases share the learner
in any order.
"""

import copy

import pytest
import torch
from arboids.policies.networks import constant_weights

from arboids.training.sac_step import StepConstants

from .test_algorithm import TINY, engine, tiny


@pytest.fixture(scope="module")
def compiled(ray_local, compile_cache):
    """(the learner, its module, a SAC batch), after one compiled step, with the prior's anchor
    on (`tiny(compiled=True)`) so that every value the graph reads is in play."""
    cfg = tiny(compiled=True, sac={**TINY["sac"], "warmup_steps": 10_000})
    algo = engine(cfg)
    try:
        algo.train()  # fills the replay; no update before the warm-up ends
        learner = algo.learner_group._learner
        batch = {k: torch.as_tensor(v) for k, v in algo.replay.sample(cfg.sac.batch_size).items()}
        learner._uncompiled_update({algo.side: batch})
        yield learner, learner.module[algo.side].unwrapped(), {algo.side: batch}
    finally:
        algo.stop()


def _settings(learner, monkeypatch, **prior):
    settings = learner.training_settings()
    monkeypatch.setattr(learner, "_training_settings", settings.model_copy(
        update={"prior": settings.prior.model_copy(update=prior)}))


def _group(learner, optimizer):
    return dict(learner.get_optimizers_for_module("defender"))[optimizer].param_groups[0]


# Each case: (what changes, how to change it, what the error says).
CHANGES = {
    "gamma": (lambda learner, module, mp: mp.setattr(learner.config, "gamma", 0.95),
              "gamma changed from 0.99 to 0.95"),
    "tau": (lambda learner, module, mp: mp.setattr(learner.config, "tau", 0.01),
            "tau changed from 0.005 to 0.01"),
    "betas": (lambda learner, module, mp: mp.setitem(_group(learner, "policy"), "betas", (0.8, 0.999)),
              "betas changed from ((0.9, 0.999), (0.9, 0.999), (0.9, 0.999), (0.9, 0.999)) to "
              "((0.9, 0.999), (0.8, 0.999), (0.9, 0.999), (0.9, 0.999))"),
    "eps": (lambda learner, module, mp: mp.setitem(_group(learner, "qf"), "eps", 1e-8),
            "eps changed from (1e-07, 1e-07, 1e-07, 1e-07) to (1e-08, 1e-07, 1e-07, 1e-07)"),
    "anchored": (lambda learner, module, mp: _settings(learner, mp, anchor_weight=0.0),
                 "anchored changed from True to False, clone_limit changed from 1.0 to None"),
    "clone_limit": (lambda learner, module, mp: _settings(learner, mp, clone_limit=0.5),
                    "clone_limit changed from 1.0 to 0.5"),
    "theta_min": (lambda learner, module, mp: mp.setattr(module.pi, "theta_min", 0.2),
                  "theta_min changed from 0.0 to 0.2"),
    "log_std_bounds": (lambda learner, module, mp: mp.setattr(module.gaussian(), "log_std_min", -5.0),
                       "log_std_bounds changed from (-20.0, 2.0) to (-5.0, 2.0)"),
    "a_drl": (lambda learner, module, mp: mp.setitem(module.settings, "a_drl", "residual"),
              "a_drl changed from 'direct' to 'residual'"),
    "critic_action": (lambda learner, module, mp: mp.setitem(module.settings, "critic_action", "executed"),
                      "critic_action changed from 'stored' to 'executed'"),
    "theta_detached": (lambda learner, module, mp: mp.setitem(module.settings, "theta_detached", True),
                       "theta_detached changed from False to True"),
    # A rebuilt network, in the module's own dict of them: monkeypatch would delete the
    # attribute on undo, as it finds none in the module's __dict__.
    "target networks": (lambda learner, module, mp: mp.setitem(module._modules, "target_qf",
                                                               copy.deepcopy(module.target_qf)),
                        "the module's networks, optimizers or trained tensors were replaced"),
    "log-alpha": (lambda learner, module, mp: mp.setitem(learner.curr_log_alpha, "defender", torch.zeros(
        (), requires_grad=True)), "the module's networks, optimizers or trained tensors were replaced"),
}


@pytest.mark.parametrize("name", CHANGES)
def test_the_compiled_step_refuses_changed_constants(compiled, monkeypatch, name):
    learner, module, batch = compiled
    change, says = CHANGES[name]
    change(learner, module, monkeypatch)
    with pytest.raises(RuntimeError) as error:
        learner._uncompiled_update(batch)
    assert str(error.value) == (f"{says} after the step was compiled; the compiled SAC step cannot "
                                "follow it: rebuild the learner or set runners.compile: false")


def test_the_compiled_step_refuses_its_constants_under_constant_weights(compiled):
    learner, _, batch = compiled
    with constant_weights(), pytest.raises(RuntimeError) as error:
        learner._uncompiled_update(batch)
    assert str(error.value).startswith("constant_weights changed from False to True after the step")


def test_the_compiled_step_runs_on_while_its_constants_hold(compiled):
    learner, module, batch = compiled
    before = {key: value.clone() for key, value in module.state_dict().items()}
    learner._uncompiled_update(batch)
    assert any(not torch.equal(before[key], value) for key, value in module.state_dict().items())


def test_the_eager_step_takes_changed_constants(ray_local, monkeypatch):
    """The same change to the eager step: it rebuilds its lists and reads the new value."""
    cfg = tiny(sac={**TINY["sac"], "warmup_steps": 10_000})
    algo = engine(cfg)
    try:
        algo.train()
        learner = algo.learner_group._learner
        batch = {algo.side: {k: torch.as_tensor(v) for k, v in algo.replay.sample(16).items()}}
        learner._uncompiled_update(batch)
        step = learner._steps[algo.side]
        assert not step.compiled and step.constants.tau == 0.005
        monkeypatch.setattr(learner.config, "tau", 0.01)
        learner._uncompiled_update(batch)
        assert step.constants == StepConstants.of(learner, algo.side) and step.constants.tau == 0.01
    finally:
        algo.stop()
