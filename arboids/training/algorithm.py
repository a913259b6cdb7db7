"""The RLlib SAC algorithm that trains one side of the target-defense game.

    algo = build_algorithm(cfg, defender="arboids", attacker="apf", train_side="defender")
    algo.train()                      # one RLlib iteration (>= runners.steps_per_iteration env steps)
    algo.env_steps, algo.updates      # this run's counters (restored with checkpoints)
    algo.learner_module("defender")   # the learner's module (take snapshots from it)

`build_algorithm(cfg: TrainConfig, *, defender: str | None = None, attacker: str | None = None,
train_side: "defender" | "attacker" = "defender") -> LeagueSAC`: RLlib's new API stack with
two modules, "defender" (all `defender_i` agents share it: parameter sharing) and "attacker";
`train_side` names the one in `policies_to_train`, the other is frozen. Kinds default to
`cfg.defender` and `cfg.attacker` (see `arboids.policies.kinds`). `set_module_weights` loads a
snapshot's state into a module on the learner and every env runner (for frozen opponents).

`LeagueSAC` is RLlib's `SAC` with its own `training_step` (RLLIB-NOTES' throughput levers):
- one flat numpy replay per trained module (`replay.FlatReplay`), filled from the sampled
  episodes with only the trained module's agents: the frozen side is never replayed, which is
  what restricting `modules_to_sample` does for the stock buffer;
- the learner receives a ready `MultiAgentBatch` (no learner connector, no episode objects);
- `updates_per_step` gradient updates per sampled env step (fractions carried over);
- a random warm-up of `warmup_steps` env steps (uniform stored actions) before learning;
- the agility curriculum pushed to every env runner's envs whenever its range changes.
The learner is RLlib's `SACTorchLearner` with four changes (`LeagueSACLearner`): scripted
modules get no optimizers (the torch learner treats every nn.Module as trainable); ARBoids' theta
adapter may get its own optimizer (`sac.theta_lr`, `sac.theta_delay_steps`); one backward pass
per update instead of one per optimizer; and only trained modules get the soft target update
after each step (the stock learner updates every module's targets, which costs time and nudges
a frozen module's targets by float rounding). The target
update runs every gradient step (SAC's default `target_network_update_freq=0`).
`get_state` / `set_state` add the counters and the replay buffers, so a checkpoint written
with `save_to_path` resumes the step count, buffer, weights, optimizers and curriculum.
"""

from __future__ import annotations

from typing import Literal

import torch
from ray.rllib.algorithms.sac import SAC, SACConfig
from ray.rllib.algorithms.sac.torch.sac_torch_learner import SACTorchLearner
from ray.rllib.core import ALL_MODULES
from ray.rllib.core.learner.learner import Learner
from ray.rllib.core.learner.utils import update_target_network
from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
from ray.rllib.execution.rollout_ops import synchronous_parallel_sample
from ray.rllib.policy.sample_batch import MultiAgentBatch, SampleBatch
from ray.rllib.utils.metrics import (
    ENV_RUNNER_RESULTS,
    ENV_RUNNER_SAMPLING_TIMER,
    LEARNER_RESULTS,
    LEARNER_UPDATE_TIMER,
    NUM_ENV_STEPS_SAMPLED_LIFETIME,
    TD_ERROR_KEY,
    TIMERS,
)

from arboids.policies.kinds import SIDES, module_spec
from arboids.policies.sac import SACModule

from .config import TrainConfig
from .env import ATTACKER, DefenseMultiAgentEnv
from .replay import FlatReplay, transitions


def agent_to_module(agent_id: str, episode=None, **kwargs) -> str:
    return "attacker" if agent_id == ATTACKER else "defender"


class LeagueSACLearner(SACTorchLearner):
    def rl_module_is_compatible(self, module) -> bool:
        return isinstance(module, SACModule)

    def configure_optimizers_for_module(self, module_id, config=None) -> None:
        """SAC's four Adam optimizers (as the stock learner: "qf", "qf_twin", "policy", "alpha"),
        plus "theta" for ARBoids' adapter when `sac.theta_lr` or `sac.theta_delay_steps` is set.

        Adam moves every parameter by about one learning rate per step whatever the gradient's
        size, so at the actor's rate theta runs to 0 or 1 within ~1k updates, on the sign of an
        untrained critic. `theta_lr` slows the adapter, and `theta_delay_steps` holds it still
        (lr 0) until that many env steps have been sampled, so the critic learns first.
        """
        module = self._module[module_id]
        sac = TrainConfig.model_validate(self.config.arboids_train_config).sac
        separate_theta = hasattr(module, "theta_parameters") and (
            sac.theta_lr is not None or sac.theta_delay_steps > 0)
        theta = list(module.theta_parameters()) if separate_theta else []
        theta_ids = {id(p) for p in theta}
        actor = [p for p in self.get_parameters(module.pi_encoder) + self.get_parameters(module.pi)
                 if id(p) not in theta_ids]
        groups = {
            "qf": (self.get_parameters(module.qf_encoder) + self.get_parameters(module.qf),
                   config.critic_lr),
            "qf_twin": (self.get_parameters(module.qf_twin_encoder) + self.get_parameters(module.qf_twin),
                        config.critic_lr),
            "policy": (actor, config.actor_lr),
            "alpha": ([self.curr_log_alpha[module_id]], config.alpha_lr),
        }
        if theta:
            lr = config.actor_lr if sac.theta_lr is None else sac.theta_lr
            delay = sac.theta_delay_steps
            groups["theta"] = (theta, [[0, 0.0], [delay, 0.0], [delay + 1, lr]] if delay else lr)
        for name, (params, lr_or_schedule) in groups.items():
            self.register_optimizer(module_id=module_id, optimizer_name=name,
                                    optimizer=torch.optim.Adam(params, eps=1e-7), params=params,
                                    lr_or_lr_schedule=lr_or_schedule)

    def compute_gradients(self, loss_per_module, **kwargs):
        """One backward pass of each module's total loss, where the stock learner runs one per
        optimizer (four per module, the graph retained in between).

        The SAC losses touch disjoint parameters (the critics' target is detached, `q_curr` is
        built with the critics frozen, alpha enters the actor loss detached and the alpha loss
        sees only log-alpha), so the summed loss gives every optimizer the same gradients.
        """
        self._temp_losses.clear()
        for module_id in set(loss_per_module) - {ALL_MODULES}:
            for _, optimizer in self.get_optimizers_for_module(module_id):
                optimizer.zero_grad(set_to_none=True)
            loss_per_module[module_id].backward()
        return {pid: p.grad for pid, p in self._params.items() if p.grad is not None}

    def after_gradient_based_update(self, *, timesteps) -> None:
        Learner.after_gradient_based_update(self, timesteps=timesteps)
        for module_id in self.module.keys():
            if not self.should_module_be_updated(module_id):
                continue
            module = self.module[module_id].unwrapped()
            for main, target in module.get_target_network_pairs():
                update_target_network(main_net=main, target_net=target,
                                      tau=self.config.get_config_for_module(module_id).tau)


class LeagueSACConfig(SACConfig):
    """SACConfig plus the training settings `LeagueSAC.training_step` reads."""

    def __init__(self, algo_class=None):
        super().__init__(algo_class=algo_class or LeagueSAC)
        self.arboids_train_config: dict = {}

    def get_multi_rl_module_spec(self, *args, inference_only: bool = False, **kwargs):
        # RLlib leaves user-given per-module specs as they are; mark them inference-only for
        # the env runners so that those build actors only (no critics, lighter weight sync).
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
        self.train_config = TrainConfig.model_validate(config.arboids_train_config)
        torch.set_num_threads(self.train_config.runners.torch_threads)
        super().setup(config)
        sac = self.train_config.sac
        self.replays = {mid: FlatReplay(sac.buffer_size, seed=self.train_config.seed)
                        for mid in self.config.policies_to_train}
        self.env_steps = 0
        self.updates = 0
        self._update_debt = 0.0
        self._pushed_runner_settings = None

    def learner_module(self, module_id: str):
        """The learner's (full, trained) copy of a module."""
        return self.learner_group._learner.module[module_id]

    # ---- one training step ------------------------------------------------------------------
    def training_step(self) -> None:
        sac = self.train_config.sac
        self._push_runner_settings()
        with self.metrics.log_time((TIMERS, ENV_RUNNER_SAMPLING_TIMER)):
            episodes, runner_results = synchronous_parallel_sample(
                worker_set=self.env_runner_group, concat=True,
                sample_timeout_s=self.config.sample_timeout_s,
                _uses_new_env_runners=True, _return_metrics=True,
            )
        self.metrics.aggregate(runner_results, key=ENV_RUNNER_RESULTS)
        steps = sum(episode.env_steps() for episode in episodes)
        self.env_steps += steps
        for module_id, replay in self.replays.items():
            replay.add(transitions(episodes, module_id, sac.bootstrap_truncation))

        if self.env_steps < sac.warmup_steps or min(map(len, self.replays.values())) < sac.batch_size:
            return
        self._update_debt += steps * sac.updates_per_step
        count = int(self._update_debt)
        self._update_debt -= count
        with self.metrics.log_time((TIMERS, LEARNER_UPDATE_TIMER)):
            for _ in range(count):
                batch = MultiAgentBatch(
                    {mid: SampleBatch(replay.sample(sac.batch_size)) for mid, replay in self.replays.items()},
                    env_steps=sac.batch_size,
                )
                results = self.learner_group.update(
                    batch=batch, timesteps={NUM_ENV_STEPS_SAMPLED_LIFETIME: self.env_steps})
        self.updates += count
        if count:
            for result in results:  # per-sample TD errors only matter to prioritized replay
                for module_results in result.values():
                    module_results.pop(TD_ERROR_KEY, None)
            self.metrics.aggregate(results, key=LEARNER_RESULTS)
            self.env_runner_group.sync_weights(
                from_worker_or_learner_group=self.learner_group,
                policies=list(self.replays), inference_only=True,
            )

    def _push_runner_settings(self) -> None:
        """Warm-up exploration and curriculum range on every env runner, when they change."""
        uniform = self.env_steps < self.train_config.sac.warmup_steps
        agility = self.train_config.agility_range(self.env_steps)
        if self._pushed_runner_settings == (uniform, agility):
            return
        trained = list(self.replays)

        def apply(runner):
            for module_id in trained:
                runner.module[module_id].uniform_exploration = uniform
            for env in runner.env.envs:
                env.unwrapped.set_agility(*agility)

        self.env_runner_group.foreach_env_runner(apply, local_env_runner=True)
        self._pushed_runner_settings = (uniform, agility)

    # ---- checkpoints ------------------------------------------------------------------------
    def get_state(self, *args, **kwargs):
        state = super().get_state(*args, **kwargs)
        state["arboids"] = {
            "env_steps": self.env_steps, "updates": self.updates, "update_debt": self._update_debt,
            "replays": {mid: replay.get_state() for mid, replay in self.replays.items()},
        }
        return state

    def set_state(self, state) -> None:
        super().set_state(state)
        if "arboids" in state:
            ours = state["arboids"]
            self.env_steps, self.updates = ours["env_steps"], ours["updates"]
            self._update_debt = ours["update_debt"]
            for module_id, replay_state in ours["replays"].items():
                self.replays[module_id].set_state(replay_state)
            self._pushed_runner_settings = None


def build_config(cfg: TrainConfig, *, defender: str | None = None, attacker: str | None = None,
                 train_side: Literal["defender", "attacker"] = "defender") -> LeagueSACConfig:
    defender, attacker = defender or cfg.defender, attacker or cfg.attacker
    for side, kind in (("defender", defender), ("attacker", attacker)):
        if SIDES[kind] != side:
            raise ValueError(f"{kind!r} is not a {side} policy")
    model = cfg.model.model_dump()
    n = cfg.env.n_defenders
    sac, runners = cfg.sac, cfg.runners
    config = (
        LeagueSACConfig()
        .environment(DefenseMultiAgentEnv, env_config=cfg.env.model_dump(mode="json"),
                     normalize_actions=False, clip_actions=False)
        .framework("torch")
        .env_runners(num_env_runners=runners.num_env_runners,
                     num_envs_per_env_runner=runners.envs_per_runner,
                     rollout_fragment_length=runners.rollout_fragment_length,
                     batch_mode="truncate_episodes")
        .learners(num_learners=0, learner_class=LeagueSACLearner)
        .multi_agent(policies={"defender", "attacker"}, policy_mapping_fn=agent_to_module,
                     policies_to_train=[train_side])
        .rl_module(rl_module_spec=MultiRLModuleSpec(rl_module_specs={
            "defender": module_spec(defender, model, n), "attacker": module_spec(attacker, model, n)}))
        .training(actor_lr=sac.actor_lr, critic_lr=sac.critic_lr, alpha_lr=sac.alpha_lr,
                  gamma=sac.gamma, tau=sac.tau, initial_alpha=sac.initial_alpha,
                  target_entropy=sac.target_entropy, twin_q=True, n_step=1,
                  train_batch_size_per_learner=sac.batch_size,
                  num_steps_sampled_before_learning_starts=sac.warmup_steps,
                  # Unused (training_step replays from FlatReplay); SAC's validation wants one.
                  replay_buffer_config={"type": "MultiAgentEpisodeReplayBuffer", "capacity": 1})
        .reporting(min_time_s_per_iteration=0,
                   min_sample_timesteps_per_iteration=runners.steps_per_iteration)
        .debugging(seed=cfg.seed)
    )
    config.arboids_train_config = cfg.model_dump(mode="json")
    return config


def build_algorithm(cfg: TrainConfig, *, defender: str | None = None, attacker: str | None = None,
                    train_side: Literal["defender", "attacker"] = "defender") -> LeagueSAC:
    return build_config(cfg, defender=defender, attacker=attacker, train_side=train_side).build_algo()


def set_module_weights(algo: LeagueSAC, module_id: str, state: dict) -> None:
    """Load `state` (e.g. `torch.load` of a snapshot's module.pt) into a module everywhere."""
    algo.learner_module(module_id).load_state_dict(state, strict=False)
    weights = {module_id: algo.learner_module(module_id).get_state(inference_only=True)}
    algo.env_runner_group.foreach_env_runner(
        lambda runner: runner.module[module_id].set_state(weights[module_id]), local_env_runner=True)
