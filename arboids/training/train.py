"""`train(config_path, out_dir)`: the training run behind `arboids train --config FILE [--out DIR]`.

One defender learns against a frozen attacker pool (`opponents`, by default APF alone; any
attacker snapshots, with mixing weights, form an ensemble), on the same engine as a league
phase (`algorithm.build_algorithm`).

    run_dir/config.yaml                 the validated config of the (latest) invocation
    run_dir/metrics.csv                 one row per evaluation (step, success, outcomes, theta, losses)
    run_dir/tb/                         TensorBoard (charts/..., losses/...)
    run_dir/checkpoints/step_#########/ algorithm/ (RLlib state + replay + counters)
                                        defender/  (snapshot: module.pt + meta.json)
    run_dir/best/                       snapshot of the best-evaluated defender so far
An existing run directory is resumed from its latest checkpoint: step count, replay buffer,
weights, optimizers, curriculum stage and the evaluation schedule continue where they stopped
(raise `total_steps` to train further). Evaluation happens at step 0 (the untrained policy,
i.e. roughly its prior) and then every `evaluation.every_steps`. With `sac.eval_polyak` the
evaluated and saved defender is the Polyak average of the learner's weights
(`LeagueSAC.policy_module`), and metrics.csv's `success_rate_raw` is the raw weights' success
on the same episodes (empty without it).
"""

from __future__ import annotations

import csv
import json
import math
import shutil
import time
from pathlib import Path

import torch
import yaml
from ray.rllib.utils.metrics import LEARNER_RESULTS
from tensorboardX import SummaryWriter
from tqdm import tqdm

from arboids.policies.controllers import Member
from arboids.policies.kinds import SIDES
from arboids.policies.snapshot import CHECKPOINTS_DIR, save_snapshot

from ..library_logs import route_library_logs
from ..ray_connect import connect_ray
from ..stats import rate_text
from .algorithm import LeagueSAC, build_algorithm
from .config import TrainConfig, load_config
from .evaluation import evaluate

KEEP_CHECKPOINTS = 2
PROGRESS_FILE = "progress.json"  # in a checkpoint: the run's wall time, so metrics.csv's wall_s continues
BEST_DIR = "best"
CSV_FIELDS = ["env_steps", "updates", "wall_s", "agility_low", "agility_high", "success_rate",
              "capture", "timeout", "breach", "collision", "passed", "mean_theta", "qf_loss",
              "policy_loss", "alpha_value", "success_rate_raw"]
LOSS_KEYS = ("qf_loss", "policy_loss", "alpha_value")


def opponent_pool(cfg: TrainConfig) -> tuple[list[dict], dict]:
    """The frozen attackers of `cfg.opponents` and the ensemble sampling over their weights."""
    members = []
    for name in cfg.opponents:  # 'apf', a zoo attacker ('weave:amplitude=0.9'), a snapshot directory
        member = Member.named(name, "attacker")
        if SIDES[member.kind] != "attacker":
            raise ValueError(f"opponent {name!r} is a {SIDES[member.kind]} policy; training "
                             "opponents are attackers")
        members.append(member.as_dict())
    return members, {"mode": "ensemble", "ensemble": dict(cfg.opponents)}


def build_trainer(cfg: TrainConfig) -> LeagueSAC:
    """The engine for `cfg`: its defender against its opponent pool."""
    opponents, sampling = opponent_pool(cfg)
    return build_algorithm(cfg, env=cfg.env, side="defender", total_steps=cfg.total_steps,
                           opponents=opponents, sampling=sampling)


def latest_checkpoint(run_dir: Path) -> Path | None:
    found = sorted((run_dir / CHECKPOINTS_DIR).glob("step_*"))
    return found[-1] if found else None


def save_checkpoint(algo: LeagueSAC, cfg: TrainConfig, run_dir: Path, wall_s: float) -> Path:
    """The algorithm, a defender snapshot, and the run's training wall time so far."""
    directory = run_dir / CHECKPOINTS_DIR / f"step_{algo.env_steps:09d}"
    algo.save_to_path(directory / "algorithm")
    (directory / PROGRESS_FILE).write_text(json.dumps({"wall_s": wall_s}))
    save_snapshot(algo.policy_module(), cfg.defender, cfg.model.model_dump(),
                  directory / "defender", env_steps=algo.env_steps)
    for old in sorted((run_dir / CHECKPOINTS_DIR).glob("step_*"))[:-KEEP_CHECKPOINTS]:
        shutil.rmtree(old)
    return directory


def best_success(run_dir: Path) -> float:
    """Evaluation success of the run's best snapshot so far (-1 before the first)."""
    meta = run_dir / BEST_DIR / "meta.json"
    return float(json.loads(meta.read_text())["success_rate"]) if meta.is_file() else -1.0


def save_best(algo: LeagueSAC, cfg: TrainConfig, run_dir: Path, success_rate: float) -> None:
    """Replace run_dir/best/ with the current defender (staged, then renamed into place)."""
    staging = run_dir / f".{BEST_DIR}.staging"
    shutil.rmtree(staging, ignore_errors=True)
    save_snapshot(algo.policy_module(), cfg.defender, cfg.model.model_dump(), staging,
                  env_steps=algo.env_steps, success_rate=success_rate)
    shutil.rmtree(run_dir / BEST_DIR, ignore_errors=True)
    staging.rename(run_dir / BEST_DIR)


def evaluate_defender(algo: LeagueSAC, cfg: TrainConfig) -> dict:
    """`evaluate` of the deployed defender; with `sac.eval_polyak` also `success_rate_raw`, the
    learner's raw weights on the same episodes, so that one run compares the two."""
    result = evaluate(algo.policy_module(), cfg.env, cfg.evaluation)
    if cfg.sac.eval_polyak:
        result["success_rate_raw"] = evaluate(algo.learner_module(), cfg.env,
                                              cfg.evaluation)["success_rate"]
    return result


def _losses(result: dict) -> dict:
    module = result.get(LEARNER_RESULTS, {}).get("defender", {})
    return {key: float(module[key]) for key in LOSS_KEYS if key in module}


class MetricsLog:
    """One row per evaluation to metrics.csv (appending on resume) and to TensorBoard."""

    def __init__(self, run_dir: Path):
        path = run_dir / "metrics.csv"
        fields = None
        if path.exists():  # a resumed run keeps its header's columns, even from an older CSV_FIELDS
            with open(path, newline="") as f:
                fields = next(csv.reader(f), None)
        self.file = open(path, "a", newline="")
        self.rows = csv.DictWriter(self.file, fields or CSV_FIELDS)
        if not fields:
            self.rows.writeheader()
        self.writer = SummaryWriter(str(run_dir / "tb"))

    def write(self, row: dict) -> None:
        self.rows.writerow({key: row.get(key, "") for key in self.rows.fieldnames})
        self.file.flush()
        step = row["env_steps"]
        for key in ("success_rate", "success_rate_raw", "mean_theta", "agility_low", "agility_high"):
            # mean_theta is NaN for policies without theta; success_rate_raw needs eval_polyak.
            if math.isfinite(row.get(key, math.nan)):
                self.writer.add_scalar(f"charts/{key}", row[key], step)
        for key in LOSS_KEYS:
            if key in row:
                self.writer.add_scalar(f"losses/{key}", row[key], step)

    def close(self) -> None:
        self.file.close()
        self.writer.close()


def train(config_path: Path, out_dir: Path | None = None, verbose: bool = False) -> Path:
    """Train the configured defender against its opponent pool; returns the run directory.
    Ray's and RLlib's log lines go to the run directory's libraries.log, and with `verbose` to
    the terminal too."""
    cfg = load_config(config_path)
    stamp = time.strftime("%Y%m%d-%H%M%S")
    # Absolute: RLlib's save_to_path / restore_from_path reject relative paths (pyarrow URIs).
    run_dir = (Path(out_dir) if out_dir else Path("runs") / f"{cfg.name}-{stamp}").resolve()
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / "config.yaml").write_text(yaml.safe_dump(cfg.model_dump(mode="json"), sort_keys=False))
    torch.manual_seed(cfg.seed)
    connect_ray(log_to_driver=False)
    log = route_library_logs(run_dir, verbose)
    tqdm.write(f"Ray's and RLlib's log: {log}" + ("" if verbose else " (--verbose prints it too)"))

    algo = build_trainer(cfg)
    resume = latest_checkpoint(run_dir)
    spent = 0.0  # training wall time of earlier invocations
    if resume is None:
        algo.start_at_prior()
    else:
        algo.restore_from_path(resume / "algorithm")
        if (resume / PROGRESS_FILE).is_file():
            spent = float(json.loads((resume / PROGRESS_FILE).read_text())["wall_s"])
    eval_every, checkpoint_every = cfg.evaluation.every_steps, cfg.checkpoint_every_steps
    next_eval = 0 if resume is None else (algo.env_steps // eval_every + 1) * eval_every
    next_checkpoint = (algo.env_steps // checkpoint_every + 1) * checkpoint_every
    start = time.monotonic() - spent
    # The time limit is per invocation: a resumed run gets the full limit again.
    deadline = time.monotonic() + 60 * cfg.time_limit_minutes if cfg.time_limit_minutes else float("inf")
    log, losses = MetricsLog(run_dir), {}
    bar = tqdm(total=cfg.total_steps, initial=algo.env_steps, unit="step", desc=cfg.name)
    while True:
        if algo.env_steps >= next_eval:
            low, high = cfg.agility_range(algo.env_steps)
            result = evaluate_defender(algo, cfg)
            log.write({"env_steps": algo.env_steps, "updates": algo.updates,
                       "wall_s": round(time.monotonic() - start, 1), "agility_low": low,
                       "agility_high": high, **result, **losses})
            bar.set_postfix(success=rate_text(result["success_rate"]))
            if result["success_rate"] > best_success(run_dir):  # checkpoints keep only the latest
                save_best(algo, cfg, run_dir, result["success_rate"])
            next_eval += eval_every
        if algo.env_steps >= cfg.total_steps or time.monotonic() >= deadline:
            break
        before = algo.env_steps
        losses = _losses(algo.train()) or losses
        bar.update(algo.env_steps - before)
        if algo.env_steps >= next_checkpoint:
            save_checkpoint(algo, cfg, run_dir, time.monotonic() - start)
            next_checkpoint += checkpoint_every
    bar.close()
    log.close()
    latest = latest_checkpoint(run_dir)
    if latest is None or latest.name != f"step_{algo.env_steps:09d}":
        save_checkpoint(algo, cfg, run_dir, time.monotonic() - start)
    algo.stop()
    return run_dir
