"""A league small enough for tests: one RLlib iteration per phase or snapshot."""

from pathlib import Path

from arboids.league.config import LeagueConfig

TRAINING = {
    "sac": {"batch_size": 32, "buffer_size": 5000, "warmup_steps": 200},
    "model": {"hidden": 16},
    "curriculum": {"enabled": False},
    "runners": {"envs_per_runner": 8, "steps_per_iteration": 200},
}


def tiny_config(root: Path, name: str, phases: list[dict], **extra) -> LeagueConfig:
    return LeagueConfig.model_validate({
        "name": name, "root": str(root),
        "env": {"n_defenders": 2, "agility": 2.0, "horizon_s": 20.0},
        "phases": phases,
        "sampling": {"mode": "pfsp", "window": 20},
        "evaluation": {"episodes_per_cell": 8, "batch": 8, "snapshot_episodes": 16},
        "training": TRAINING,
        **extra,
    })
