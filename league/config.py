"""The validated schema of a league run (issue 4, section 9).

One YAML file describes a league: where it lives, which database holds its state, the
environment, the alternating phases, how opponents are drawn, how the cross-play matrix is
evaluated, and the training hyperparameters. An unknown key or a bad value is an error that
names the field (pydantic's `loc`), raised once at load time.
"""

from __future__ import annotations

import hashlib
import json
import re
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Literal

import yaml
from arboids.envs.config import EnvConfig
from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    field_validator,
    model_validator,
)

if TYPE_CHECKING:
    from arboids.training.config import TrainConfig

NAME_PATTERN = r"^[a-z0-9][a-z0-9_-]{0,63}$"
LEAGUE_FILE = "league.yaml"  # the config copy kept inside the league directory
DATABASE_FILE = "league.db"

Side = Literal["defender", "attacker"]
LEAGUE_OWNED_TRAINING_KEYS = {"env", "total_steps", "attacker"}


def _valid_name(value: str) -> str:
    # Names become directory names and URL parts: no separators, dots or upper case.
    if not re.fullmatch(NAME_PATTERN, value):
        raise ValueError(f"{value!r} is not a valid name (lower-case letters, digits, '_' and "
                         f"'-', starting with a letter or digit, at most 64 characters)")
    return value


Name = Annotated[str, AfterValidator(_valid_name)]


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class PhaseConfig(_Section):
    """One phase: `side` learns for `env_steps`, the other side is frozen."""

    side: Side = Field(description="Which side trains in this phase.")
    env_steps: int = Field(gt=0, description="Environment steps the learner takes in this phase.")
    snapshot_every: int | None = Field(
        None, gt=0,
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

    mode: Literal["latest", "uniform", "pfsp", "ensemble"] = Field(
        "pfsp", description="latest snapshot only, uniform over the pool, PFSP, or a named "
        "attacker ensemble's mixing weights.")
    weighting: Literal["hard", "var"] = Field(
        "hard", description="PFSP weighting: hard (1-p)^k or var p(1-p), p = learner win rate.")
    k: float = Field(2.0, gt=0, description="Exponent of the hard PFSP weighting.")
    window: int = Field(
        100, gt=0, description="Recent training episodes per opponent behind the win rate p.")
    ensemble: Name | None = Field(None, description="Ensemble name, required by mode=ensemble.")

    @model_validator(mode="after")
    def _ensemble_named(self):
        if (self.mode == "ensemble") != (self.ensemble is not None):
            raise ValueError("sampling.ensemble is required with mode=ensemble and only then")
        return self


class EvaluationConfig(_Section):
    """Cross-play matrix evaluation: the same seeds for every cell."""

    episodes_per_cell: int = Field(100, gt=0, description="Episodes per matrix cell per round.")
    seed: int = Field(0, ge=0, description="Base seed; round r of a cell plays seed + r.")
    batch: int = Field(1024, gt=0, description="Episodes simulated at once by one task.")


class LeagueConfig(_Section):
    """A league: its name and storage, env, phases, sampling, evaluation and training."""

    name: Name = Field(description="League name; also the directory name under `root`.")
    root: Path = Field(Path("leagues"), description="Folder that holds one directory per league.")
    database_url: str | None = Field(
        None, description="SQLAlchemy URL; default a SQLite file league.db in the league "
        "directory. A postgresql:// URL uses psycopg 3.")
    env: EnvConfig = Field(default_factory=EnvConfig, description="The environment.")
    phases: list[PhaseConfig] = Field(min_length=1, description="Phases, run in order.")
    sampling: SamplingConfig = Field(default_factory=SamplingConfig)
    evaluation: EvaluationConfig = Field(default_factory=EvaluationConfig)
    training: dict[str, Any] = Field(
        default_factory=dict, description="Training settings: any section of "
        "`arboids.training.config.TrainConfig` except the ones the league owns (env, "
        "total_steps, attacker).")

    @field_validator("training")
    @classmethod
    def _valid_training(cls, value: dict[str, Any]) -> dict[str, Any]:
        # Imported here: the training package is only needed once a config has a training part.
        from arboids.training.config import TrainConfig

        owned = sorted(LEAGUE_OWNED_TRAINING_KEYS & value.keys())
        if owned:
            raise ValueError(f"training.{owned[0]} is set by the league (env, phases), not here")
        try:
            TrainConfig.model_validate(value)
        except ValidationError as error:
            problems = "; ".join(
                f"training.{'.'.join(map(str, e['loc']))}: {e['msg']}" for e in error.errors())
            raise ValueError(problems) from None
        return value

    def train_config(self, total_steps: int) -> TrainConfig:
        """The training settings of one phase of `total_steps` env steps."""
        from arboids.training.config import TrainConfig

        return TrainConfig.model_validate(
            {**self.training, "env": self.env, "total_steps": total_steps})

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


def load_league_config(path: str | Path) -> LeagueConfig:
    """Read and validate a league YAML file; raises `pydantic.ValidationError` naming the field."""
    with open(path, encoding="utf-8") as handle:
        data = yaml.safe_load(handle)
    if not isinstance(data, dict):
        raise ValueError(f"{path}: a league config must be a mapping, got {type(data).__name__}")
    return LeagueConfig.model_validate(data)
