"""`train(config, out)`: metrics, checkpoints with a defender snapshot, evaluate-able output, resume."""

import csv
import json
from pathlib import Path

import numpy as np
import yaml
from arboids.envs.config import EnvConfig
from arboids.envs.rollout import play
from arboids.envs.scripted import ScriptedController
from arboids.policies.controllers import controller_for

from arboids.training.train import train

CONFIG = {"name": "smoke", "total_steps": 1000, "model": {"hidden": 16},
          "sac": {"batch_size": 16, "warmup_steps": 200, "buffer_size": 5000},
          "evaluation": {"every_steps": 500, "episodes": 10}, "checkpoint_every_steps": 1000,
          "runners": {"envs_per_runner": 10, "steps_per_iteration": 250}}


def write(path, data):
    path.write_text(yaml.safe_dump(data))
    return path


def rows(run_dir):
    with open(run_dir / "metrics.csv") as f:
        return list(csv.DictReader(f))


def test_train_writes_metrics_checkpoints_and_resumes(ray_local, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # a relative --out, as from the command line
    run_dir = train(write(tmp_path / "a.yaml", CONFIG), Path("run"))
    assert run_dir == tmp_path / "run"
    first = rows(run_dir)
    assert [int(r["env_steps"]) for r in first] == [0, 500, 1000]
    assert all(0 <= float(r["success_rate"]) <= 1 and 0 <= float(r["mean_theta"]) <= 1 for r in first)
    assert int(first[-1]["updates"]) > 0 and first[-1]["qf_loss"] != ""
    assert all(r["success_rate_raw"] == "" for r in first)  # sac.eval_polyak is off
    assert any((run_dir / "tb").iterdir())
    checkpoint = run_dir / "checkpoints" / "step_000001000"
    assert (checkpoint / "algorithm").is_dir() and (checkpoint / "defender" / "module.pt").is_file()

    # `arboids evaluate --defender RUN_DIR` path: the run's latest snapshot plays deterministically.
    controller = controller_for("arboids", run_dir)
    cfg = EnvConfig(horizon_s=4.0)
    codes = [play(cfg, controller, ScriptedController("apf"), 4, seed=3) for _ in range(2)]
    np.testing.assert_array_equal(codes[0], codes[1])

    # Resume: same directory, a longer budget; steps and updates continue from the checkpoint.
    train(write(tmp_path / "b.yaml", {**CONFIG, "total_steps": 2000}), run_dir)
    resumed = rows(run_dir)
    assert [int(r["env_steps"]) for r in resumed] == [0, 500, 1000, 1500, 2000]
    assert int(resumed[-1]["updates"]) > int(first[-1]["updates"])
    assert float(resumed[-1]["agility_low"]) == 2.25  # curriculum: last stage, mean 2.75
    walls = [float(r["wall_s"]) for r in resumed]
    assert walls == sorted(walls) and walls[3] >= walls[2]  # the clock continues across the resume

    # The best-evaluated defender is kept apart from the rotating checkpoints.
    best = json.loads((run_dir / "best" / "meta.json").read_text())
    successes = [float(r["success_rate"]) for r in resumed]
    assert best["success_rate"] == max(successes)
    assert best["env_steps"] == int(resumed[successes.index(max(successes))]["env_steps"])
