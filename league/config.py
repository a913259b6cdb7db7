"""The validated schema of a league run (issue 4, section 9).

One YAML file describes a league: where it lives, which database holds its state, the
environment, the alternating phases, how opponents are drawn, how the cross-play matrix is
evaluated, and the training hyperparameters. An unknown key or a bad value is an error that
names the field (pydantic's `loc`), raised once at load time.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from arboids.envs.config import EnvConfig
from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Field,
    WithJsonSchema,
    model_validator,
)

from arboids.training.config import TrainingSettings

NAME_PATTERN = r"^[a-z0-9][a-z0-9_-]{0,63}$"
LEAGUE_FILE = "league.yaml"  # the config copy kept inside the league directory
DATABASE_FILE = "league.db"

Side = Literal["defender", "attacker"]

# The league's own numbers are strict (no true for 1, no "10" for 10), as its JSON schema says.
# Upper bounds: counts and seeds are stored in 32-bit integer columns (PostgreSQL's INTEGER), and
# round r of a cell is stored under seed + r, so seeds stay far enough below 2**31 for every round.
MAX_INTEGER = 2**31 - 1  # any integer anywhere in a league config
MAX_ENV_STEPS = 1_000_000_000
MAX_EPISODES = 1_000_000
MAX_SEED = 2**30
MAX_SNAPSHOT_EPISODES = 10_000  # played inside the training process at every snapshot
MAX_PATH_LENGTH = 4096  # Linux's PATH_MAX


def _valid_name(value: str) -> str:
    # Names become directory names and URL parts: no separators, dots or upper case.
    if not re.fullmatch(NAME_PATTERN, value):
        raise ValueError(f"{value!r} is not a valid name (lower-case letters, digits, '_' and "
                         f"'-', starting with a letter or digit, at most 64 characters)")
    return value


# The JSON schema states the rule the validator checks, so that a client can know it.
Name = Annotated[str, AfterValidator(_valid_name),
                 WithJsonSchema({"type": "string", "pattern": NAME_PATTERN})]


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class PhaseConfig(_Section):
    """One phase: `side` learns for `env_steps`, the other side is frozen."""

    side: Side = Field(description="Which side trains in this phase.")
    env_steps: int = Field(gt=0, le=MAX_ENV_STEPS, strict=True,
                           description="Environment steps the learner takes in this phase.")
    snapshot_every: int | None = Field(
        None, gt=0, le=MAX_ENV_STEPS, strict=True,
        description="Also snapshot the learner every this many steps inside the phase "
        "(the end of a phase is always snapshotted).",
    )

    @model_validator(mode="after")
    def _snapshot_within_phase(self):
        if self.snapshot_every is not None and self.snapshot_every > self.env_steps:
            raise ValueError(f"snapshot_every={self.snapshot_every} exceeds the phase's "
                             f"env_steps={self.env_steps}")
        return self


class SamplingConfig(_Section):
    """How the learner's opponent is drawn from the other side's frozen pool, per episode."""

    mode: Literal["latest", "uniform", "pfsp", "ensemble", "mixture"] = Field(
        "pfsp", description="latest snapshot only, uniform over the pool, PFSP, a named "
        "attacker ensemble's mixing weights, or a mixture of the whole pool in which the "
        "scripted member holds `scripted_weight` (rebuilt from the pool at each phase start).")
    weighting: Literal["hard", "var"] = Field(
        "hard", description="PFSP weighting: hard (1-p)^k or var p(1-p), p = learner win rate.")
    k: float = Field(2.0, gt=0, le=100, strict=True, description="Exponent of the hard PFSP weighting.")
    window: int = Field(
        100, gt=0, le=MAX_EPISODES, strict=True,
        description="Recent training episodes per opponent behind the win rate p.")
    ensemble: Name | None = Field(None, description="Ensemble name, required by mode=ensemble.")
    scripted_weight: float = Field(
        0.5, ge=0, le=1, strict=True, description="mode=mixture: the share of episodes the "
        "scripted member (APF or Boids) plays; the learned snapshots share the rest equally.")

    @model_validator(mode="after")
    def _ensemble_named(self):
        if (self.mode == "ensemble") != (self.ensemble is not None):
            raise ValueError("sampling.ensemble is required with mode=ensemble and only then")
        return self


class EvaluationConfig(_Section):
    """Cross-play matrix evaluation: the same seeds for every cell."""

    episodes_per_cell: int = Field(100, gt=0, le=MAX_EPISODES, strict=True,
                                   description="Episodes per matrix cell per round.")
    seed: int = Field(0, ge=0, le=MAX_SEED, strict=True,
                      description="Base seed; round r of a cell plays seed + r.")
    batch: int = Field(1024, gt=0, le=65_536, strict=True,
                       description="Episodes simulated at once by one task.")
    snapshot_episodes: int = Field(
        200, gt=0, le=MAX_SNAPSHOT_EPISODES, strict=True,
        description="Episodes each snapshot's learner plays, deterministically and from `seed`, "
        "against the other side's scripted policy and its latest frozen member "
        "(evaluations.csv).")


def _valid_source(value: str) -> str:
    # No path the OS takes holds a NUL; refused here rather than as an odd error at creation.
    if "\0" in value:
        raise ValueError("a path cannot hold a NUL character")
    return value


# The JSON schema states the length rule; the validator checks the rest.
InitSource = Annotated[str, Field(min_length=1, max_length=MAX_PATH_LENGTH),
                       AfterValidator(_valid_source)]


class InitConfig(_Section):
    """Where the learners start instead of from scratch (`league/warm_start.py`).

    A value that is a valid member name names a member of this league's pool (one imported
    after `arboids league init`, say); anything else is a path: a run directory (its latest
    checkpoint), a checkpoint, `RUN_DIR/best` or a snapshot directory. Write `./NAME` for a
    directory whose name is also a valid member name.
    """

    defender: InitSource | None = Field(
        None, description="The defender learner's start: a run, checkpoint or snapshot "
        "directory, or a pool member; it must hold a policy of `training.defender`'s kind.")
    attacker: InitSource | None = Field(
        None, description="The attacker learner's start: a run, checkpoint or snapshot "
        "directory, or a pool member; it must hold an `attacker_sac` policy.")

    def source(self, side: Side) -> str | None:
        return self.defender if side == "defender" else self.attacker

    @staticmethod
    def is_member(source: str) -> bool:
        """Whether `source` names a pool member rather than a path."""
        return re.fullmatch(NAME_PATTERN, source) is not None


class LeagueConfig(_Section):
    """A league: its name and storage, env, phases, sampling, evaluation and training."""

    name: Name = Field(description="League name; also the directory name under `root`.")
    root: Path = Field(Path("leagues"), description="Folder that holds one directory per league.")
    database_url: str | None = Field(
        None, description="SQLAlchemy URL; default a SQLite file league.db in the league "
        "directory. A postgresql:// URL uses psycopg 3.")
    env: EnvConfig = Field(default_factory=EnvConfig, description="The environment.")
    phases: list[PhaseConfig] = Field(min_length=1, description="Phases, run in order.")
    sampling: SamplingConfig = Field(default_factory=SamplingConfig,
                                     description="How each learner draws its opponents.")
    defender_sampling: SamplingConfig | None = Field(
        None, description="How the defender learner draws its attackers, where it differs "
        "from `sampling` (which then holds for the attacker learner only): e.g. a mixture of "
        "the attacker pool against PFSP for the attackers.")
    evaluation: EvaluationConfig = Field(default_factory=EvaluationConfig)
    init: InitConfig = Field(default_factory=InitConfig,
                             description="Where each learner starts (both optional).")
    training: TrainingSettings = Field(
        default_factory=TrainingSettings, description="How each learner trains: the same "
        "typed section `arboids train` reads (seed, defender, model, sac, curriculum, "
        "runners). The league owns the env, the step budgets (phases) and the opponents.")

    @model_validator(mode="after")
    def _one_defender_start(self):
        # The clone would fit a start that the warm start then overwrites.
        if self.init.defender is not None and self.training.prior.clone_steps:
            raise ValueError("init.defender and training.prior.clone_steps both give the "
                             "defender its start; set one of them")
        return self

    @model_validator(mode="after")
    def _named_ensemble_trains_defenders(self):
        # A named ensemble mixes attackers: an attacker learner has no use for it.
        if self.sampling_for("attacker").mode == "ensemble" and any(
                phase.side == "attacker" for phase in self.phases):
            raise ValueError("sampling.mode=ensemble names an attacker ensemble, which only a "
                             "defender learner can play; give it as defender_sampling")
        return self

    def sampling_for(self, side: Side) -> SamplingConfig:
        """How the learner of `side` draws its opponents."""
        if side == "defender" and self.defender_sampling is not None:
            return self.defender_sampling
        return self.sampling

    def learner_steps(self, side: Side) -> int:
        """Env steps a learner of `side` takes over the whole league: the span of its
        curriculum, which runs on across that learner's phases."""
        return sum(phase.env_steps for phase in self.phases if phase.side == side)

    def steps_before(self, index: int) -> int:
        """League env steps (both sides) taken before phase `index` starts."""
        return sum(phase.env_steps for phase in self.phases[:index])

    @property
    def directory(self) -> Path:
        return self.root / self.name

    @property
    def resolved_database_url(self) -> str:
        return self.database_url or f"sqlite:///{(self.directory / DATABASE_FILE).resolve()}"

    @property
    def total_env_steps(self) -> int:
        return sum(phase.env_steps for phase in self.phases)

    def config_hash(self) -> str:
        """Stable digest of everything that shapes training (not where it is stored)."""
        content = self.model_dump(mode="json", exclude={"root", "database_url"})
        return hashlib.sha256(json.dumps(content, sort_keys=True).encode()).hexdigest()[:16]


class ConfigError(ValueError):
    """A config file that cannot be read, is not YAML, or holds something no field accepts."""


def plain_value_problems(data: Any, where: str = "") -> list[str]:
    """What in a config document no field should take: non-finite numbers (NaN, .inf, 1e400),
    integers beyond MAX_INTEGER, and text that cannot be written back as UTF-8 (a lone
    surrogate). Checked over the whole document, the env and training sections included."""
    if isinstance(data, dict):
        # A key is shown escaped: a lone surrogate in a message would itself be unencodable.
        return [problem for key, value in data.items()
                for problem in (plain_value_problems(key, where) + plain_value_problems(
                    value, f"{where}{str(key).encode('utf-8', 'backslashreplace').decode()}."))]
    if isinstance(data, list):
        return [problem for index, value in enumerate(data)
                for problem in plain_value_problems(value, f"{where}{index}.")]
    field = where.rstrip(".") or "the document"
    if isinstance(data, float) and not math.isfinite(data):
        return [f"{field}: {data} is not a finite number"]
    if isinstance(data, int) and not isinstance(data, bool) and abs(data) > MAX_INTEGER:
        return [f"{field}: integers must be at most {MAX_INTEGER:,} in size"]
    if isinstance(data, str):
        try:
            data.encode("utf-8")
        except UnicodeEncodeError:
            return [f"{field}: the text is not valid Unicode (a lone surrogate)"]
    return []


def load_league_config(path: str | Path) -> LeagueConfig:
    """Read and validate a league YAML file.

    Raises `ConfigError` for a file that cannot be read or parsed, is not a mapping, or holds a
    value no field takes, and `pydantic.ValidationError` (naming the field) for a bad field.
    """
    try:
        with open(path, encoding="utf-8") as handle:
            data = yaml.safe_load(handle)
    except (OSError, UnicodeDecodeError) as error:
        raise ConfigError(f"{path}: cannot read it ({getattr(error, 'strerror', None) or error})") \
            from None
    except yaml.YAMLError as error:  # malformed, or a tag safe_load refuses (!!python/object)
        raise ConfigError(f"{path}: not valid YAML: {' '.join(str(error).split())}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: a league config must be a mapping, got "
                          f"{'an empty file' if data is None else type(data).__name__}")
    problems = plain_value_problems(data)
    if problems:
        raise ConfigError(f"{path}: {'; '.join(problems)}")
    return LeagueConfig.model_validate(data)
