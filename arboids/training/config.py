"""The one schema for training (`configs/paper.yaml`, `configs/quick.yaml`, a league's `training:`).

Every section forbids unknown keys, so a typo or a bad value fails at load time with a message
that names the field. The `env` section is `arboids.envs.config.EnvConfig` itself; its
`agility` is used as is when the curriculum is off and is replaced per episode by the
curriculum's range when it is on.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from arboids.config_files import read_config_mapping
from arboids.envs.config import EnvConfig
from arboids.envs.observations import defender_obs_dim

# Fixed upper bounds; whether a config's buffer and networks fit this machine's memory is
# `check_fits_memory`'s question, asked before a run or a league starts.
MAX_HIDDEN = 4096
MAX_BATCH = 65_536
MAX_BUFFER = 100_000_000


class _Section(BaseModel):
    # Strict: true is not taken for 1, nor "10" for 10, nor 2.5 for a count.
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)


class ModelSettings(_Section):
    """Network sizes (SPEC section 6); passed to the RLModules as their model_config."""

    @model_validator(mode="after")
    def _theta_init_in_range(self):
        if not self.theta_min < self.theta_init < 1:
            raise ValueError(f"theta_init={self.theta_init} must lie in (theta_min={self.theta_min}, 1)")
        return self


    hidden: int = Field(512, ge=8, le=MAX_HIDDEN,
                        description="H: embeddings are H/2 and H/4, decision layers H.")
    log_std_min: float = Field(-20.0, description="Lower clamp of the Gaussian's log-std.")
    log_std_max: float = Field(2.0, description="Upper clamp of the Gaussian's log-std.")
    theta_noise: float = Field(0.1, ge=0, description="ARBoids: std of the exploration noise on theta.")
    theta_init: float = Field(0.1, gt=0, lt=1, description="ARBoids: theta of the untrained adapter "
                              "(its output bias), so training starts near the Boids prior.")
    theta_min: float = Field(0.0, ge=0, lt=1, description="ARBoids: lower bound of theta, so that "
                             "a_DRL stays in play (the critic's gradient on a_DRL is scaled by "
                             "theta); 0: the paper's [0, 1].")
    theta_detached: bool = Field(False, description="ARBoids: theta's gradient trains the adapter "
                                 "only, not the shared actor trunk or a_DRL (paper: not said).")
    a_drl: Literal["direct", "residual"] = Field(
        "direct", description="ARBoids: a_DRL is the Gaussian's sample (the paper), or a_Boids "
        "plus the sample, clipped (residual: a_DRL starts at a_Boids, with no clone needed).")
    critic_action: Literal["stored", "executed"] = Field(
        "stored", description="ARBoids: what the critics score, the stored (a_DRL, theta) "
        "(the paper's critic) or the executed blend, whose gradient reaches a_DRL and theta by "
        "the chain rule. RP and SAC always score their stored action.")
    critic_layer_norm: bool = Field(
        False, description="LayerNorm (no affine weights) after each of the critics' two FC(H) "
        "layers, before the activation: a common remedy for Q-value drift (not the paper's).")


class SACSettings(_Section):
    actor_lr: float = Field(1e-4, gt=0, description="Actor learning rate (and the theta "
                            "adapter's, unless theta_lr or theta_delay_steps is set).")
    critic_lr: float = Field(1e-4, gt=0, description="Twin-critic learning rate.")
    alpha_lr: float = Field(1e-4, gt=0, description="Entropy-temperature learning rate.")
    theta_lr: float | None = Field(None, gt=0, description="ARBoids: learning rate of the theta "
                                   "adapter (its own optimizer); None: actor_lr, as in the paper.")
    theta_delay_steps: int = Field(0, ge=0, description="ARBoids: env steps before the theta "
                                   "adapter starts learning (its lr is 0 until then).")
    actor_delay_steps: int = Field(0, ge=0, description="Env steps before the actor starts "
                                   "learning (its lr is 0 until then; the critics learn first).")
    actor_ramp_steps: int = Field(0, ge=0, description="Env steps over which the actor's lr "
                                  "rises linearly from 0 to actor_lr, after actor_delay_steps.")
    gamma: float = Field(0.99, gt=0, le=1, description="Discount.")
    tau: float = Field(0.005, gt=0, le=1, description="Polyak factor of the target critics.")
    eval_polyak: float = Field(
        0.0, ge=0, lt=1, description="0: off. Otherwise a Polyak average of the learner's "
        "weights (all of its module's: actor, theta adapter, critics) is what gets deployed: "
        "evaluation, best/ and every snapshot (checkpoints', the league pool's) use it, while "
        "the env runner acts and the learner learns with the raw weights. After every training "
        "iteration (runners.steps_per_iteration env steps, 1000 by default) avg <- eval_polyak "
        "* avg + (1 - eval_polyak) * current, so 0.9 averages over about 10k env steps. It "
        "starts from the learner's weights at its first iteration (after a prior clone, a warm "
        "start or a restore).")
    batch_size: int = Field(4096, ge=1, le=MAX_BATCH, description="Transitions per gradient update.")
    buffer_size: int = Field(1_000_000, ge=1, le=MAX_BUFFER,
                             description="Replay capacity in transitions.")
    warmup_steps: int = Field(50_000, ge=0, description="Env steps before learning starts "
                              "(release: 50k of uniform random actions).")
    warmup_actions: Literal["uniform", "policy"] = Field(
        "uniform", description="What acts during the warm-up: uniform random stored actions "
        "(release), or the policy's own exploration (e.g. a policy cloned onto its prior).")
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
    """The batched env runner (`arboids.training.runner`) and the training process."""

    envs_per_runner: int = Field(64, ge=1, le=4096, description="B: episodes the env runner "
                                 "advances at once (one module forward serves all of them).")
    rollout_fragment_length: int = Field(1, ge=1, le=1000, description="Batched steps per sample "
                                         "call; each call yields B x this many env steps.")
    steps_per_iteration: int = Field(1000, ge=1, le=1_000_000, description="Env steps (at least) per "
                                     "`algo.train()` iteration: the trainer's reporting grain.")
    torch_threads: int = Field(1, ge=1, le=256, description="torch intra-op threads of the training "
                               "process. 1 by default: on the shared 2-core box two threads made "
                               "an update ~10x slower under load (docs/benchmarks.md).")
    device: Literal["auto", "cpu", "cuda"] = Field(
        "auto", description="Where the learner runs: auto picks cuda when torch sees a GPU.")
    learners: int = Field(1, ge=1, le=64, description="Learner processes (RLlib's data-parallel "
                          "learners, one CPU each): every SAC batch is split among them, each "
                          "differentiates its share, and their gradients are averaged before the "
                          "same Adam step on each, so the update is the one of a single learner. "
                          "1: the learner runs in the training process.")
    compile: bool = Field(False, description="Run the SAC step (forward passes, losses, "
                          "gradients, Adam, target update) as one graph compiled with "
                          "torch.compile rather than eagerly: at quick.yaml's sizes on the 2-core "
                          "box 1.95x eager's env steps per second (docs/benchmarks.md), after a "
                          "few minutes of compiling the first time on a machine (the compiled "
                          "kernels are cached). The arithmetic is the same, rounded differently. "
                          "Needs one learner.")

    @model_validator(mode="before")
    @classmethod
    def _no_update_threads(cls, value):
        # A setting that was removed gets a message that says what to do, not pydantic's
        # "Extra inputs are not permitted".
        if isinstance(value, dict) and "update_threads" in value:
            raise ValueError("update_threads is no longer a setting (the SAC update runs on one "
                             "thread): delete it; runners.compile: true is the fast path")
        return value

    @model_validator(mode="after")
    def _compile_one_learner(self):
        if self.compile and self.learners > 1:
            raise ValueError("runners.compile takes the whole SAC step, Adam's included, as one "
                             "graph, while several learners average their gradients between "
                             "the backward pass and Adam: set runners.compile: false or "
                             "runners.learners: 1")
        return self

    @property
    def iteration_steps(self) -> int:
        """Env steps one `algo.train()` iteration takes: `steps_per_iteration` rounded up to
        whole samples of `envs_per_runner` x `rollout_fragment_length`."""
        sample = self.envs_per_runner * self.rollout_fragment_length
        return -(-self.steps_per_iteration // sample) * sample


class PriorSettings(_Section):
    """Start ARBoids / RP at the Boids prior (`arboids.training.prior`): behaviour-clone a_DRL
    (ARBoids onto a_Boids, RP onto 0) on Boids-vs-APF states before SAC starts."""

    clone_steps: int = Field(0, ge=0, le=100_000, description="Gradient steps of the clone; 0: "
                             "off (the paper's random a_DRL).")
    clone_episodes: int = Field(32, ge=1, le=4096, description="Boids-vs-APF episodes whose "
                                "defender states are cloned on.")
    clone_batch: int = Field(512, ge=1, le=65_536, description="States per clone step.")
    clone_lr: float = Field(1e-3, gt=0, le=1, description="Adam learning rate of the clone.")
    clone_limit: float = Field(1.0, gt=0, le=1, description="ARBoids: clone onto a_Boids clipped "
                               "to [-limit, limit]. Boids often commands full thrust (+-1), where "
                               "a tanh-squashed a_DRL saturates and SAC's entropy term pulls hard "
                               "on it; below 1 the clone stays off the saturation.")
    anchor_weight: float = Field(0.0, ge=0, le=100, description="ARBoids / RP: weight w of a "
                                 "term in the actor loss that holds the deterministic a_DRL at "
                                 "the prior action, w * mean|Q| * mean squared error (scaled by "
                                 "|Q| so that w means the same whatever the rewards' scale); "
                                 "0: off (plain SAC).")
    anchor_steps: int = Field(0, ge=0, description="Env steps over which the anchor's weight "
                              "falls linearly from anchor_weight to 0; 0: it stays constant.")

    def anchor_at(self, env_steps: int) -> float:
        """The anchor's weight after `env_steps` of the learner's env steps."""
        if not self.anchor_steps:
            return self.anchor_weight
        return self.anchor_weight * max(0.0, 1.0 - env_steps / self.anchor_steps)


class TrainingSettings(_Section):
    """How one learner trains: the section `arboids train` and every league phase share.

    A league config embeds exactly this as its `training:` section; the environment, the step
    budget and the opponents come from the league (its `env`, `phases` and pool).
    """

    seed: int = Field(0, ge=0, le=2**31 - 1, description="Seed of torch, the replay sampler and "
                      "the env runner.")
    defender: Literal["arboids", "rp", "sac"] = Field("arboids", description="Defender policy "
                                                       "trained.")
    model: ModelSettings = Field(default_factory=ModelSettings)
    sac: SACSettings = Field(default_factory=SACSettings)
    curriculum: CurriculumSettings = Field(default_factory=CurriculumSettings)
    prior: PriorSettings = Field(default_factory=PriorSettings)
    runners: RunnerSettings = Field(default_factory=RunnerSettings)

    @model_validator(mode="after")
    def _clone_needs_a_prior(self):
        if self.defender == "sac" and (self.prior.clone_steps or self.prior.anchor_weight):
            raise ValueError("prior.clone_steps / prior.anchor_weight: vanilla SAC has no Boids "
                             "prior to start from or to be held at")
        return self

    @model_validator(mode="after")
    def _batch_splits_among_learners(self):
        if self.sac.batch_size % self.runners.learners:
            raise ValueError(f"sac.batch_size ({self.sac.batch_size}) must split evenly among "
                             f"runners.learners ({self.runners.learners})")
        return self


class TrainConfig(TrainingSettings):
    """`arboids train`: one defender against a frozen pool, evaluated and checkpointed."""

    name: str = Field("arboids", pattern=r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$",
                      description="Run name prefix.")
    total_steps: int = Field(1_000_000, ge=1, le=10**10, description="Env steps of training.")
    time_limit_minutes: float | None = Field(None, gt=0, description="Stop (with a checkpoint) "
                                             "after this wall time even if steps remain.")
    checkpoint_every_steps: int = Field(50_000, ge=1, description="Env steps between checkpoints.")
    env: EnvConfig = Field(default_factory=EnvConfig)
    opponents: dict[str, float] = Field(
        default_factory=lambda: {"apf": 1.0}, min_length=1,
        description="The frozen attacker pool and its mixing weights (an ensemble): each key is "
        "'apf', a zoo attacker ('weave', or with parameters 'weave:amplitude=0.9,wavelength="
        "8..12'; docs/zoo.md) or the directory of an attacker snapshot; each episode draws one "
        "member, and a zoo member's parameters are drawn per episode.")
    evaluation: EvalSettings = Field(default_factory=EvalSettings)

    @field_validator("opponents")
    @classmethod
    def _positive_weights(cls, value: dict[str, float]) -> dict[str, float]:
        bad = {name: w for name, w in value.items() if not (0 < w < float("inf"))}
        if bad:
            raise ValueError(f"opponent weights must be positive and finite, got {bad}")
        return value

    def agility_range(self, step: int) -> tuple[float, float]:
        """Per-episode agility range at a training step (curriculum or env.agility)."""
        return agility_range(self.curriculum, self.env, step, self.total_steps)


def agility_range(curriculum: CurriculumSettings, env: EnvConfig, step: int,
                  total_steps: int) -> tuple[float, float]:
    """The learner's per-episode agility range after `step` of its `total_steps` env steps."""
    if not curriculum.enabled:
        return env.agility_range
    mean = curriculum.agility_mean(step, total_steps)
    return mean - curriculum.half_width, mean + curriculum.half_width


def load_config(path: Path) -> TrainConfig:
    """Read and validate a YAML training config (an empty file is all defaults).

    Raises `ConfigError` for a file that cannot be read or parsed, or is not a plain mapping,
    and `pydantic.ValidationError` (naming the field) for a bad field.
    """
    return TrainConfig.model_validate(read_config_mapping(path, "a training config",
                                                          empty_is_defaults=True))


def memory_estimate(settings: TrainingSettings, env: EnvConfig) -> int:
    """Bytes a learner of `settings` on `env` needs at least: a rough floor, not a measure.

    - the replay buffer: float32 rows of observation, next observation, stored action (at most
      ARBoids' a_DRL and theta), reward and done, a defender's row being the widest;
    - the rows one sample's updates draw at once (`update_learner`);
    - the networks: about 34 H^2 floats for the actor, the twin critics and their targets,
      with the gradients and Adam's two moments, on each learner;
    - one SAC batch's activations, about 16 H floats per row.
    """
    sac, runners, hidden = settings.sac, settings.runners, settings.model.hidden
    row = 4 * (2 * defender_obs_dim(env.n_defenders) + 3 + 2)
    updates = math.ceil(runners.envs_per_runner * runners.rollout_fragment_length
                        * sac.updates_per_step)
    networks = 4 * 34 * hidden**2 * runners.learners
    activations = 4 * 16 * hidden * sac.batch_size
    return sac.buffer_size * row + updates * sac.batch_size * row + networks + activations


def machine_memory() -> int:
    """Bytes of memory this process may use: the machine's, or its cgroup's limit if lower."""
    total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    try:
        limit = Path("/sys/fs/cgroup/memory.max").read_text().strip()
    except OSError:
        return total
    return min(total, int(limit)) if limit.isdigit() else total


def check_fits_memory(settings: TrainingSettings, env: EnvConfig) -> None:
    """Refuse (ValueError) a learner whose buffer and networks alone would take more than three
    quarters of this machine's memory: the env runner, Ray and the system need the rest, and
    such a run would otherwise start and die much later, out of memory."""
    needed, available = memory_estimate(settings, env), machine_memory()
    if needed > 0.75 * available:
        raise ValueError(f"the learner needs about {needed / 2**30:.1f} GiB (replay buffer of "
                         f"sac.buffer_size={settings.sac.buffer_size:,}, networks of "
                         f"model.hidden={settings.model.hidden}, batches of "
                         f"sac.batch_size={settings.sac.batch_size:,}), more than 3/4 of this "
                         f"machine's {available / 2**30:.1f} GiB; make them smaller")
