"""The one schema for training runs (`configs/paper.yaml`, `configs/quick.yaml`).

Every section forbids unknown keys, so a typo or a bad value fails at load time with a message
that names the field. The `env` section is `arboids.envs.config.EnvConfig` itself; its
`agility` is used as is when the curriculum is off and is replaced per episode by the
curriculum's range when it is on.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, model_validator

from arboids.envs.config import EnvConfig


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class ModelSettings(_Section):
    """Network sizes (SPEC section 6); passed to the RLModules as their model_config."""

    hidden: int = Field(512, ge=8, description="H: embeddings are H/2 and H/4, decision layers H.")
    log_std_min: float = Field(-20.0, description="Lower clamp of the Gaussian's log-std.")
    log_std_max: float = Field(2.0, description="Upper clamp of the Gaussian's log-std.")
    theta_noise: float = Field(0.1, ge=0, description="ARBoids: std of the exploration noise on theta.")
    theta_init: float = Field(0.1, gt=0, lt=1, description="ARBoids: theta of the untrained adapter "
                              "(its output bias), so training starts near the Boids prior.")
    theta_detached: bool = Field(False, description="ARBoids: theta's gradient trains the adapter "
                                 "only, not the shared actor trunk or a_DRL (paper: not said).")


class SACSettings(_Section):
    actor_lr: float = Field(1e-4, gt=0, description="Actor learning rate (and the theta "
                            "adapter's, unless theta_lr or theta_delay_steps is set).")
    critic_lr: float = Field(1e-4, gt=0, description="Twin-critic learning rate.")
    alpha_lr: float = Field(1e-4, gt=0, description="Entropy-temperature learning rate.")
    theta_lr: float | None = Field(None, gt=0, description="ARBoids: learning rate of the theta "
                                   "adapter (its own optimizer); None: actor_lr, as in the paper.")
    theta_delay_steps: int = Field(0, ge=0, description="ARBoids: env steps before the theta "
                                   "adapter starts learning (its lr is 0 until then).")
    gamma: float = Field(0.99, gt=0, le=1, description="Discount.")
    tau: float = Field(0.005, gt=0, le=1, description="Polyak factor of the target critics.")
    batch_size: int = Field(4096, ge=1, description="Transitions per gradient update.")
    buffer_size: int = Field(1_000_000, ge=1, description="Replay capacity in transitions.")
    warmup_steps: int = Field(50_000, ge=0, description="Env steps of uniform random actions "
                              "before learning starts (release).")
    updates_per_step: float = Field(1.0, gt=0, description="Gradient updates per env step "
                                    "(update-to-data ratio; one env step = n transitions).")
    initial_alpha: float = Field(1.0, gt=0, description="Initial entropy temperature.")
    target_entropy: float = Field(-2.0, description="Entropy target; -dim(a_DRL) = -2.")
    bootstrap_truncation: bool = Field(
        True, description="Bootstrap through time-limit ends (textbook). False stores time-outs "
        "as terminal, as the authors' release does.")


class CurriculumSettings(_Section):
    """SPEC section 6: L ~ U(mean - half_width, mean + half_width) per episode; the mean starts
    at `start` and rises by `increment` at every 1/stages of training."""

    enabled: bool = Field(True, description="Off: every episode uses env.agility.")
    start: float = Field(2.0, gt=0, description="Initial mean agility.")
    increment: float = Field(0.25, ge=0, description="Rise of the mean per stage.")
    stages: int = Field(4, ge=1, description="Number of equal stages of training.")
    half_width: float = Field(0.5, ge=0, description="Half-width of the per-episode draw "
                              "(release: 0.25).")

    @model_validator(mode="after")
    def _positive_agility(self):
        if self.start - self.half_width <= 0:
            raise ValueError(f"curriculum start - half_width must be > 0, got "
                             f"{self.start} - {self.half_width}")
        return self

    def agility_mean(self, step: int, total_steps: int) -> float:
        stage = min(self.stages * step // max(total_steps, 1), self.stages - 1)
        return self.start + self.increment * stage


class EvalSettings(_Section):
    every_steps: int = Field(5000, ge=1, description="Env steps between evaluations.")
    episodes: int = Field(200, ge=1, description="Episodes per evaluation.")
    agility: float = Field(2.0, gt=0, description="Fixed L_agi of evaluation episodes.")
    seed: int = Field(12345, description="Seed of every evaluation (same episodes each time).")


class RunnerSettings(_Section):
    num_env_runners: int = Field(0, ge=0, description="Remote env runners (0: sample in-process).")
    envs_per_runner: int = Field(1, ge=1, description="Vectorised envs per env runner.")
    rollout_fragment_length: int = Field(8, ge=1, description="Env steps per runner per sample call.")
    steps_per_iteration: int = Field(1000, ge=1, description="Env steps (at least) per "
                                     "`algo.train()` iteration: the trainer's reporting grain.")
    checkpoint_every_steps: int = Field(50_000, ge=1, description="Env steps between checkpoints.")
    torch_threads: int = Field(1, ge=1, description="torch intra-op threads of the training "
                               "process. 1 by default: on the shared 2-core box two threads made "
                               "an update ~10x slower under load (docs/benchmarks.md).")


class TrainConfig(_Section):
    name: str = Field("arboids", description="Run name prefix.")
    seed: int = Field(0, description="Seed of torch, the replay sampler and the env runners.")
    defender: Literal["arboids", "rp", "sac"] = Field("arboids", description="Policy trained.")
    attacker: Literal["apf"] = Field("apf", description="Frozen opponent during training.")
    total_steps: int = Field(1_000_000, ge=1, description="Env steps of training.")
    time_limit_minutes: float | None = Field(None, gt=0, description="Stop (with a checkpoint) "
                                             "after this wall time even if steps remain.")
    env: EnvConfig = Field(default_factory=EnvConfig)
    model: ModelSettings = Field(default_factory=ModelSettings)
    sac: SACSettings = Field(default_factory=SACSettings)
    curriculum: CurriculumSettings = Field(default_factory=CurriculumSettings)
    evaluation: EvalSettings = Field(default_factory=EvalSettings)
    runners: RunnerSettings = Field(default_factory=RunnerSettings)

    def agility_range(self, step: int) -> tuple[float, float]:
        """Per-episode agility range at a training step (curriculum or env.agility)."""
        if not self.curriculum.enabled:
            return self.env.agility_range
        mean = self.curriculum.agility_mean(step, self.total_steps)
        return mean - self.curriculum.half_width, mean + self.curriculum.half_width


def load_config(path: Path) -> TrainConfig:
    """Read and validate a YAML training config."""
    data = yaml.safe_load(Path(path).read_text()) or {}
    if not isinstance(data, dict):
        raise ValueError(f"{path}: a training config must be a mapping, got {type(data).__name__}")
    return TrainConfig.model_validate(data)
