"""Training throughput of the engine (`arboids.training`), one run, one box.

Default mode: the engine against a plain PyTorch SAC loop on the same settings (the ratio of
their update rates shows what RLlib's machinery costs):
    rllib  `algo.train()` iterations: batched env runner, flat replay, RLlib's SAC Learner
    torch  a CleanRL-style loop: the batched core (envs_per_runner rows), the module's own
           forward passes, one backward pass (critics + actor + alpha), Polyak targets
`--end-to-end`: the engine's env steps per second against the old path (the last commit before
the batched engine, run from `git archive` in a subprocess), with the split of the engine's
time per env step (policy forward, opponent inference, simulator, learner) and the
learner-only limit: the learner's update rate (replay batch -> `learner_group.update`) divided
by the updates per env step, the rate at which sampling would cost nothing.
Each measurement first fills a batch of replay (untimed), then runs for `--seconds`.
`--repeats N` alternates the engine's and the old path's measurements N times and reports the
medians (the speedup: the median of the rounds' ratios), so that a shared host's drift in speed
falls on both alike.
`--learner-only --learners 1,2`: the learner's own update rate (as in the learner-only limit)
with each number of learners (`runners.learners`; more than one runs the eager update),
alternated `--repeats` times, with the medians and the ratio to the first.
`--profile`: where the learner's update spends its time. The learner-only loop runs under
`torch.profiler` for `--seconds` (after a warm-up, which also compiles a compiled learner), and
the top operations by their own CPU time are printed, with the number of updates to divide by.
Usage:
    python benchmarks/train_throughput.py [--config configs/quick.yaml] [--seconds 60] [--json]
    python benchmarks/train_throughput.py --end-to-end [--repeats 3] [--old-rev 6209106] [--json]
    python benchmarks/train_throughput.py --learner-only --learners 1,2 [--config configs/paper.yaml]
    python benchmarks/train_throughput.py --profile [--seconds 10]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tarfile
import tempfile
import textwrap
import time
from pathlib import Path

import numpy as np
import ray
import torch
from arboids.envs import core
from arboids.envs.observations import A_APF
from arboids.envs.outcomes import Outcome
from arboids.policies.kinds import module_spec
from ray.rllib.core.columns import Columns

from arboids.training.config import TrainConfig, load_config
from arboids.training.replay import FlatReplay
from arboids.training.train import build_trainer

REPO = Path(__file__).resolve().parents[1]
OLD_REV = "6209106"  # the last commit with the per-episode RLlib env runner path


def filled_engine(cfg: TrainConfig):
    algo = build_trainer(cfg)
    while algo.updates == 0:
        algo.train()
    return algo


def engine_rates(cfg: TrainConfig, seconds: float) -> dict:
    """End-to-end env steps/s and updates/s of `algo.train()`, with the time split per env step."""
    algo = filled_engine(cfg)
    try:
        runner = algo.env_runner
        before = {**runner.seconds, **algo.seconds}
        start, steps, updates = time.perf_counter(), algo.env_steps, algo.updates
        while time.perf_counter() - start < seconds:
            algo.train()
        elapsed = time.perf_counter() - start
        steps, updates = algo.env_steps - steps, algo.updates - updates
        spent = {k: v - before[k] for k, v in {**runner.seconds, **algo.seconds}.items()}
        split = {f"{k}_us_per_env_step": 1e6 * v / steps for k, v in spent.items()}
        split["other_us_per_env_step"] = 1e6 * (elapsed - sum(spent.values())) / steps
        return {"env_steps_per_s": steps / elapsed, "updates_per_s": updates / elapsed,
                "split": split, "learner_updates_per_s": learner_rate(algo, cfg, seconds / 3)}
    finally:
        algo.stop()


def learner_rate(algo, cfg: TrainConfig, seconds: float) -> float:
    """Updates/s of the learner alone: replay batches into the learner as the engine hands them
    over (`update_learner`, the updates of one env-runner sample per call), nothing else."""
    start = time.perf_counter()
    count = learner_updates(algo, cfg, seconds)
    return count / (time.perf_counter() - start)


def learner_updates(algo, cfg: TrainConfig, seconds: float) -> int:
    """Run the learner alone for `seconds`, as the engine calls it; the number of updates."""
    per_call = max(1, round(cfg.runners.envs_per_runner * cfg.runners.rollout_fragment_length
                            * cfg.sac.updates_per_step))
    start, count = time.perf_counter(), 0
    while time.perf_counter() - start < seconds:
        algo.update_learner(per_call)
        count += per_call
    return count


def with_learners(cfg: TrainConfig, learners: int) -> TrainConfig:
    """`cfg` with `learners` learners; several run the eager update (the compiled step takes
    Adam's step inside its graph, so it has no gradients to average)."""
    update = {"learners": learners} | ({"compile": False} if learners > 1 else {})
    return cfg.model_copy(update={"runners": cfg.runners.model_copy(update=update)})


def learner_only_rates(cfg: TrainConfig, learners: list[int], seconds: float, repeats: int) -> dict:
    """Updates/s of the learner alone for each number of learners, alternated `repeats` times.
    One sample per iteration while the replay fills, so that a config with many updates per
    iteration (paper.yaml: 1,000) starts measuring after its first batch."""
    one_sample = cfg.runners.envs_per_runner * cfg.runners.rollout_fragment_length
    cfg = cfg.model_copy(update={"runners": cfg.runners.model_copy(
        update={"steps_per_iteration": one_sample})})
    rates: dict[int, list[float]] = {count: [] for count in learners}
    for _ in range(repeats):
        for count in learners:
            ray.init(num_cpus=max(2, count), include_dashboard=False, log_to_driver=False)
            algo = filled_engine(with_learners(cfg, count))
            try:
                learner_updates(algo, cfg, min(seconds / 4, 10.0))  # warm (and compile)
                rates[count].append(learner_rate(algo, cfg, seconds))
            finally:
                algo.stop()
                ray.shutdown()
    medians = {count: float(np.median(values)) for count, values in rates.items()}
    first = medians[learners[0]]
    return {"learner_updates_per_s": {str(c): m for c, m in medians.items()},
            "ratio_to_first": {str(c): m / first for c, m in medians.items()},
            "rounds": {str(c): values for c, values in rates.items()}}


def learner_profile(cfg: TrainConfig, seconds: float, rows: int = 30) -> str:
    """The torch profiler's table of the learner-only loop, top `rows` operations by self CPU."""
    algo = filled_engine(cfg)
    try:
        learner_updates(algo, cfg, min(seconds, 10.0))  # warm (a compiled learner compiles here)
        with torch.profiler.profile(activities=[torch.profiler.ProfilerActivity.CPU]) as profile:
            count = learner_updates(algo, cfg, seconds)
        table = profile.key_averages().table(sort_by="self_cpu_time_total", row_limit=rows,
                                             max_name_column_width=60)
        return f"{count} updates profiled (divide the totals by {count} for one update)\n{table}"
    finally:
        algo.stop()


OLD_PATH_SCRIPT = textwrap.dedent("""
    import json, sys, ray, torch
    from pathlib import Path
    sys.path[:0] = ["", "benchmarks"]
    import arboids.policies  # the old tree's, not the installed one
    assert Path(arboids.policies.__file__).resolve().is_relative_to(Path.cwd().resolve())
    import train_throughput as old
    from arboids.training.config import load_config
    cfg = load_config("configs/quick.yaml")
    cfg = cfg.model_copy(update={{"sac": cfg.sac.model_copy(update={{"warmup_steps": 0}})}})
    torch.manual_seed(cfg.seed)
    torch.set_num_threads(cfg.runners.torch_threads)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    print("RESULT", json.dumps(old.rllib_rates(cfg, {seconds}, False)))
""")


def old_path_rates(rev: str, seconds: float) -> dict:
    """The old path's `algo.train()` rates: its own code and quick.yaml, from `git archive`.

    The old tree is made importable under the `arboids` namespace the way pyproject maps it
    (envs/, policies/, league/ linked inside its arboids/); it runs from the old tree, so its
    `arboids` comes first on sys.path, ahead of the installed editable package.
    """
    with tempfile.TemporaryDirectory() as tmp:
        tree = Path(tmp) / "old"
        tree.mkdir()
        archive = subprocess.run(["git", "-C", str(REPO), "archive", rev], check=True,
                                 capture_output=True).stdout
        archive_path = Path(tmp) / "old.tar"
        archive_path.write_bytes(archive)
        with tarfile.open(archive_path) as tar:
            tar.extractall(tree, filter="data")
        for package in ("envs", "policies", "league"):
            (tree / "arboids" / package).symlink_to(tree / package)
        done = subprocess.run([sys.executable, "-c", OLD_PATH_SCRIPT.format(seconds=seconds)],
                              cwd=tree, capture_output=True, text=True)
        lines = [line for line in done.stdout.splitlines() if line.startswith("RESULT ")]
        if done.returncode != 0 or not lines:
            raise RuntimeError(f"the old path ({rev}) failed:\n{done.stderr[-3000:]}")
        return {**json.loads(lines[-1][len("RESULT "):]), "rev": rev}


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
    optimizers = [torch.optim.Adam(module.critic_parameters(), lr=sac.critic_lr),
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
        actions = np.concatenate([executed, obs.attacker[:, None, A_APF]], 1)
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
    parser.add_argument("--seconds", type=float, default=60.0, help="timed seconds per measurement")
    parser.add_argument("--envs", type=int, default=None,
                        help="episodes per env runner (default: the config's runners.envs_per_runner)")
    parser.add_argument("--end-to-end", action="store_true",
                        help="the engine against the old path, with the time split per env step")
    parser.add_argument("--old-rev", default=OLD_REV, help="git revision of the old path")
    parser.add_argument("--repeats", type=int, default=1,
                        help="end-to-end: alternate the two measurements this many times (1..10)")
    parser.add_argument("--learner-only", action="store_true",
                        help="the learner's update rate alone, for each of --learners")
    parser.add_argument("--learners", default="1,2",
                        help="--learner-only: comma-separated numbers of learners (1..16)")
    parser.add_argument("--profile", action="store_true",
                        help="profile the learner's updates and print where their time goes")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    if args.profile and (args.end_to_end or args.json):
        parser.error("--profile prints a table; it takes neither --end-to-end nor --json")
    if args.learner_only and (args.end_to_end or args.profile):
        parser.error("--learner-only takes neither --end-to-end nor --profile")
    try:
        learners = [int(part) for part in args.learners.split(",")]
    except ValueError:
        parser.error(f"--learners must be comma-separated whole numbers, got {args.learners!r}")
    if not learners or not all(1 <= count <= 16 for count in learners):
        parser.error(f"--learners must name numbers in 1..16, got {args.learners!r}")
    cfg = load_config(args.config)
    # Every measurement starts learning after one batch of transitions.
    cfg = cfg.model_copy(update={"sac": cfg.sac.model_copy(update={"warmup_steps": 0})})
    if args.envs is not None:
        if not 1 <= args.envs <= 4096:
            parser.error(f"--envs must be in 1..4096, got {args.envs}")
        runners = cfg.runners.model_copy(update={"envs_per_runner": args.envs})
        cfg = cfg.model_copy(update={"runners": runners})
    if not 1 <= args.seconds <= 3600:
        parser.error(f"--seconds must be in 1..3600, got {args.seconds}")
    if not 1 <= args.repeats <= 10:
        parser.error(f"--repeats must be in 1..10, got {args.repeats}")
    torch.manual_seed(cfg.seed)
    torch.set_num_threads(cfg.runners.torch_threads)
    if args.profile:
        ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
        try:
            print(learner_profile(cfg, args.seconds))
        finally:
            ray.shutdown()
        return
    if args.learner_only:
        report = learner_only_rates(cfg, learners, args.seconds, args.repeats)
        report["settings"] = {"config": str(args.config), "batch_size": cfg.sac.batch_size,
                              "hidden": cfg.model.hidden, "compile": cfg.runners.compile,
                              "seconds": args.seconds, "repeats": args.repeats}
        print(json.dumps(report) if args.json else json.dumps(report, indent=2))
        return
    settings = {"config": str(args.config), "policy": cfg.defender, "hidden": cfg.model.hidden,
                "batch_size": cfg.sac.batch_size, "updates_per_step": cfg.sac.updates_per_step,
                "n_defenders": cfg.env.n_defenders, "envs_per_runner": cfg.runners.envs_per_runner,
                "rollout_fragment_length": cfg.runners.rollout_fragment_length,
                "compile": cfg.runners.compile,
                "seconds": args.seconds, "torch_threads": torch.get_num_threads()}
    rounds = []
    for _ in range(args.repeats if args.end_to_end else 1):
        ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
        engine = engine_rates(cfg, args.seconds)
        ray.shutdown()
        old = old_path_rates(args.old_rev, args.seconds) if args.end_to_end else None
        rounds.append((engine, old))
    engine = rounds[-1][0]
    if args.end_to_end:
        new_rates = [e["env_steps_per_s"] for e, _ in rounds]
        old_rates = [o["env_steps_per_s"] for _, o in rounds]
        limits = [e["learner_updates_per_s"] / cfg.sac.updates_per_step for e, _ in rounds]
        report = {"end_to_end": {
            "new_env_steps_per_s": float(np.median(new_rates)),
            "old_env_steps_per_s": float(np.median(old_rates)),
            "speedup": float(np.median([n / o for n, o in zip(new_rates, old_rates)])),
            "new_updates_per_s": float(np.median([e["updates_per_s"] for e, _ in rounds])),
            "old_updates_per_s": float(np.median([o["updates_per_s"] for _, o in rounds])),
            "learner_only_limit_env_steps_per_s": float(np.median(limits)),
            "fraction_of_limit": float(np.median([n / lim for n, lim in zip(new_rates, limits)])),
            "rounds": [{"new": n, "old": o} for n, o in zip(new_rates, old_rates)],
            "old_rev": rounds[-1][1]["rev"]}, "split": engine["split"], "settings": settings}
    else:
        limit = engine["learner_updates_per_s"] / cfg.sac.updates_per_step
        plain = torch_rates(cfg, args.seconds)
        report = {"rllib_updates_per_s": engine["updates_per_s"],
                  "torch_updates_per_s": plain["updates_per_s"],
                  "ratio": engine["updates_per_s"] / plain["updates_per_s"],
                  "rllib_env_steps_per_s": engine["env_steps_per_s"],
                  "torch_env_steps_per_s": plain["env_steps_per_s"],
                  "learner_only_limit_env_steps_per_s": limit,
                  "split": engine["split"], "settings": settings}
    if args.json:
        print(json.dumps(report))
    else:
        for key, value in report.items():
            if isinstance(value, dict):
                print(f"{key}:")
                for inner, number in value.items():
                    print(f"  {inner:>36}: {number:.3f}" if isinstance(number, float) else
                          f"  {inner:>36}: {number}")
            else:
                print(f"{key:>24}: {value:.3f}")


if __name__ == "__main__":
    main()
