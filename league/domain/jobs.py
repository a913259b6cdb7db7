"""What a league job does and where it is in its life: one schema for the CLI, the API and the
worker.

A job's parameters are stored on its row as the JSON of one of these models and validated again
by the worker that runs it, so a row edited by hand cannot make the worker do something the
API would have refused.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, ValidationInfo, field_validator

from .limits import MAX_ENV_STEPS, MAX_EPISODES, NAME_PATTERN

ACTIVE = ("queued", "running")  # its worker is expected to write the row again
FINAL = ("succeeded", "failed", "cancelled")  # nothing writes the row any more
STATUSES = ACTIVE + FINAL
RUNNERS = ("local", "ray")  # a process on the host that queued it, or a Ray job on the cluster

Name = Annotated[str, Field(pattern=NAME_PATTERN, examples=["quick"])]

# What an evaluation plays against: "pool", an ensemble's name, or a scripted attacker written as
# `arboids.envs.scripted.parse_spec` reads it, KIND or KIND:NAME=VALUE,NAME=LOW..HIGH
# (docs/zoo.md). Numbers are plain decimals of bounded length, so each one is finite. Which
# kinds and parameters exist is the simulator's table, which this layer does not load: the
# requests of the CLI and the API name them (`services.evaluations.EvaluateRequest`), and the
# worker checks a stored row's again before it plays.
SCRIPTED_SEPARATOR = ":"
_NUMBER = r"-?[0-9]{1,9}(?:\.[0-9]{1,9})?"
SPEC_VALUE = rf"{_NUMBER}(?:\.\.{_NUMBER})?"  # a fixed value, or LOW..HIGH drawn per episode
_PARAMETER = rf"[a-z][a-z_]{{0,31}}={SPEC_VALUE}"
AGAINST_PATTERN = (rf"^[a-z0-9][a-z0-9_-]{{0,63}}"
                   rf"(?::(?:{_PARAMETER}(?:,{_PARAMETER}){{0,15}})?)?$")
MAX_AGAINST_CHARS = 256
AGAINST_HELP = ('"pool", an ensemble name, or a scripted attacker: KIND or '
                'KIND:NAME=VALUE,NAME=LOW..HIGH (docs/zoo.md). A bare name is the league\'s '
                'ensemble where it has one by that name, else the scripted attacker; KIND: is '
                'always the scripted attacker.')


class _Params(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class RunPhases(_Params):
    """Run what is left of the league's phases, then fill the matrix and re-rate."""

    kind: Literal["resume"] = "resume"


class FillMatrix(_Params):
    """Fill the cross-play matrix (least-played cells first), then re-rate."""

    kind: Literal["matrix"] = "matrix"
    episodes: int | None = Field(None, gt=0, le=MAX_EPISODES, strict=True,
                                 description="Episodes per cell to reach.")


class Evaluate(_Params):
    """Evaluate one member against the pool or a named ensemble, then re-rate; or a defender
    against one scripted attacker on the league's evaluation seeds."""

    kind: Literal["evaluate"] = "evaluate"
    member: Name
    against: str = Field("pool", pattern=AGAINST_PATTERN, max_length=MAX_AGAINST_CHARS,
                         description=AGAINST_HELP)


def names_scripted(against: str) -> bool:
    """Whether `against` can only be a scripted attacker (KIND: with or without parameters)."""
    return SCRIPTED_SEPARATOR in against


MAX_PROBE_SEEDS = 8
MAX_PROBE_CHECKPOINTS = 20  # per probe: each one is a snapshot on disk and an evaluation


class Exploit(_Params):
    """Exploitability probe: train fresh attackers against one frozen defender, each from its
    own seed, and evaluate each one every `every` env steps."""

    kind: Literal["exploit"] = "exploit"
    defender: Name
    steps: int = Field(gt=0, le=MAX_ENV_STEPS, strict=True,
                       description="Env steps to train each probe attacker.")
    seeds: int = Field(1, ge=1, le=MAX_PROBE_SEEDS, strict=True,
                       description="Probes trained, each from its own seed (0, 1, ...).")
    every: int | None = Field(None, gt=0, le=MAX_ENV_STEPS, strict=True,
                              description="Evaluate each probe every this many env steps as "
                                          "well as at the end (default: at the end only).")
    start: Name | None = Field(None, description="A learned attacker of the pool that every "
                               "probe starts from (default: from scratch).")

    @field_validator("every")
    @classmethod
    def _checkpoints_bounded(cls, every: int | None, info: ValidationInfo) -> int | None:
        steps = info.data.get("steps")
        if every is None or steps is None:  # steps failed its own check
            return every
        if every > steps:
            raise ValueError(f"{every} exceeds steps={steps}")
        if -(-steps // every) > MAX_PROBE_CHECKPOINTS:
            raise ValueError(f"{every} makes more than {MAX_PROBE_CHECKPOINTS} checkpoints of "
                             f"{steps} steps")
        return every


JobParams = Annotated[RunPhases | FillMatrix | Evaluate | Exploit, Field(discriminator="kind")]
KINDS = ("resume", "matrix", "evaluate", "exploit")
_ADAPTER: TypeAdapter[JobParams] = TypeAdapter(JobParams)


def read_params(kind: str, params: dict[str, Any]) -> JobParams:
    """The parameters of a stored job (kind and params columns), validated."""
    return _ADAPTER.validate_python({**params, "kind": kind})


def stored_params(params: JobParams) -> dict[str, Any]:
    """What the row's params column holds: every field but the kind (a column of its own)."""
    return params.model_dump(mode="json", exclude={"kind"})
