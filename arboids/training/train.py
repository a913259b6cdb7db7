"""`train(config_path, out_dir)`: the training run behind `arboids train --config FILE [--out DIR]`.

    run_dir/config.yaml                 the validated config of the (latest) invocation
    run_dir/metrics.csv                 one row per evaluation (step, success, outcomes, theta, losses)
    run_dir/tb/                         TensorBoard (charts/..., losses/...)
    run_dir/checkpoints/step_#########/ algorithm/ (RLlib state + replay + counters)
                                        defender/  (snapshot: module.pt + meta.json)
An existing run directory is resumed from its latest checkpoint: step count, replay buffer,
weights, optimizers, curriculum stage and the evaluation schedule continue where they stopped
(raise `total_steps` to train further). Evaluation happens at step 0 (the untrained policy,
i.e. roughly its prior) and then every `evaluation.every_steps`.
"""

from __future__ import annotations

import csv
import shutil
import time
from pathlib import Path

import ray
import torch
import yaml
from ray.rllib.utils.metrics import LEARNER_RESULTS
from tensorboardX import SummaryWriter
from tqdm import tqdm

from arboids.policies.snapshot import CHECKPOINTS_DIR, save_snapshot

from .algorithm import LeagueSAC, build_algorithm
from .config import TrainConfig, load_config
from .evaluation import evaluate

KEEP_CHECKPOINTS = 2
CSV_FIELDS = ["env_steps", "updates", "wall_s", "agility_low", "agility_high", "success_rate",
              "capture", "timeout", "breach", "collision", "passed", "mean_theta", "qf_loss",
              "policy_loss", "alpha_value"]
LOSS_KEYS = ("qf_loss", "policy_loss", "alpha_value")


def latest_checkpoint(run_dir: Path) -> Path | None:
    found = sorted((run_dir / CHECKPOINTS_DIR).glob("step_*"))
    return found[-1] if found else None


def save_checkpoint(algo: LeagueSAC, cfg: TrainConfig, run_dir: Path) -> Path:
    directory = run_dir / CHECKPOINTS_DIR / f"step_{algo.env_steps:09d}"
    algo.save_to_path(directory / "algorithm")
    save_snapshot(algo.learner_module("defender"), cfg.defender, cfg.model.model_dump(),
                  directory / "defender", env_steps=algo.env_steps)
    for old in sorted((run_dir / CHECKPOINTS_DIR).glob("step_*"))[:-KEEP_CHECKPOINTS]:
        shutil.rmtree(old)
    return directory


def _losses(result: dict) -> dict:
    module = result.get(LEARNER_RESULTS, {}).get("defender", {})
    return {key: float(module[key]) for key in LOSS_KEYS if key in module}


def train(config_path: Path, out_dir: Path | None = None) -> Path:
    """Train the configured defender against APF; returns the run directory."""
    cfg = load_config(config_path)
    run_dir = Path(out_dir) if out_dir else Path("runs") / f"{cfg.name}-{time.strftime('%Y%m%d-%H%M%S')}"
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / "config.yaml").write_text(yaml.safe_dump(cfg.model_dump(mode="json"), sort_keys=False))
    torch.manual_seed(cfg.seed)
    if not ray.is_initialized():
        ray.init(include_dashboard=False, log_to_driver=False)

    algo = build_algorithm(cfg)
    resume = latest_checkpoint(run_dir)
    if resume is not None:
        algo.restore_from_path(resume / "algorithm")
    every = cfg.evaluation.every_steps
    next_eval = 0 if resume is None else (algo.env_steps // every + 1) * every
    next_checkpoint = (algo.env_steps // cfg.runners.checkpoint_every_steps + 1) * cfg.runners.checkpoint_every_steps
    deadline = time.monotonic() + 60 * cfg.time_limit_minutes if cfg.time_limit_minutes else float("inf")
    start = time.monotonic()

    csv_path = run_dir / "metrics.csv"
    new_csv = not csv_path.exists()
    with open(csv_path, "a", newline="") as csv_file, SummaryWriter(str(run_dir / "tb")) as writer, \
            tqdm(total=cfg.total_steps, initial=algo.env_steps, unit="step", desc=cfg.name) as bar:
        rows = csv.DictWriter(csv_file, CSV_FIELDS)
        if new_csv:
            rows.writeheader()
        losses: dict = {}
        while True:
            if algo.env_steps >= next_eval:
                low, high = cfg.agility_range(algo.env_steps)
                row = {"env_steps": algo.env_steps, "updates": algo.updates,
                       "wall_s": round(time.monotonic() - start, 1), "agility_low": low,
                       "agility_high": high, **evaluate(algo.learner_module("defender"), cfg.env,
                                                        cfg.evaluation), **losses}
                rows.writerow({key: row.get(key, "") for key in CSV_FIELDS})
                csv_file.flush()
                for key in ("success_rate", "mean_theta", "agility_low", "agility_high"):
                    writer.add_scalar(f"charts/{key}", row[key], algo.env_steps)
                for key, value in losses.items():
                    writer.add_scalar(f"losses/{key}", value, algo.env_steps)
                bar.set_postfix(success=f"{row['success_rate']:.2f}")
                next_eval += every
            if algo.env_steps >= cfg.total_steps or time.monotonic() >= deadline:
                break
            before = algo.env_steps
            losses = _losses(algo.train()) or losses
            bar.update(algo.env_steps - before)
            if algo.env_steps >= next_checkpoint:
                save_checkpoint(algo, cfg, run_dir)
                next_checkpoint += cfg.runners.checkpoint_every_steps
        writer.add_scalar("charts/env_steps_per_s", (algo.env_steps - bar.initial) /
                          max(time.monotonic() - start, 1e-9), algo.env_steps)
    if latest_checkpoint(run_dir) is None or latest_checkpoint(run_dir).name != f"step_{algo.env_steps:09d}":
        save_checkpoint(algo, cfg, run_dir)
    algo.stop()
    return run_dir
