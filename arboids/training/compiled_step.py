"""One SAC step as one compiled graph: the learner's update under `runners.compile`.

    step = CompiledSACStep(learner, module_id)
    losses = step(batch)      # one SAC step on one SAC batch; the learner's state moves in place

Why one graph: at `quick.yaml`'s sizes an update is about 600 small torch calls, and on a CPU
their overhead costs as much as their arithmetic. Compiling only the module's forward pass
(with its backward) left outside the losses, the autograd engine between the two graphs, four
Adam steps with their Python, the finiteness check and the target update: about a quarter of
the update (docs/benchmarks.md, 2026-12-18). Here all of it is one function, traced once by
torch.compile into one graph:

    the module's training outputs (`SACModule.training_outputs`)
    -> the learner's losses (`LeagueSACLearner.sac_losses`)
    -> their gradients (`torch.autograd.grad`, traced into the graph: dynamo's
       `trace_autograd_ops`, set by `algorithm.configure_compiler`)
    -> non-finite gradients made finite (as `LeagueSACLearner.step_optimizers` does)
    -> Adam (torch's), for each of the learner's optimizers at its own learning rate
    -> SAC's soft target update.

The state it moves is the learner's own: the module's parameters, log-alpha, the target
networks and the torch Adam optimizers' `exp_avg`, `exp_avg_sq` and `step`. So a checkpoint is
the eager update's, and a run may resume with the switch on or off. The random draws are made
outside the graph, in the eager update's order (`SACModule.training_noise`), so the compiled
and the eager step draw alike; the arithmetic is SAC's, rounded differently.

Guards: before each call dynamo would check about 2,800 facts, mostly that no module's hooks or
attributes changed: about 1 ms of a 12 ms step. Only tensor metadata and torch's global state
are checked (`torch.compiler.keep_portable_guards_unsafe`), so the graph keeps every Python value
it read when it was traced. Those values are one `StepConstants`, recorded when the step is
built (at the module's first update) and read again before every call: a value that changed
since (a schedule on gamma, a rebuilt target network, another learner's module) stops the step
with an error that names it, rather than leaving the graph to go on with the old one. What
changes during a run enters as tensors: the learning rates (schedules) and the prior's anchor
weight. Each step compiles its own copy of the function's code, since dynamo keeps compiled
graphs per code object: a second learner in the process (a league's next phase, another
config) must not reuse the first one's graph.
"""

from __future__ import annotations

import dataclasses
import functools
import types

import torch
from ray.rllib.core.columns import Columns
from torch.optim.adam import adam

from arboids.policies.networks import constant_weights_on

BATCH_KEYS = (Columns.OBS, Columns.NEXT_OBS, Columns.ACTIONS, Columns.REWARDS, Columns.TERMINATEDS)


@dataclasses.dataclass(frozen=True)
class StepConstants:
    """Every Python value that shapes the compiled step's graph (module docstring), as the
    learner and its module hold it. The graph reads gamma, tau and Adam's values from here, the
    others where they live (the module, the training settings, the switch)."""

    gamma: float
    tau: float
    betas: tuple[tuple[float, float], ...]  # each optimizer's, in the learner's order
    eps: tuple[float, ...]
    anchored: bool  # whether the actor's loss has the prior's anchor
    clone_limit: float | None  # the anchor's clip of the prior action (None without the anchor)
    theta_min: float | None  # ARBoids' floor under theta (None: no theta adapter)
    log_std_bounds: tuple[float, float]
    a_drl: str
    critic_action: str
    theta_detached: bool
    constant_weights: bool  # the critics' switch (`networks.constant_weights`) in this thread
    # The ids of the module, its networks, its optimizers, the tensors they step and log-alpha:
    # the graph's lists of trained and target tensors were made from them. Shapes are dynamo's
    # own guards (tensor metadata), and the step holds the tensors, so no id is reused.
    layout: tuple[int, ...] = dataclasses.field(repr=False)

    @classmethod
    def of(cls, learner, module_id: str) -> StepConstants:
        """The values as they are now. It runs before every step: about 20 us of a ~12 ms one."""
        module = learner.module[module_id].unwrapped()
        config = learner.config.get_config_for_module(module_id)
        optimizers = [optimizer for _, optimizer in learner.get_optimizers_for_module(module_id)]
        groups = [group for optimizer in optimizers for group in optimizer.param_groups]
        anchored = learner.anchored(module_id)
        settings, gaussian = module.settings, module.gaussian()
        return cls(
            gamma=config.gamma, tau=config.tau, betas=tuple(tuple(group["betas"]) for group in groups),
            eps=tuple(group["eps"] for group in groups), anchored=anchored,
            clone_limit=learner.training_settings().prior.clone_limit if anchored else None,
            theta_min=getattr(module.pi, "theta_min", None),
            log_std_bounds=(gaussian.log_std_min, gaussian.log_std_max), a_drl=settings["a_drl"],
            critic_action=settings["critic_action"], theta_detached=settings["theta_detached"],
            constant_weights=constant_weights_on(),
            layout=(id(module), *map(id, module.children()), *map(id, optimizers),
                    *(id(param) for group in groups for param in group["params"]),
                    id(learner.curr_log_alpha[module_id])))

    def check(self, now: StepConstants) -> None:
        """Raise, naming every value that differs in `now`, unless none does."""
        if now == self:
            return
        changes = [f"{field.name} changed from {getattr(self, field.name)!r} to {getattr(now, field.name)!r}"
                   for field in dataclasses.fields(self) if field.name != "layout"
                   and getattr(self, field.name) != getattr(now, field.name)]
        if self.layout != now.layout:
            changes.append("the module's networks, optimizers or trained tensors were replaced")
        raise RuntimeError(f"{', '.join(changes)} after the step was compiled; the compiled SAC step "
                           "cannot follow it: rebuild the learner or set runners.compile: false")


def _adam_state(optimizer: torch.optim.Optimizer, param: torch.Tensor) -> dict:
    """The optimizer's state of `param`, made as torch's fused Adam makes it on its first step."""
    state = optimizer.state[param]
    if not state:
        state["step"] = torch.zeros((), dtype=torch.float32, device=param.device)
        state["exp_avg"] = torch.zeros_like(param, memory_format=torch.preserve_format)
        state["exp_avg_sq"] = torch.zeros_like(param, memory_format=torch.preserve_format)
    return state


class CompiledSACStep:
    """The learner's SAC step on one module, as one compiled graph (module docstring)."""

    def __init__(self, learner, module_id: str):
        """For the learner's module `module_id`, once its optimizers exist; its losses are the
        learner's (`LeagueSACLearner.sac_losses`)."""
        module = learner.module[module_id].unwrapped()
        self.learner, self.module_id, self.module = learner, module_id, module
        self.constants = StepConstants.of(learner, module_id)
        log_alpha = learner.curr_log_alpha[module_id]
        self.optimizers = [optimizer for _, optimizer in learner.get_optimizers_for_module(module_id)]
        # Every trained tensor, the module's parameters first and log-alpha last; for each
        # optimizer, its tensors' positions in that list.
        groups = []
        for optimizer in self.optimizers:
            group, = optimizer.param_groups
            if group["weight_decay"] or group["amsgrad"] or group["maximize"]:
                raise ValueError("runners.compile steps plain Adam only (no weight decay, amsgrad "
                                 "or maximize)")
            groups.append(group)
        self.trained = sorted((param for group in groups for param in group["params"]),
                              key=lambda tensor: tensor is log_alpha)
        positions = {id(tensor): index for index, tensor in enumerate(self.trained)}
        self.positions = [[positions[id(param)] for param in group["params"]] for group in groups]
        owner = {id(param): optimizer for optimizer, group in zip(self.optimizers, groups)
                 for param in group["params"]}
        self.owners = [owner[id(tensor)] for tensor in self.trained]  # each tensor's optimizer
        if self.trained[-1] is not log_alpha:
            raise ValueError("runners.compile: the optimizers must hold log-alpha")
        pairs = module.get_target_network_pairs()
        self.main = [positions[id(param)] for main, _ in pairs for param in main.parameters()]
        self.targets = [param for _, target in pairs for param in target.parameters()]
        # The config reaches the losses as the constants (gamma): a config value the graph
        # read without a field there would fail at the trace rather than go unchecked.
        self.losses = functools.partial(learner.sac_losses, module_id, self.constants)
        # This step's own copy of the traced function's code, and so its own compiled graphs
        # (module docstring). Compiled as a plain function: dynamo would compile a partial or a
        # bound method inside a wrapper of its own, whose code every such callable shares.
        own = types.FunctionType(_sac_step.__code__.replace(), _sac_step.__globals__, _sac_step.__name__)
        self.graph = torch.compile(own, fullgraph=True, dynamic=False,
                                   options={"guard_filter_fn": torch.compiler.keep_portable_guards_unsafe})

    def __call__(self, batch: dict) -> tuple[torch.Tensor, ...]:
        """One SAC step on `batch` (BATCH_KEYS): (critic loss, actor loss, alpha loss, alpha
        before the step, whether every gradient was finite)."""
        self.constants.check(StepConstants.of(self.learner, self.module_id))
        batch = {key: batch[key] for key in BATCH_KEYS}
        noise = self.module.training_noise(batch)
        # Read at every call: loading an optimizer's state (a resume) replaces its tensors.
        states = [_adam_state(optimizer, tensor) for optimizer, tensor in zip(self.owners, self.trained)]
        lrs = torch.tensor([float(optimizer.param_groups[0]["lr"]) for optimizer in self.optimizers],
                           device=self.trained[0].device)
        anchor = None
        if self.constants.anchored:
            anchor = torch.tensor(self.learner.anchor_weight(self.module_id), device=lrs.device)
        return self.graph(self, self.trained, [state["exp_avg"] for state in states],
                          [state["exp_avg_sq"] for state in states], [state["step"] for state in states],
                          self.targets, lrs, anchor, batch, noise)


def _sac_step(step: CompiledSACStep, trained, exp_avgs, exp_avg_sqs, counts, targets, lrs, anchor,
              batch, noise):
    """The traced function: `CompiledSACStep.__call__`'s step, every tensor an argument."""
    module, log_alpha = step.module, trained[-1]
    alpha = log_alpha.detach().exp()
    outputs = module.training_outputs(batch, module.training_inputs(batch, noise))
    critic, actor, alpha_loss = step.losses(batch, outputs, log_alpha, anchor)
    # allow_unused: a tensor no loss reaches (e.g. the teammate layer when n = 1) gets no
    # gradient and no Adam step, as under the eager update.
    grads = torch.autograd.grad(critic + actor + alpha_loss, trained, allow_unused=True)
    finite = torch.stack([grad.isfinite().all() for grad in grads if grad is not None]).all()
    with torch.no_grad():
        for k, (positions, (beta1, beta2), eps) in enumerate(zip(step.positions, step.constants.betas,
                                                                  step.constants.eps)):
            # torch's own Adam as a function (its fused kernel, the eager optimizers', cannot be
            # traced with a tensor learning rate); capturable: the step counts stay tensors.
            used = [i for i in positions if grads[i] is not None]
            adam([trained[i] for i in used],
                 [torch.where(finite, grads[i], grads[i].nan_to_num()) for i in used],
                 [exp_avgs[i] for i in used], [exp_avg_sqs[i] for i in used], [], [counts[i] for i in used],
                 foreach=False, capturable=True, has_complex=False, amsgrad=False, beta1=beta1,
                 beta2=beta2, lr=lrs[k], weight_decay=0.0, eps=eps, maximize=False)
        torch._foreach_lerp_(targets, [trained[i] for i in step.main], step.constants.tau)
    return critic.detach(), actor.detach(), alpha_loss.detach(), alpha, finite
