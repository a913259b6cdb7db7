"""Training throughput: RLlib pipeline (LeagueSAC) vs a plain PyTorch SAC loop, one run.

Both train the same module (same network, batch size and update-to-data ratio, from the
config) against APF; each first fills its replay (untimed), then runs for `--seconds`:
    rllib  `algo.train()` iterations: env runner + connectors + flat replay + Learner
    torch  a CleanRL-style loop: batched core env (envs_per_runner rows), the module's own
           forward passes, three Adam backward passes (critics, actor, alpha), Polyak targets
Usage:
    python benchmarks/train_throughput.py [--config configs/quick.yaml] [--seconds 60] [--json]
    --stock-step   measure RLlib's stock SAC training_step (episode replay buffer, learner
                   connector) instead of LeagueSAC's, with the same modules (a lever's baseline)
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import ray
import torch
from arboids.envs import core
from arboids.envs.outcomes import Outcome
from arboids.envs.rollout import apf_attacker
from arboids.policies.kinds import module_spec
from ray.rllib.algorithms.dqn.dqn import calculate_rr_weights
from ray.rllib.algorithms.sac import SAC
from ray.rllib.core.columns import Columns
from ray.rllib.utils.metrics import ENV_RUNNER_RESULTS, NUM_ENV_STEPS_SAMPLED_LIFETIME

from arboids.training.algorithm import LeagueSAC, build_config
from arboids.training.config import TrainConfig, load_config
from arboids.training.replay import FlatReplay


class StockStepSAC(LeagueSAC):
    """LeagueSAC's modules and learner with RLlib's own SAC training_step (episode replay
    buffer, learner connector; `training_intensity` sets the same update-to-data ratio)."""

    def training_step(self):
        SAC.training_step(self)
        self.env_steps = self.metrics.peek((ENV_RUNNER_RESULTS, NUM_ENV_STEPS_SAMPLED_LIFETIME), default=0)
        if self.env_steps >= self.config.num_steps_sampled_before_learning_starts:
            self.updates += calculate_rr_weights(self.config)[1]


def rllib_rates(cfg: TrainConfig, seconds: float, stock_step: bool) -> dict:
    config = build_config(cfg)
    if stock_step:
        config.algo_class = StockStepSAC
        config.training(replay_buffer_config={"type": "MultiAgentEpisodeReplayBuffer",
                                              "capacity": cfg.sac.buffer_size},
                        training_intensity=cfg.sac.updates_per_step * cfg.sac.batch_size)
    algo = config.build_algo()
    try:
        while algo.updates == 0:
            algo.train()
        start, steps, updates = time.perf_counter(), algo.env_steps, algo.updates
        while time.perf_counter() - start < seconds:
            algo.train()
        elapsed = time.perf_counter() - start
        return {"env_steps_per_s": (algo.env_steps - steps) / elapsed,
                "updates_per_s": (algo.updates - updates) / elapsed}
    finally:
        algo.stop()


def sac_update(module, optimizers, log_alpha, batch, cfg: TrainConfig) -> None:
    sac = cfg.sac
    out = module.forward_train(batch)
    alpha = log_alpha.exp().detach()
    q_next = out["q_target_next"] - alpha * out["logp_next_resampled"]
    target = (batch[Columns.REWARDS] + sac.gamma * (1 - batch[Columns.TERMINATEDS]) * q_next).detach()
    huber = torch.nn.HuberLoss()
    critic_loss = huber(out["qf_preds"], target) + huber(out["qf_twin_preds"], target)
    actor_loss = (alpha * out["logp_resampled"] - out["q_curr"]).mean()
    alpha_loss = -(log_alpha * (out["logp_resampled"].detach() + sac.target_entropy)).mean()
    for optimizer in optimizers:
        optimizer.zero_grad(set_to_none=True)
    (critic_loss + actor_loss + alpha_loss).backward()
    for optimizer in optimizers:
        optimizer.step()
    with torch.no_grad():
        for main, target_net in module.get_target_network_pairs():
            for p, tp in zip(main.parameters(), target_net.parameters()):
                tp.mul_(1 - sac.tau).add_(p, alpha=sac.tau)


def torch_rates(cfg: TrainConfig, seconds: float) -> dict:
    sac, env = cfg.sac, cfg.env
    module = module_spec(cfg.defender, cfg.model.model_dump(), env.n_defenders).build()
    module.make_target_networks()
    log_alpha = torch.zeros(1, requires_grad=True)
    params = lambda *parts: [p for part in parts for p in part.parameters()]  # noqa: E731
    optimizers = [torch.optim.Adam(params(module.qf_encoder, module.qf, module.qf_twin_encoder,
                                          module.qf_twin), lr=sac.critic_lr),
                  torch.optim.Adam(params(module.pi_encoder, module.pi), lr=sac.actor_lr),
                  torch.optim.Adam([log_alpha], lr=sac.alpha_lr)]
    rng = np.random.default_rng(cfg.seed)
    rows = cfg.runners.envs_per_runner
    replay = FlatReplay(sac.buffer_size, cfg.seed)
    env_cfg = env.model_copy(update={"agility": cfg.agility_range(0)})
    state, obs = core.reset(env_cfg, rng, rows)

    def env_step():
        nonlocal state, obs
        flat = torch.from_numpy(obs.defender.reshape(-1, obs.defender.shape[-1]))
        with torch.no_grad():
            out = module.forward_exploration({Columns.OBS: flat})
        executed = out[Columns.ACTIONS_FOR_ENV].numpy().reshape(rows, env.n_defenders, 2)
        actions = np.concatenate([executed, apf_attacker(obs.attacker)[:, None]], 1)
        result = core.step(env_cfg, state, actions, core.sample_noise(env_cfg, rng, rows))
        ended = result.outcome != Outcome.RUNNING
        terminal = ended & ~(sac.bootstrap_truncation & (result.outcome == Outcome.TIMEOUT))
        n = env.n_defenders
        replay.add({Columns.OBS: flat.numpy(), Columns.ACTIONS: out[Columns.ACTIONS].numpy(),
                    Columns.REWARDS: result.defender_reward.reshape(-1).astype(np.float32),
                    Columns.NEXT_OBS: result.obs.defender.reshape(rows * n, -1),
                    Columns.TERMINATEDS: np.repeat(terminal, n).astype(np.float32)})
        state, obs = core.reset_done(env_cfg, result, rng)

    def update():
        batch = {k: torch.from_numpy(v) for k, v in replay.sample(sac.batch_size).items()}
        sac_update(module, optimizers, log_alpha, batch, cfg)

    while len(replay) < sac.batch_size:
        env_step()
    start, steps, updates, debt = time.perf_counter(), 0, 0, 0.0
    while time.perf_counter() - start < seconds:
        env_step()
        steps += rows
        debt += rows * sac.updates_per_step
        while debt >= 1:
            update()
            updates += 1
            debt -= 1
    elapsed = time.perf_counter() - start
    return {"env_steps_per_s": steps / elapsed, "updates_per_s": updates / elapsed}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--config", type=Path, default=Path("configs/quick.yaml"))
    parser.add_argument("--seconds", type=float, default=60.0, help="timed seconds per pipeline")
    parser.add_argument("--stock-step", action="store_true")
    parser.add_argument("--envs", type=int, default=None,
                        help="vectorised envs per runner (default: the config's runners.envs_per_runner)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    cfg = load_config(args.config)
    # Both pipelines start learning after one batch of transitions.
    cfg = cfg.model_copy(update={"sac": cfg.sac.model_copy(update={"warmup_steps": 0})})
    if args.envs is not None:
        if args.envs < 1:
            parser.error(f"--envs must be at least 1, got {args.envs}")
        runners = cfg.runners.model_copy(update={"envs_per_runner": args.envs})
        cfg = cfg.model_copy(update={"runners": runners})
    torch.manual_seed(cfg.seed)
    torch.set_num_threads(cfg.runners.torch_threads)  # both pipelines (LeagueSAC sets it too)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    rllib = rllib_rates(cfg, args.seconds, args.stock_step)
    plain = torch_rates(cfg, args.seconds)
    ray.shutdown()
    report = {
        "rllib_updates_per_s": rllib["updates_per_s"],
        "torch_updates_per_s": plain["updates_per_s"],
        "ratio": rllib["updates_per_s"] / plain["updates_per_s"],
        "rllib_env_steps_per_s": rllib["env_steps_per_s"],
        "torch_env_steps_per_s": plain["env_steps_per_s"],
        "settings": {"config": str(args.config), "policy": cfg.defender, "hidden": cfg.model.hidden,
                     "batch_size": cfg.sac.batch_size, "updates_per_step": cfg.sac.updates_per_step,
                     "n_defenders": cfg.env.n_defenders, "envs_per_runner": cfg.runners.envs_per_runner,
                     "rollout_fragment_length": cfg.runners.rollout_fragment_length,
                     "seconds": args.seconds, "stock_step": args.stock_step,
                     "torch_threads": torch.get_num_threads()},
    }
    if args.json:
        print(json.dumps(report))
    else:
        for key, value in report.items():
            print(f"{key:>24}: {value:.3f}" if isinstance(value, float) else f"{key:>24}: {value}")


if __name__ == "__main__":
    main()
