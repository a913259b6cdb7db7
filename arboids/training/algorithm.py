"""The RLlib SAC algorithm that trains one learner of the target-defense game.

    algo = build_algorithm(settings, env=EnvConfig(), side="defender", total_steps=500_000,
                           opponents=[{"name": "apf", "kind": "apf", "path": None}])
    algo.train()                      # one RLlib iteration (>= runners.steps_per_iteration env steps)
    algo.env_steps, algo.updates      # the learner's counters (restored with checkpoints)
    algo.learner_module()             # the learner's module (the weights it trains)
    algo.policy_module()              # the module to deploy (evaluate and snapshot it)

This is the one training engine: `arboids train` (one defender against a frozen attacker pool,
by default APF alone) and every league phase (the learner against the other side's pool) build
it the same way. Only the learner's module is an RLlib module; the frozen side plays inside the
batched env runner (`runner.BatchedEnvRunner`), which advances `runners.envs_per_runner`
episodes at once and hands back flat transitions.

`LeagueSAC` is RLlib's `SAC` with its own `training_step`:
- one batched sample (B x rollout_fragment_length env steps) straight into a flat numpy replay
  (`replay.FlatReplay`): no episode objects, no connectors;
- the learner receives a ready `MultiAgentBatch` (no learner connector);
- `updates_per_step` gradient updates per sampled env step (fractions carried over);
- a warm-up of `warmup_steps` env steps before learning (uniform random stored actions, or the
  policy's own exploration: `sac.warmup_actions`);
- the agility curriculum of the learner (its env steps over its `total_steps`, which in a
  league span all of its phases) pushed to the env runner whenever its range changes;
- wall time split into policy forward, opponent inference, simulator and learner
  (`algo.seconds`), for the throughput benchmark;
- with `sac.eval_polyak`, a Polyak average of the learner's weights, moved after every
  iteration (`step`), which `policy_module` deploys in place of the raw weights.
The learner is RLlib's `SACTorchLearner` with one update of its own (`LeagueSACLearner`; it
keeps SAC's arithmetic, and the benchmark's ratio shows what it bought): every SAC step is one
function, `sac_step.sac_update` (forward passes, losses, one backward pass, torch's Adam, the
soft target update as one fused lerp), run eagerly or, with `runners.compile`, compiled into
one graph. The twin critics are one stacked network with one optimizer. ARBoids' theta adapter
may get its own optimizer (`sac.theta_lr`, `sac.theta_delay_steps`). The learner runs on a
GPU when `runners.device` says so (`learner_device`), and takes all the updates of one sample
in one call, as one minibatch that it splits into SAC batches (`update_learner`). With
`runners.learners` > 1 several learners (Ray actors) share every SAC batch and average their
gradients inside the step (`sac_step.average_over_learners`).
`get_state` / `set_state` add the counters, the replay and the averaged weights, and the env
runner's state holds its episodes in flight and its generators, so a checkpoint written with
`save_to_path` resumes the run exactly: step count, buffer, weights, optimizers, curriculum and
sampling.
"""

from __future__ import annotations

import copy
import logging
import time
from collections.abc import Mapping
from typing import Literal

import numpy as np
import torch
from ray.rllib.algorithms.sac import SAC, SACConfig
from ray.rllib.algorithms.sac.sac_learner import QF_LOSS_KEY, QF_PREDS, QF_TWIN_PREDS
from ray.rllib.algorithms.sac.torch.sac_torch_learner import SACTorchLearner
from ray.rllib.core.columns import Columns
from ray.rllib.core.learner.learner import POLICY_LOSS_KEY, Learner
from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
from ray.rllib.policy.sample_batch import MultiAgentBatch, SampleBatch
from ray.rllib.utils.metrics import (
    ENV_RUNNER_RESULTS,
    ENV_RUNNER_SAMPLING_TIMER,
    LEARNER_RESULTS,
    LEARNER_UPDATE_TIMER,
    NUM_ENV_STEPS_SAMPLED_LIFETIME,
    TIMERS,
)
from torch import distributed
from torch.nn import functional

from arboids.envs.config import EnvConfig
from arboids.policies.kinds import ROLES, module_spec
from arboids.policies.sac import SACModule

from .config import TrainingSettings, agility_range
from .prior import clone_prior, deterministic_a_drl
from .replay import FlatReplay, replay_rows
from .runner import BatchedEnvRunner, runner_env_config
from .sac_step import SACStep, configure_compiler

Side = Literal["defender", "attacker"]
logger = logging.getLogger(__name__)
ATTACKER_KIND = "attacker_sac"


def learner_kind(settings: TrainingSettings, side: Side) -> str:
    """The policy kind a learner of `side` trains."""
    return settings.defender if side == "defender" else ATTACKER_KIND


def delayed(lr: float, delay: int, ramp: int = 0) -> float | list[list[float]]:
    """A learning rate, or an RLlib schedule (piecewise linear in env steps) that holds it at 0
    for the first `delay` env steps and then raises it linearly to `lr` over `ramp` more."""
    if not delay and not ramp:
        return lr
    held = [[0, 0.0], [delay, 0.0]] if delay else [[0, 0.0]]
    return [*held, [delay + max(ramp, 1), lr]]


def learner_device(setting: str, cuda_available: bool | None = None) -> str:
    """"cpu" or "cuda" for `runners.device` ("auto": cuda when torch sees a GPU)."""
    available = torch.cuda.is_available() if cuda_available is None else cuda_available
    if setting == "cuda" and not available:
        raise ValueError("runners.device is 'cuda' but torch sees no GPU; use 'auto' or 'cpu'")
    return "cuda" if setting == "cuda" or (setting == "auto" and available) else "cpu"


def polyak_update(average: Mapping[str, torch.Tensor], current: Mapping[str, torch.Tensor],
                  polyak: float) -> None:
    """In place, for every floating-point tensor of `current` (a state_dict) and its namesake
    in `average`: average <- polyak * average + (1 - polyak) * current."""
    pairs = [(average[key], value) for key, value in current.items() if value.is_floating_point()]
    with torch.no_grad():
        torch._foreach_lerp_([a for a, _ in pairs], [c for _, c in pairs], 1.0 - polyak)


class LeagueSACLearner(SACTorchLearner):
    def build(self) -> None:
        if self.training_settings().runners.compile:
            configure_compiler()
            logger.info("runners.compile: the first update compiles the SAC step (minutes the "
                        "first time on a machine, seconds once inductor's cache holds it)")
        super().build()
        self._steps: dict[str, SACStep] = {}
        self._update_calls = 0
        if self.data_parallel():
            # RLlib seeds every learner alike, so they start alike; the broadcast makes sure.
            with torch.no_grad():
                for module_id in self.module.keys():
                    for tensor in self.module[module_id].state_dict().values():
                        distributed.broadcast(tensor, src=0)

    def data_parallel(self) -> bool:
        """Whether this learner is one of several (`runners.learners`), in one process group."""
        return (distributed.is_available() and distributed.is_initialized()
                and distributed.get_world_size() > 1)

    def _make_modules_ddp_if_necessary(self) -> None:
        """No DDP wrapper with several learners: it would stand between the learner and its
        module, and average the gradients in buckets during the backward pass. The SAC step
        averages them itself, in one all-reduce after it (`sac_step.average_over_learners`)."""

    def rl_module_is_compatible(self, module) -> bool:
        return isinstance(module, SACModule)

    def configure_optimizers_for_module(self, module_id, config=None) -> None:
        """SAC's Adam optimizers: "qf" (both twin critics: they are one stacked network, and
        Adam works per element, so one optimizer steps them exactly as two would), "policy" and
        "alpha", plus "theta" for ARBoids' adapter when `sac.theta_lr` or
        `sac.theta_delay_steps` is set. The SAC step moves their parameters and state itself
        (`sac_step`); they hold the learning rates and the state a checkpoint keeps.

        Adam moves every parameter by about one learning rate per step whatever the gradient's
        size, so at the actor's rate theta runs to 0 or 1 within ~1k updates, on the sign of an
        untrained critic. `theta_lr` slows the adapter, and `theta_delay_steps` holds it still
        (lr 0) until that many env steps have been sampled, so the critic learns first.
        `actor_delay_steps` holds the whole actor still the same way (a cloned prior is not
        pulled about by a critic that has not learned yet), and `actor_ramp_steps` then raises
        its lr gradually: Adam's first steps move every weight by about one lr whatever the
        gradient, which is enough to knock a cloned policy off its prior.
        """
        module = self._module[module_id]
        sac = self.training_settings().sac
        separate_theta = hasattr(module, "theta_parameters") and (
            sac.theta_lr is not None or sac.theta_delay_steps > 0)
        theta = list(module.theta_parameters()) if separate_theta else []
        theta_ids = {id(p) for p in theta}
        actor = [p for p in self.get_parameters(module.pi_encoder) + self.get_parameters(module.pi)
                 if id(p) not in theta_ids]
        groups = {
            "qf": (module.critic_parameters(), config.critic_lr),
            "policy": (actor, delayed(config.actor_lr, sac.actor_delay_steps, sac.actor_ramp_steps)),
            "alpha": ([self.curr_log_alpha[module_id]], config.alpha_lr),
        }
        if theta:
            lr = config.actor_lr if sac.theta_lr is None else sac.theta_lr
            groups["theta"] = (theta, delayed(lr, max(sac.theta_delay_steps, sac.actor_delay_steps)))
        for name, (params, lr_or_schedule) in groups.items():
            self.register_optimizer(module_id=module_id, optimizer_name=name,
                                    optimizer=torch.optim.Adam(params, eps=1e-7, fused=True),
                                    params=params,
                                    lr_or_lr_schedule=lr_or_schedule)

    def compute_loss_for_module(self, *, module_id, config, batch, fwd_out):
        """SAC's losses, summed (`sac_losses`), from RLlib's forward pass. The SAC step calls
        `sac_losses` itself; this is RLlib's entry, for whoever computes the losses RLlib's way."""
        log_alpha = self.curr_log_alpha[module_id]
        critic_loss, actor_loss, alpha_loss = self.sac_losses(
            module_id, config, batch, fwd_out, log_alpha, self.anchor_weight(module_id) or None)
        self.log_losses(module_id, critic_loss, actor_loss, log_alpha.exp().detach())
        return actor_loss + critic_loss + alpha_loss

    def sac_losses(self, module_id, config, batch, fwd_out, log_alpha: torch.Tensor,
                   anchor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(The critics' loss, the actor's, the temperature's), as RLlib's continuous SAC loss
        computes them, from the module's training outputs, with log-alpha and the prior's anchor
        weight (None: no anchor) given. What it leaves out is the stock loss's per-step
        diagnostics (TD errors, Q statistics: a dozen logged tensors per step, ~1.5 ms of a
        ~10 ms update here).

        The critics' loss is both critics' Huber losses against the soft Bellman target; the
        actor's has the prior's anchor added when `anchor` is given; alpha enters both detached,
        and the temperature's loss sees log-alpha only."""
        alpha = log_alpha.exp().detach()
        q_next = fwd_out["q_target_next"] - alpha * fwd_out["logp_next_resampled"]
        target = (batch[Columns.REWARDS]
                  + config.gamma * (1.0 - batch[Columns.TERMINATEDS].float()) * q_next).detach()
        critic_loss = (functional.huber_loss(fwd_out[QF_PREDS], target)
                       + functional.huber_loss(fwd_out[QF_TWIN_PREDS], target))
        logp = fwd_out["logp_resampled"]
        actor_loss = (alpha * logp - fwd_out["q_curr"]).mean()
        if anchor is not None:
            actor_loss = actor_loss + anchor * self.anchor_loss(module_id, batch, fwd_out["q_curr"])
        alpha_loss = -(log_alpha * (logp.detach() + self.target_entropy[module_id])).mean()
        return critic_loss, actor_loss, alpha_loss

    def log_losses(self, module_id, critic_loss, actor_loss, alpha: torch.Tensor) -> None:
        """The actor's loss, the critics' summed loss and alpha (train.py's metrics.csv columns)."""
        self.metrics.log_dict({POLICY_LOSS_KEY: actor_loss, QF_LOSS_KEY: critic_loss,
                               "alpha_value": alpha[0]}, key=module_id, window=1)

    def _uncompiled_update(self, batch, **kwargs):
        """One SAC step (`sac_step.SACStep`, compiled with `runners.compile`) per
        `sac.batch_size` rows of `batch`, in order: the engine hands the learner all the updates
        of one sample as one minibatch (`LeagueSAC.update_learner`), so RLlib's per-minibatch
        bookkeeping runs once per sample instead of once per update."""
        training = self.training_settings()
        size = training.sac.batch_size // training.runners.learners
        if self.data_parallel():
            self._seed_draws(training.seed)
        lengths = sorted({len(module_batch[Columns.OBS]) for module_batch in batch.values()})
        if len(lengths) != 1 or lengths[0] % size:
            raise ValueError(f"the learner's batch ({lengths} rows per module) is not a whole "
                             f"number of {size}-row SAC batches")
        losses, finite = {}, []
        for module_id, module_batch in batch.items():
            if module_id not in self._steps:  # built at the first update: the optimizers exist
                self._steps[module_id] = SACStep(self, module_id, compiled=training.runners.compile)
            for start in range(0, lengths[0], size):
                *parts, alpha, finite_step = self._steps[module_id](
                    {key: value[start:start + size] for key, value in module_batch.items()})
                finite.append(finite_step)
            self.log_losses(module_id, parts[0], parts[1], alpha)
            losses[module_id] = sum(parts)
        if not torch.stack(finite).all():  # one host sync per call, not one per step
            logger.warning("non-finite gradients set to finite values (torch.nan_to_num)")
        return {}, losses, {}

    def _seed_draws(self, seed: int) -> None:
        """Seed this process's torch generator from (seed, rank, update call). RLlib seeds
        every learner alike, which would give each learner's share of a batch the same
        exploration noise; and the checkpoint holds only the first learner's state. Seeded
        from the call count, which every learner keeps alike and the checkpoint holds, each
        learner draws its own noise and a resumed run draws what the first run drew."""
        sequence = np.random.SeedSequence([seed, distributed.get_rank(), self._update_calls])
        torch.manual_seed(int(sequence.generate_state(1, np.uint64)[0] >> 1))
        self._update_calls += 1

    def anchored(self, module_id: str) -> bool:
        """Whether the module's actor loss has the prior's anchor at some point of the run."""
        training = self.training_settings()
        return module_id == "defender" and training.defender != "sac" and training.prior.anchor_weight > 0

    def anchor_weight(self, module_id: str) -> float:
        """`prior.anchor_weight`, decayed to the learner's env step (the one RLlib passed with
        the previous update call: a lag of one sample), for a defender with a prior."""
        if not self.anchored(module_id):
            return 0.0
        return self.training_settings().prior.anchor_at(getattr(self, "_env_steps", 0))

    def anchor_loss(self, module_id: str, batch, q_curr: torch.Tensor) -> torch.Tensor:
        """mean|Q| x the mean squared distance of the deterministic a_DRL from the prior action.

        The deterministic a_DRL (not the sampled one) so that the anchor pulls on the mean only
        and leaves the exploration noise to the entropy term. Scaled by the current |Q| (held
        constant), so a weight keeps its meaning as the critic's values grow (TD3+BC's rule).
        """
        training = self.training_settings()
        obs = batch[Columns.OBS]
        module = self.module[module_id]
        distance = (deterministic_a_drl(module, obs)
                    - module.prior_sample(obs, training.prior.clone_limit))
        return q_curr.detach().abs().mean() * distance.pow(2).sum(-1).mean()

    def training_settings(self) -> TrainingSettings:
        if not hasattr(self, "_training_settings"):
            self._training_settings = TrainingSettings.model_validate(
                self.config.arboids_train_config["training"])
        return self._training_settings

    # RLlib's learner state holds the modules and the optimizers but not SAC's log-alpha (a
    # learner attribute): without these two, every resume and every new league phase would
    # restart the entropy temperature at `initial_alpha`.
    def get_state(self, *args, **kwargs):
        state = super().get_state(*args, **kwargs)
        state["log_alpha"] = {mid: float(value.detach()) for mid, value in self.curr_log_alpha.items()}
        state["update_calls"] = self._update_calls
        return state

    def set_state(self, state) -> None:
        super().set_state(state)
        self._update_calls = state.get("update_calls", self._update_calls)
        for module_id, value in state.get("log_alpha", {}).items():
            with torch.no_grad():  # in place: the alpha optimizer holds this very tensor
                self.curr_log_alpha[module_id].fill_(value)

    def after_gradient_based_update(self, *, timesteps) -> None:
        # Learning-rate schedules only: SAC's targets follow every gradient step, so the SAC
        # step updates them, where RLlib's would once per `update()` call.
        Learner.after_gradient_based_update(self, timesteps=timesteps)
        self._env_steps = timesteps.get(NUM_ENV_STEPS_SAMPLED_LIFETIME, 0)


class LeagueSACConfig(SACConfig):
    """SACConfig plus the training settings `LeagueSAC.training_step` reads."""

    def __init__(self, algo_class=None):
        super().__init__(algo_class=algo_class or LeagueSAC)
        # {"training": TrainingSettings, "env": EnvConfig, "side", "total_steps"}, as JSON.
        self.arboids_train_config: dict = {}

    def get_multi_rl_module_spec(self, *args, inference_only: bool = False, **kwargs):
        # RLlib leaves user-given per-module specs as they are; mark them inference-only for
        # the env runner so that it builds the actor only (no critics, lighter weight sync).
        spec = super().get_multi_rl_module_spec(*args, inference_only=inference_only, **kwargs)
        if inference_only:
            for module_spec_ in spec.rl_module_specs.values():
                module_spec_.inference_only = True
        return spec


class LeagueSAC(SAC):
    @classmethod
    def get_default_config(cls) -> LeagueSACConfig:
        return LeagueSACConfig()

    def setup(self, config):
        plan = config.arboids_train_config
        self.settings = TrainingSettings.model_validate(plan["training"])
        self.env_config = EnvConfig(**plan["env"])
        self.side: Side = plan["side"]
        self.total_steps: int = plan["total_steps"]
        torch.set_num_threads(self.settings.runners.torch_threads)
        super().setup(config)
        self.replay = FlatReplay(self.settings.sac.buffer_size, seed=self.settings.seed)
        self.env_steps = 0
        self.updates = 0
        self.seconds = {"learner": 0.0}
        self._update_debt = 0.0
        self._pushed_runner_settings = None
        self.prior_fit: dict[str, float] = {}
        self._averaged = None  # `sac.eval_polyak`'s module, made at the first iteration
        self._module_copy, self._module_copy_stale = None, True  # several learners' copy

    def start_at_prior(self) -> None:
        """A fresh defender learner's start, when `prior.clone_steps` asks for it: a_DRL cloned
        onto the Boids prior (`prior.clone_prior`), on the learner and the env runner. Called by
        whoever knows the learner is new (not restored from a checkpoint), before it acts."""
        if not self.settings.prior.clone_steps or self.side != "defender":
            return
        start_env = self.env_config.model_copy(update={"agility": self.agility_range()})
        self.prior_fit = clone_prior(self.learner_module(), start_env,
                                     self.settings.prior, self.settings.seed)
        self.push_learner_module()

    def learner_module(self):
        """The learner's (full, trained) module. With several learners (`runners.learners`),
        a copy in this process of the first one's, refreshed when it is asked for after an
        update; after changing it in place, `push_learner_module` hands it to the learners."""
        if self.learner_group.is_local:
            return self.learner_group._learner.module[self.side]
        if self._module_copy is None:
            spec = copy.copy(self.config.rl_module_spec.rl_module_specs[self.side])
            spec.inference_only = False
            # Its initial weights are overwritten at once; drawing them must not move the
            # process's generator, which a checkpoint holds (exact resume).
            with torch.random.fork_rng(devices=[]):
                self._module_copy = spec.build()
                self._module_copy.make_target_networks()
        if self._module_copy_stale:
            self._module_copy.set_state(self.learner_group.get_weights([self.side])[self.side])
            self._module_copy_stale = False
        return self._module_copy

    def push_learner_module(self) -> None:
        """Hand `learner_module()`, changed in place, to the remote learners (nothing to do for
        a learner in this process: it is that module), then to the env runner."""
        if not self.learner_group.is_local:
            self.learner_group.set_weights({self.side: self._module_copy.get_state()})
        self.env_runner_group.sync_weights(from_worker_or_learner_group=self.learner_group,
                                           policies=[self.side], inference_only=True)

    def policy_module(self):
        """The module to deploy (evaluate, snapshot, add to a pool): the Polyak average of the
        learner's weights when `sac.eval_polyak` is set, else the learner's module itself.
        Before the first iteration the average equals the learner's weights, and this is the
        learner's module too."""
        return self.learner_module() if self._averaged is None else self._averaged

    def step(self):
        """One iteration (`train()`): `training_step` until `runners.steps_per_iteration` env
        steps, then the Polyak average moves once, so that `eval_polyak` means the same for
        any `envs_per_runner`."""
        polyak = self.settings.sac.eval_polyak
        if polyak and self._averaged is None:
            # Made here, not in setup: the average then starts from whatever the learner
            # starts at (a prior clone, a warm start, a restored checkpoint).
            self._averaged = copy.deepcopy(self.learner_module())
        result = super().step()
        if polyak:
            polyak_update(self._averaged.state_dict(), self.learner_module().state_dict(), polyak)
        return result

    def agility_range(self) -> tuple[float, float]:
        """The curriculum's per-episode agility range at the learner's current step."""
        return agility_range(self.settings.curriculum, self.env_config, self.env_steps, self.total_steps)

    # ---- one training step ------------------------------------------------------------------
    def training_step(self) -> None:
        sac = self.settings.sac
        self._push_runner_settings()
        with self.metrics.log_time((TIMERS, ENV_RUNNER_SAMPLING_TIMER)):
            sample = self.env_runner.sample()
        self.metrics.aggregate([self.env_runner.get_metrics()], key=ENV_RUNNER_RESULTS)
        self.env_steps += sample.env_steps
        self.replay.add(replay_rows(sample.transitions, sac.bootstrap_truncation))

        if self.env_steps < sac.warmup_steps or len(self.replay) < sac.batch_size:
            return
        self._update_debt += sample.env_steps * sac.updates_per_step
        count = int(self._update_debt)
        self._update_debt -= count
        if not count:
            return
        with self.metrics.log_time((TIMERS, LEARNER_UPDATE_TIMER)):
            started = time.perf_counter()
            results = self.update_learner(count)
            self.env_runner_group.sync_weights(from_worker_or_learner_group=self.learner_group,
                                               policies=[self.side], inference_only=True)
            self.seconds["learner"] += time.perf_counter() - started
        self.updates += count
        self.metrics.aggregate(results, key=LEARNER_RESULTS)

    def update_learner(self, count: int) -> list[dict]:
        """`count` gradient steps, each on its own replay batch, in one learner call.

        The batches are drawn at once (uniform with replacement, as `count` separate draws
        would be: the buffer does not change in between) and reach the learner as one
        minibatch, which it splits into SAC batches (`LeagueSACLearner._uncompiled_update`), so
        RLlib's per-call and per-minibatch overhead (tensor conversion, slicing, metrics) is
        paid once.
        """
        rows = count * self.settings.sac.batch_size
        batch = MultiAgentBatch({self.side: SampleBatch(self.replay.sample(rows))}, env_steps=rows)
        self._module_copy_stale = True
        # With several learners, RLlib hands each an equal, contiguous share of the rows.
        return self.learner_group.update(
            batch=batch, minibatch_size=rows // self.settings.runners.learners, num_epochs=1,
            shuffle_batch_per_epoch=False, timesteps={NUM_ENV_STEPS_SAMPLED_LIFETIME: self.env_steps})

    def _push_runner_settings(self) -> None:
        """Warm-up exploration and curriculum range on the env runner, when they change."""
        sac = self.settings.sac
        uniform = self.env_steps < sac.warmup_steps and sac.warmup_actions == "uniform"
        agility = self.agility_range()
        if self._pushed_runner_settings != (uniform, agility):
            self.env_runner.set_uniform_exploration(uniform)
            self.env_runner.set_agility(*agility)
            self._pushed_runner_settings = (uniform, agility)

    # ---- checkpoints ------------------------------------------------------------------------
    def get_state(self, *args, **kwargs):
        state = super().get_state(*args, **kwargs)
        averaged = None if self._averaged is None else {
            key: value.to("cpu", copy=True) for key, value in self._averaged.state_dict().items()}
        # The process's torch generator drives exploration and the losses' samples: with it
        # (and the env runner's generators, in its own state) a resumed run continues exactly.
        state["arboids"] = {"env_steps": self.env_steps, "updates": self.updates,
                            "update_debt": self._update_debt, "replay": self.replay.get_state(),
                            "torch_rng": torch.get_rng_state(), "averaged": averaged}
        return state

    def set_state(self, state) -> None:
        super().set_state(state)
        if "arboids" in state:
            ours = state["arboids"]
            self.env_steps, self.updates = ours["env_steps"], ours["updates"]
            self._update_debt = ours["update_debt"]
            self.replay.set_state(ours["replay"])
            torch.set_rng_state(ours["torch_rng"])
            self._pushed_runner_settings = None
            self._module_copy_stale = True
            # None (a checkpoint from before the first iteration, or of a run without the
            # average): it starts afresh from the restored weights at the next iteration.
            averaged = ours.get("averaged") if self.settings.sac.eval_polyak else None
            self._averaged = None
            if averaged is not None:
                self._averaged = copy.deepcopy(self.learner_module())
                self._averaged.load_state_dict(averaged)


def build_config(settings: TrainingSettings, *, env: EnvConfig, side: Side, total_steps: int,
                 opponents: list[dict], sampling: dict | None = None,
                 win_history: dict | None = None) -> LeagueSACConfig:
    """The algorithm config of one learner.

    opponents: the frozen pool, [{"name", "kind", "path"}] (path None for scripted kinds).
    sampling: how each episode draws its opponent (`FrozenOpponents` keywords: mode,
    weighting, k, window, ensemble, shares); default uniform over the pool.
    """
    if side not in ROLES:
        raise ValueError(f"side must be one of {ROLES}, got {side!r}")
    kind = learner_kind(settings, side)
    sac, runners = settings.sac, settings.runners
    device = learner_device(runners.device)
    config = (
        LeagueSACConfig()
        .environment(env_config=runner_env_config(env, side, kind, opponents,
                                                  sampling or {"mode": "uniform"}, win_history),
                     normalize_actions=False, clip_actions=False)
        .framework("torch")
        .env_runners(env_runner_cls=BatchedEnvRunner, num_env_runners=0,
                     num_envs_per_env_runner=runners.envs_per_runner,
                     rollout_fragment_length=runners.rollout_fragment_length)
        # One learner runs in this process (RLlib's num_learners=0); several run as Ray actors.
        .learners(num_learners=0 if runners.learners == 1 else runners.learners,
                  learner_class=LeagueSACLearner,
                  num_gpus_per_learner=1 if device == "cuda" else 0)
        .multi_agent(policies={side}, policy_mapping_fn=lambda agent_id, *a, **kw: side,
                     policies_to_train=[side])
        .rl_module(rl_module_spec=MultiRLModuleSpec(rl_module_specs={
            side: module_spec(kind, settings.model.model_dump(), env.n_defenders)}))
        .training(actor_lr=sac.actor_lr, critic_lr=sac.critic_lr, alpha_lr=sac.alpha_lr,
                  gamma=sac.gamma, tau=sac.tau, initial_alpha=sac.initial_alpha,
                  target_entropy=sac.target_entropy, twin_q=True, n_step=1,
                  train_batch_size_per_learner=sac.batch_size // runners.learners,
                  num_steps_sampled_before_learning_starts=sac.warmup_steps,
                  # Unused (training_step replays from FlatReplay); SAC's validation wants one.
                  replay_buffer_config={"type": "MultiAgentEpisodeReplayBuffer", "capacity": 1})
        .reporting(min_time_s_per_iteration=0,
                   min_sample_timesteps_per_iteration=runners.steps_per_iteration)
        .debugging(seed=settings.seed)
    )
    # A TrainConfig is a TrainingSettings with more fields; the learner reads only these.
    training = settings.model_dump(mode="json", include=set(TrainingSettings.model_fields))
    config.arboids_train_config = {"training": training,
                                   "env": env.model_dump(mode="json"), "side": side,
                                   "total_steps": total_steps}
    return config


def build_algorithm(settings: TrainingSettings, **plan) -> LeagueSAC:
    """`build_config(settings, **plan).build_algo()`."""
    return build_config(settings, **plan).build_algo()
