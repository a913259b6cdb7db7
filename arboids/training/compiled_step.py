"""One SAC step as one compiled graph: the learner's update under `runners.compile`.

    step = CompiledSACStep(learner, module_id)
    losses = step(batch)      # one SAC step on one SAC batch; the learner's state moves in place

Why one graph: at `quick.yaml`'s sizes an update is about 600 small torch calls, and on a CPU
their overhead costs as much as their arithmetic. Compiling only the module's forward pass
(with its backward) left outside the losses, the autograd engine between the two graphs, four
Adam steps with their Python, the finiteness check and the target update: about a quarter of
the update (docs/benchmarks.md, session 12). Here all of it is one function, traced once by
torch.compile into one graph:

    the module's training outputs (`SACModule.training_outputs`)
    -> the learner's losses (`LeagueSACLearner.sac_losses`)
    -> their gradients (`torch.autograd.grad`, traced into the graph: dynamo's
       `trace_autograd_ops`, set by `algorithm.configure_compiler`)
    -> non-finite gradients made finite (as `LeagueSACLearner.step_optimizers` does)
    -> Adam, for each of the learner's optimizers at its own learning rate
    -> SAC's soft target update.

The state it moves is the learner's own: the module's parameters, log-alpha, the target
networks and the torch Adam optimizers' `exp_avg`, `exp_avg_sq` and `step`. So a checkpoint is
the eager update's, and a run may resume with the switch on or off. The random draws are made
outside the graph, in the eager update's order (`SACModule.training_noise`), so the compiled
and the eager step draw alike; the arithmetic is SAC's, rounded differently.

Guards: before each call dynamo would check about 2,800 facts, mostly that no module's hooks or
attributes changed: about 1 ms of a 12 ms step. Only tensor metadata and torch's global state
are checked (`torch.compiler.keep_portable_guards_unsafe`), so every Python value the graph
reads must be fixed for the life of the learner: the modules and their settings, gamma, tau,
the target entropy, Adam's betas and eps. What changes during a run enters as tensors: the
learning rates (schedules) and the prior's anchor weight. Each step compiles its own copy of
the function's code, since dynamo keeps compiled graphs per code object: with the guards gone,
a second learner in the process (a league's next phase, another config) must not reuse the
first one's graph.
"""

from __future__ import annotations

import types
from collections.abc import Callable

import torch
from ray.rllib.core.columns import Columns

BATCH_KEYS = (Columns.OBS, Columns.NEXT_OBS, Columns.ACTIONS, Columns.REWARDS, Columns.TERMINATEDS)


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

    def __init__(self, learner, module_id: str, losses: Callable, anchored: bool, tau: float):
        """losses(batch, training outputs, log_alpha, anchor) -> (critic loss, actor loss,
        alpha loss): the learner's (`LeagueSACLearner.sac_losses`). anchored: whether they take
        the prior's anchor (its weight enters every call as a tensor). tau: the soft target
        update's rate."""
        module = learner.module[module_id].unwrapped()
        self.learner, self.module_id, self.module, self.anchored = learner, module_id, module, anchored
        log_alpha = learner.curr_log_alpha[module_id]
        self.optimizers = [optimizer for _, optimizer in learner.get_optimizers_for_module(module_id)]
        # Every trained tensor, the module's parameters first and log-alpha last; for each
        # optimizer, (its tensors' positions in that list, beta1, beta2, eps).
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
        self.adam = [([positions[id(param)] for param in group["params"]], *group["betas"], group["eps"])
                     for group in groups]
        owner = {id(param): optimizer for optimizer, group in zip(self.optimizers, groups)
                 for param in group["params"]}
        self.owners = [owner[id(tensor)] for tensor in self.trained]  # each tensor's optimizer
        if self.trained[-1] is not log_alpha:
            raise ValueError("runners.compile: the optimizers must hold log-alpha")
        pairs = module.get_target_network_pairs()
        self.main = [positions[id(param)] for main, _ in pairs for param in main.parameters()]
        self.targets = [param for _, target in pairs for param in target.parameters()]
        self.tau = tau
        self.losses = losses
        # This step's own copy of the traced function's code, and so its own compiled graphs
        # (module docstring). Compiled as a plain function: dynamo would compile a partial or a
        # bound method inside a wrapper of its own, whose code every such callable shares.
        own = types.FunctionType(_sac_step.__code__.replace(), _sac_step.__globals__, _sac_step.__name__)
        self.graph = torch.compile(own, fullgraph=True, dynamic=False,
                                   options={"guard_filter_fn": torch.compiler.keep_portable_guards_unsafe})

    def __call__(self, batch: dict) -> tuple[torch.Tensor, ...]:
        """One SAC step on `batch` (BATCH_KEYS): (critic loss, actor loss, alpha loss, alpha
        before the step, whether every gradient was finite)."""
        batch = {key: batch[key] for key in BATCH_KEYS}
        noise = self.module.training_noise(batch)
        # Read at every call: loading an optimizer's state (a resume) replaces its tensors.
        states = [_adam_state(optimizer, tensor) for optimizer, tensor in zip(self.owners, self.trained)]
        lrs = torch.tensor([float(optimizer.param_groups[0]["lr"]) for optimizer in self.optimizers],
                           device=self.trained[0].device)
        anchor = None
        if self.anchored:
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
        for k, (positions, beta1, beta2, eps) in enumerate(step.adam):
            for i in positions:
                if grads[i] is None:
                    continue
                grad = torch.where(finite, grads[i], grads[i].nan_to_num())
                counts[i].add_(1)
                # Adam's bias corrections in double, as torch's Adam computes them: in float32,
                # 1 - 0.999^t is off by 1e-5 of itself at t = 1.
                count = counts[i].double()
                correction1 = (1 - beta1 ** count).float()
                correction2 = (1 - beta2 ** count).float()
                exp_avgs[i].lerp_(grad, 1 - beta1)
                exp_avg_sqs[i].mul_(beta2).addcmul_(grad, grad, value=1 - beta2)
                denominator = exp_avg_sqs[i].sqrt() / correction2.sqrt() + eps
                trained[i].sub_(lrs[k] / correction1 * exp_avgs[i] / denominator)
        torch._foreach_lerp_(targets, [trained[i] for i in step.main], step.tau)
    return critic.detach(), actor.detach(), alpha_loss.detach(), alpha, finite
