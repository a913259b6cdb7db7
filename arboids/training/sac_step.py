"""One SAC step, the learner's only update: eager, or compiled into one graph (`runners.compile`).

    step = SACStep(learner, module_id, compiled=False)
    critic, actor, temperature, alpha, finite = step(batch)  # the learner's state moves in place

Every learner takes its steps here, one function, `sac_update`, run as it is or compiled:

    the module's training outputs (`SACModule.training_outputs`)
    -> the learner's losses (`LeagueSACLearner.sac_losses`)
    -> the gradient of their sum (`torch.autograd.grad`): the losses touch disjoint tensors
       (the critics' target is detached, the actor's loss reads the critics' weights as
       constants, alpha enters it detached), so one backward pass gives each optimizer the
       gradient of its own loss, where RLlib's learner runs one pass per optimizer
    -> with several learners (`runners.learners`, eager only), the gradients' mean over them
       (`average_over_learners`)
    -> non-finite gradients made finite
    -> torch's Adam as a function, for each of the learner's optimizers at its own learning rate
    -> SAC's soft target update, one fused lerp after every step.

The state it moves is the learner's own: the module's parameters, log-alpha, the target
networks and the torch Adam optimizers' `exp_avg`, `exp_avg_sq` and `step`. So a checkpoint
is the same whichever way the steps ran, and a run may resume with the switch on or off. The
random draws are made first, outside the function (`SACModule.training_noise`), so the
compiled and the eager step draw alike; the arithmetic is the same, rounded differently.

Why compile the whole step: at `quick.yaml`'s sizes an update is about 600 small torch calls,
and on a CPU their overhead costs as much as their arithmetic. Compiling only the module's
forward pass (with its backward) left the losses, the autograd engine between the two graphs,
the Adam steps and the target update outside: about a quarter of the update
(docs/benchmarks.md, 2026-12-18).

Guards: before each call dynamo would check about 2,800 facts, mostly that no module's hooks or
attributes changed: about 1 ms of a 12 ms step. Only tensor metadata and torch's global state
are checked (`torch.compiler.keep_portable_guards_unsafe`), so the graph keeps every Python value
it read when it was traced. Those values are one `StepConstants`, recorded when the step is
built (at the module's first update) and read again before every call: a value that changed
since (a schedule on gamma, a rebuilt target network, another learner's module) stops the
compiled step with an error that names it, rather than leaving the graph to go on with the old
one; the eager step takes the new value. What changes during a run enters as tensors: the
learning rates (schedules) and the prior's anchor weight. Each compiled step compiles its own
copy of the function's code, since dynamo keeps compiled graphs per code object: a second
learner in the process (a league's next phase, another config) must not reuse the first one's
graph.
"""

from __future__ import annotations

import dataclasses
import functools
import types

import torch
import torch._dynamo.config as dynamo
import torch._inductor.config as inductor
from ray.rllib.core.columns import Columns
from torch import distributed
from torch.optim.adam import adam

from arboids.policies.networks import constant_weights_on

BATCH_KEYS = (Columns.OBS, Columns.NEXT_OBS, Columns.ACTIONS, Columns.REWARDS, Columns.TERMINATEDS)


def configure_compiler() -> None:
    """Inductor's settings for `runners.compile`, process-wide.

    - The C++ compiler is named `c++` (on Linux, gcc under its generic name) rather than `g++`.
      For a compiler it recognises as gcc, inductor adds `-fno-tree-loop-vectorize`, and then
      on an AVX-512 CPU every kernel that stores a bool mask (LeakyReLU's backward keeps one
      per layer) ran about 15x slower than eager: ATen's mask-to-bool conversion relies on
      gcc's loop vectoriser. On an AVX2-only CPU those stores are slow with or without the
      flag, and the masks cost the update about 1% there (docs/benchmarks.md, its
      2026-12-17 sections). `g++` stays the fallback where no `c++` exists.
    - Random draws stay ATen's (`fallback_random`): a run's draws do not depend on the switch,
      and inductor's own scalar generator was slower than the rest of the kernel it sat in.
    - dynamo traces `torch.autograd.grad` into the graph (`trace_autograd_ops`) rather than
      breaking it there: the step differentiates its losses inside its one graph.
    """
    inductor.cpp.cxx = (None, "c++", "g++")
    inductor.fallback_random = True
    dynamo.trace_autograd_ops = True


def average_over_learners(grads: list[torch.Tensor]) -> None:
    """In place, each gradient becomes its mean over the process group's learners: one
    all-reduce of all of them flattened (gloo on a CPU costs ~0.6 ms per call whatever its size
    at ours, docs/benchmarks.md, so one call rather than one per tensor)."""
    flat = torch.cat([grad.reshape(-1) for grad in grads])
    distributed.all_reduce(flat)
    flat /= distributed.get_world_size()
    for grad, mean in zip(grads, flat.split([grad.numel() for grad in grads])):
        grad.copy_(mean.view_as(grad))


@dataclasses.dataclass(frozen=True)
class StepConstants:
    """Every Python value that shapes the step (module docstring), as the learner and its
    module hold it. The step reads gamma, tau and Adam's values from here, the others where
    they live (the module, the training settings, the switch)."""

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
    # the step's lists of trained and target tensors were made from them. Shapes are dynamo's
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


class SACStep:
    """The learner's SAC step on one module (module docstring)."""

    def __init__(self, learner, module_id: str, compiled: bool):
        """For the learner's module `module_id`, once its optimizers exist; its losses are the
        learner's (`LeagueSACLearner.sac_losses`)."""
        config = learner.config.get_config_for_module(module_id)
        if config.grad_clip is not None or config.log_gradients:
            raise ValueError("the SAC step clips and logs no gradients: leave grad_clip and "
                             "log_gradients unset")
        self.learner, self.module_id, self.compiled = learner, module_id, compiled
        self.average = learner.data_parallel()
        if compiled and self.average:
            raise ValueError("runners.compile steps one learner: several average their gradients "
                             "between the backward pass and Adam")
        self._bind(StepConstants.of(learner, module_id))
        self.update = sac_update
        if compiled:
            # Its own copy of the function's code, and so its own compiled graphs (module
            # docstring). Compiled as a plain function: dynamo would compile a partial or a
            # bound method inside a wrapper of its own, whose code every such callable shares.
            own = types.FunctionType(sac_update.__code__.replace(), sac_update.__globals__,
                                     sac_update.__name__)
            self.update = torch.compile(own, fullgraph=True, dynamic=False, options={
                "guard_filter_fn": torch.compiler.keep_portable_guards_unsafe})

    def _bind(self, constants: StepConstants) -> None:
        """The step's lists of the learner's tensors, as `constants` records them."""
        learner, module_id = self.learner, self.module_id
        self.constants = constants
        self.module = module = learner.module[module_id].unwrapped()
        log_alpha = learner.curr_log_alpha[module_id]
        self.optimizers = [optimizer for _, optimizer in learner.get_optimizers_for_module(module_id)]
        groups = []
        for optimizer in self.optimizers:
            group, = optimizer.param_groups
            if group["weight_decay"] or group["amsgrad"] or group["maximize"]:
                raise ValueError("the SAC step takes plain Adam only (no weight decay, amsgrad "
                                 "or maximize)")
            groups.append(group)
        # Every trained tensor, the module's parameters first and log-alpha last; for each
        # optimizer, its tensors' positions in that list.
        self.trained = sorted((param for group in groups for param in group["params"]),
                              key=lambda tensor: tensor is log_alpha)
        if self.trained[-1] is not log_alpha:
            raise ValueError("the SAC step needs an optimizer that holds log-alpha")
        positions = {id(tensor): index for index, tensor in enumerate(self.trained)}
        self.positions = [[positions[id(param)] for param in group["params"]] for group in groups]
        owner = {id(param): optimizer for optimizer, group in zip(self.optimizers, groups)
                 for param in group["params"]}
        self.owners = [owner[id(tensor)] for tensor in self.trained]  # each tensor's optimizer
        pairs = module.get_target_network_pairs()
        self.main = [positions[id(param)] for main, _ in pairs for param in main.parameters()]
        self.targets = [param for _, target in pairs for param in target.parameters()]
        # The config reaches the losses as the constants (gamma): a config value the graph
        # read without a field there would fail at the trace rather than go unchecked.
        self.losses = functools.partial(learner.sac_losses, module_id, constants)

    def __call__(self, batch: dict) -> tuple[torch.Tensor, ...]:
        """One SAC step on `batch` (BATCH_KEYS): (critic loss, actor loss, alpha loss, alpha
        before the step, whether every gradient was finite)."""
        now = StepConstants.of(self.learner, self.module_id)
        if now != self.constants:
            if self.compiled:
                self.constants.check(now)  # raises: the graph keeps what it was traced with
            self._bind(now)  # the eager step takes the new values
        batch = {key: batch[key] for key in BATCH_KEYS}
        noise = self.module.training_noise(batch)
        # Read at every call: loading an optimizer's state (a resume) replaces its tensors.
        states = [_adam_state(optimizer, tensor) for optimizer, tensor in zip(self.owners, self.trained)]
        device = self.trained[0].device
        lrs = [float(optimizer.param_groups[0]["lr"]) for optimizer in self.optimizers]
        if self.compiled:  # tensors, so that a schedule does not retrace the graph
            lrs = torch.tensor(lrs, device=device)
        anchor = None
        if self.constants.anchored:
            anchor = torch.tensor(self.learner.anchor_weight(self.module_id), device=device)
        return self.update(self, self.trained, [state["exp_avg"] for state in states],
                           [state["exp_avg_sq"] for state in states], [state["step"] for state in states],
                           self.targets, lrs, anchor, batch, noise)


def sac_update(step: SACStep, trained, exp_avgs, exp_avg_sqs, counts, targets, lrs, anchor, batch,
               noise):
    """`SACStep.__call__`'s step (module docstring), every tensor an argument."""
    module, log_alpha = step.module, trained[-1]
    alpha = log_alpha.detach().exp()
    outputs = module.training_outputs(batch, module.training_inputs(batch, noise))
    critic, actor, temperature = step.losses(batch, outputs, log_alpha, anchor)
    # allow_unused: a tensor no loss reaches (e.g. the teammate layer when n = 1) gets no
    # gradient and no Adam step, as under torch's optimizers.
    grads = torch.autograd.grad(critic + actor + temperature, trained, allow_unused=True)
    used = [grad for grad in grads if grad is not None]
    if step.average:
        average_over_learners(used)
    # One norm per tensor decides, where torch's own check would test each one on the host.
    finite = torch.stack(torch._foreach_norm(used)).isfinite().all()
    if step.compiled:  # a branch on `finite` would break the graph; the select fuses into Adam
        grads = [None if grad is None else torch.where(finite, grad, grad.nan_to_num()) for grad in grads]
    elif not finite:
        grads = [None if grad is None else grad.nan_to_num() for grad in grads]
    with torch.no_grad():
        for k, (positions, (beta1, beta2), eps) in enumerate(zip(step.positions, step.constants.betas,
                                                                  step.constants.eps)):
            # Eager: the fused kernel, the optimizers' own. Compiled: the single-tensor form
            # (the fused one cannot be traced with a tensor learning rate), capturable so that
            # the step counts stay tensors.
            ids = [i for i in positions if grads[i] is not None]
            adam([trained[i] for i in ids], [grads[i] for i in ids], [exp_avgs[i] for i in ids],
                 [exp_avg_sqs[i] for i in ids], [], [counts[i] for i in ids], foreach=False,
                 fused=not step.compiled, capturable=step.compiled, has_complex=False, amsgrad=False,
                 beta1=beta1, beta2=beta2, lr=lrs[k], weight_decay=0.0, eps=eps, maximize=False)
        torch._foreach_lerp_(targets, [trained[i] for i in step.main], step.constants.tau)
    return critic.detach(), actor.detach(), temperature.detach(), alpha, finite
