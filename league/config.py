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
from typing import Annotated, Literal

from arboids.envs.config import EnvConfig
from arboids.policies.controllers import PRETRAINED, policy_directory
from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    WithJsonSchema,
    field_validator,
    model_validator,
)
from sqlalchemy import make_url
from sqlalchemy.exc import ArgumentError

from arboids.config_files import read_config_mapping
from arboids.training.config import SACSettings, TrainingSettings

from .domain.limits import MAX_ENV_STEPS, MAX_EPISODES, NAME_PATTERN

LEAGUE_FILE = "league.yaml"  # the config copy kept inside the league directory
DATABASE_FILE = "league.db"

Side = Literal["defender", "attacker"]

# The league's own numbers are strict (no true for 1, no "10" for 10), as its JSON schema says.
# Upper bounds: counts and seeds are stored in 32-bit integer columns (PostgreSQL's INTEGER), and
# round r of a cell is stored under seed + r, so seeds stay far enough below 2**31 for every round.
MAX_SEED = 2**30
MAX_SNAPSHOT_EPISODES = 10_000  # played inside the training process at every snapshot
MAX_PATH_LENGTH = 4096  # Linux's PATH_MAX
MAX_PHASES = 256  # a league's phases each train, snapshot and evaluate: far above any real plan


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
    learner: Literal["main", "exploiter"] = Field(
        "main", description="main: the side's one learner, which runs on from phase to phase. "
        "exploiter (attacker phases): a fresh attacker SAC that trains only against the "
        "current defender (its newest snapshot, else its start) and is thrown away after the "
        "phase, so that each round looks for the defender's weaknesses afresh; its snapshots "
        "(exploiter-pI-STEPS) join the attacker pool like any other.")
    start: Name | None = Field(
        None, description="learner: exploiter only. A learned attacker of the pool (an "
        "imported one, or an earlier exploiter's snapshot) that this exploiter fine-tunes "
        "instead of starting from scratch, with training.sac's initial_alpha and "
        "warmup_actions in place of attacker_sac's, as a started exploit probe does; it must "
        "be in the pool when the phase starts.")

    @model_validator(mode="after")
    def _exploiters_attack(self):
        if self.learner == "exploiter" and self.side != "attacker":
            raise ValueError("learner: exploiter is an attacker that exploits the current "
                             "defender; a defender phase has the main learner only")
        if self.start is not None and self.learner != "exploiter":
            raise ValueError("start names where an exploiter begins; the main learners start "
                             "from `init`")
        return self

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
        "scripted members (APF or Boids, and the zoo) play; the learned snapshots share the rest "
        "equally.")
    shares: dict[Name, Annotated[float, Field(gt=0, le=1, strict=True)]] = Field(
        default_factory=dict, max_length=64, description="mode=mixture or pfsp: fixed shares "
        "of episodes for named pool members, e.g. {apf: 0.25}. In a mixture a scripted "
        "member's share comes out of scripted_weight, and the other members of its group split "
        "the rest; under PFSP the other members split what the shares leave by PFSP weight.")

    @model_validator(mode="after")
    def _shares_in_a_mixture_or_pfsp(self):
        if self.shares and self.mode not in ("mixture", "pfsp"):
            raise ValueError("sampling.shares is for mode=mixture or mode=pfsp")
        if sum(self.shares.values()) > 1 + 1e-9:
            raise ValueError(f"sampling.shares add up to {sum(self.shares.values()):g}, more than 1")
        return self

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
    if value.startswith(PRETRAINED) and not re.fullmatch(NAME_PATTERN,
                                                         value.removeprefix(PRETRAINED)):
        raise ValueError(f"{PRETRAINED}NAME names a shipped policy by a valid name")
    return value


def _memory_database(url) -> bool:
    return (url.database in (None, "", ":memory:") or url.database.startswith("file::memory:")
            or url.query.get("mode") == "memory")


def check_database_url(value: str) -> str:
    """`value` if it can hold a league: a SQLite file or a PostgreSQL database.

    An in-memory SQLite database is refused: every connection gets its own empty one, so the
    rows written at creation are gone for the next request and for the job's process. The
    message never repeats the URL, which may hold a password.
    """
    try:
        url = make_url(value)
    except ArgumentError:
        raise ValueError("not a database URL: use sqlite:///PATH or postgresql://...") from None
    if "@" in (url.host or ""):
        # The driver would split at the first "@" and show the rest of the password as a host.
        raise ValueError("the password holds a raw '@': percent-encode it as %40")
    if url.get_backend_name() not in ("sqlite", "postgresql", "postgres"):
        raise ValueError(f"a league is stored in SQLite or PostgreSQL, not "
                         f"{url.get_backend_name()!r}")
    if url.get_backend_name() == "sqlite" and _memory_database(url):
        raise ValueError("an in-memory SQLite database cannot hold a league (each connection "
                         "sees its own, empty one): name a file, sqlite:///PATH")
    return value


# The JSON schema states the length rule; the validator checks the rest.
InitSource = Annotated[str, Field(min_length=1, max_length=MAX_PATH_LENGTH),
                       AfterValidator(_valid_source)]


class InitConfig(_Section):
    """Where the learners start instead of from scratch (`league/warm_start.py`).

    A value that is a valid member name names a member of this league's pool (one imported
    after `arboids league init`, say); `pretrained:NAME` names a policy shipped with the
    package (`policies/pretrained/NAME`); anything else is a path: a run directory (its latest
    checkpoint), a checkpoint, `RUN_DIR/best` or a snapshot directory. Write `./NAME` for a
    directory whose name is also a valid member name. A relative path read from a config file
    is relative to that file's folder (`load_league_config`).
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

    @staticmethod
    def path_of(source: str) -> Path:
        """The directory a source that is not a member names."""
        return policy_directory(source)


ParamValue = float | tuple[float, float]


class ScriptedAttackerConfig(_Section):
    """A scripted attacker (`arboids.envs.scripted`, docs/zoo.md): its kind, and a value or a
    [low, high] range drawn per episode for each parameter it names (the rest keep their
    default ranges)."""

    kind: str = Field(description="A scripted attacker kind: apf or a zoo strategy.")
    name: Name | None = Field(None, description="Its name in the league (default: the kind).")
    params: dict[str, ParamValue] = Field(default_factory=dict, max_length=16)

    @model_validator(mode="after")
    def _a_scripted_attacker(self):
        from arboids.envs.scripted import SCRIPTED, check_params

        if SCRIPTED.get(self.kind) is None or SCRIPTED[self.kind].side != "attacker":
            attackers = sorted(k for k, p in SCRIPTED.items() if p.side == "attacker")
            raise ValueError(f"{self.kind!r} is not a scripted attacker; expected one of "
                             f"{attackers}")
        check_params(self.kind, self.params)
        return self

    @property
    def member_name(self) -> str:
        return self.name or self.kind


class LeagueConfig(_Section):
    """A league: its name and storage, env, phases, sampling, evaluation and training."""

    name: Name = Field(description="League name; also the directory name under `root`.")
    root: Path = Field(Path("leagues"), description="Folder that holds one directory per league.")
    database_url: str | None = Field(
        None, description="SQLAlchemy URL; default a SQLite file league.db in the league "
        "directory, where a relative sqlite:///PATH lies too. A postgresql:// URL uses "
        "psycopg 3.")
    env: EnvConfig = Field(default_factory=EnvConfig, description="The environment.")
    phases: list[PhaseConfig] = Field(min_length=1, max_length=MAX_PHASES,
                                      description="Phases, run in order.")
    sampling: SamplingConfig = Field(default_factory=SamplingConfig,
                                     description="How each learner draws its opponents.")
    defender_sampling: SamplingConfig | None = Field(
        None, description="How the defender learner draws its attackers, where it differs "
        "from `sampling` (which then holds for the attacker learner only): e.g. a mixture of "
        "the attacker pool against PFSP for the attackers.")
    evaluation: EvaluationConfig = Field(default_factory=EvaluationConfig)
    init: InitConfig = Field(default_factory=InitConfig,
                             description="Where each learner starts (both optional).")
    zoo: list[ScriptedAttackerConfig] = Field(
        default_factory=list, max_length=64, description="Scripted attackers that join the "
        "attacker pool at init: defender learners train against them like any member, and "
        "they take part in the matrix and the ratings.")
    gauntlet: list[ScriptedAttackerConfig] = Field(
        default_factory=list, max_length=64, description="Evaluation-only attackers: every "
        "defender snapshot plays each of them on the evaluation seeds (evaluations.csv, "
        "phases.png), and no learner ever trains against them.")
    training: TrainingSettings = Field(
        default_factory=TrainingSettings, description="How each learner trains: the same "
        "typed section `arboids train` reads (seed, defender, model, sac, curriculum, "
        "runners). The league owns the env, the step budgets (phases) and the opponents.")
    attacker_sac: dict[str, float | int | str | None] = Field(
        default_factory=dict, max_length=32, description="`training.sac` values that differ "
        "for the attacker learners (the main attacker and every exploiter). They start from "
        "scratch where the defender often fine-tunes a trained start, and a fresh learner wants "
        "a fresh learner's settings: e.g. {initial_alpha: 1.0, warmup_actions: uniform, "
        "eval_polyak: 0.0} beside a defender's 0.01, policy and 0.95. An attacker learner "
        "that starts from a learned attacker (init.attacker, a phase's start) takes "
        "training.sac's initial_alpha and warmup_actions instead: it fine-tunes.")

    @field_validator("database_url")
    @classmethod
    def _database_holds_a_league(cls, value: str | None) -> str | None:
        return None if value is None else check_database_url(value)

    @model_validator(mode="after")
    def _one_defender_start(self):
        # The clone would fit a start that the warm start then overwrites.
        if self.init.defender is not None and self.training.prior.clone_steps:
            raise ValueError("init.defender and training.prior.clone_steps both give the "
                             "defender its start; set one of them")
        return self

    @model_validator(mode="after")
    def _scripted_names_are_unique(self):
        names = ["boids", "apf"] + [a.member_name for a in self.zoo + self.gauntlet]
        repeated = sorted({n for n in names if names.count(n) > 1})
        if repeated:
            raise ValueError(f"zoo and gauntlet names must be unique and differ from boids and "
                             f"apf; repeated: {repeated} (give each a name:)")
        return self

    @model_validator(mode="after")
    def _named_ensemble_trains_defenders(self):
        # A named ensemble mixes attackers: an attacker learner has no use for it.
        if self.sampling_for("attacker").mode == "ensemble" and any(
                phase.side == "attacker" for phase in self.phases):
            raise ValueError("sampling.mode=ensemble names an attacker ensemble, which only a "
                             "defender learner can play; give it as defender_sampling")
        return self

    def unfit_phases(self, start: int = 0) -> list[str]:
        """Why the phases from `start` on cannot run as written, one line each ([] if all can).

        A learner trains in whole iterations (`training.runners.iteration_steps`), so a phase
        can only end, and snapshot, where one ends: a phase length or a snapshot interval that
        is not a whole number of iterations would be run longer than asked and misnamed.
        """
        runners = self.training.runners
        iteration = runners.iteration_steps
        problems = []
        for index, phase in enumerate(self.phases[start:], start):
            for field in ("env_steps", "snapshot_every"):
                steps = getattr(phase, field)
                if steps is not None and steps % iteration:
                    problems.append(
                        f"phases.{index}.{field}={steps} is not a whole number of training "
                        f"iterations of {iteration} env steps (runners.steps_per_iteration "
                        f"{runners.steps_per_iteration} rounded up to whole samples of "
                        f"envs_per_runner x rollout_fragment_length = "
                        f"{runners.envs_per_runner * runners.rollout_fragment_length}); use a "
                        f"multiple of {iteration}")
        return problems

    @model_validator(mode="after")
    def _attacker_sac_is_sac(self):
        try:  # an unknown key or a bad value fails here, at load
            self.training_for("attacker")
        except ValidationError as error:
            problems = "; ".join(f"{'.'.join(map(str, e['loc']))}: {e['msg']}" for e in error.errors())
            raise ValueError(f"attacker_sac: {problems}") from None
        return self

    def training_for(self, side: Side) -> TrainingSettings:
        """How the learner of `side` trains: `training`, with `attacker_sac` for attackers."""
        if side == "defender" or not self.attacker_sac:
            return self.training
        sac = SACSettings.model_validate({**self.training.sac.model_dump(), **self.attacker_sac})
        return self.training.model_copy(update={"sac": sac})

    def sampling_for(self, side: Side) -> SamplingConfig:
        """How the learner of `side` draws its opponents."""
        if side == "defender" and self.defender_sampling is not None:
            return self.defender_sampling
        return self.sampling

    def learner_steps(self, side: Side) -> int:
        """Env steps a learner of `side` takes over the whole league: the span of its
        curriculum, which runs on across that learner's phases."""
        return sum(phase.env_steps for phase in self.phases
                   if phase.side == side and phase.learner == "main")

    def steps_before(self, index: int) -> int:
        """League env steps (both sides) taken before phase `index` starts."""
        return sum(phase.env_steps for phase in self.phases[:index])

    @property
    def directory(self) -> Path:
        return self.root / self.name

    @property
    def resolved_database_url(self) -> str:
        """The URL to open. A relative SQLite path lies in the league directory, so that every
        process finds the same file, whichever folder it runs in."""
        if self.database_url is None:
            return f"sqlite:///{(self.directory / DATABASE_FILE).resolve()}"
        url = make_url(self.database_url)
        if url.get_backend_name() != "sqlite" or Path(url.database).is_absolute():
            return self.database_url
        return url.set(database=str((self.directory / url.database).resolve())).render_as_string(
            hide_password=False)

    def anchored(self, folder: Path) -> LeagueConfig:
        """This config with its relative paths (`root`, `init`'s paths) taken from `folder`,
        the folder of the file it was read from, not from wherever the process runs."""
        folder = Path(folder).absolute()
        starts = {side: source if source is None or InitConfig.is_member(source)
                  or source.startswith(PRETRAINED) else str(folder / Path(source).expanduser())
                  for side, source in (("defender", self.init.defender),
                                       ("attacker", self.init.attacker))}
        # The root is resolved for the messages that show it; a start is not, since the links
        # on its way are what the warm start checks.
        return self.model_copy(update={"root": (folder / self.root).resolve(),
                                       "init": InitConfig(**starts)})

    @property
    def total_env_steps(self) -> int:
        return sum(phase.env_steps for phase in self.phases)

    def config_hash(self) -> str:
        """Stable digest of everything that shapes training (not where it is stored)."""
        content = self.model_dump(mode="json", exclude={"root", "database_url"})
        return hashlib.sha256(json.dumps(content, sort_keys=True).encode()).hexdigest()[:16]


def load_league_config(path: str | Path) -> LeagueConfig:
    """Read and validate a league YAML file; its relative paths are relative to its folder.

    Raises `ConfigError` for a file that cannot be read or parsed, is not a mapping, or holds a
    value no field takes, and `pydantic.ValidationError` (naming the field) for a bad field.
    """
    data = read_config_mapping(path, "a league config")
    return LeagueConfig.model_validate(data).anchored(Path(path).parent)
