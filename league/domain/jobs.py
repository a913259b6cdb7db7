"""What a league job does and where it is in its life: one schema for the CLI, the API and the
worker.

A job's parameters are stored on its row as the JSON of one of these models and validated again
by the worker that runs it, so a row edited by hand cannot make the worker do something the
API would have refused.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, TypeAdapter

from .limits import MAX_ENV_STEPS, MAX_EPISODES, NAME_PATTERN

ACTIVE = ("queued", "running")  # its worker is expected to write the row again
FINAL = ("succeeded", "failed", "cancelled")  # nothing writes the row any more
STATUSES = ACTIVE + FINAL
RUNNERS = ("local", "ray")  # a process on the host that queued it, or a Ray job on the cluster

Name = Annotated[str, Field(pattern=NAME_PATTERN, examples=["quick"])]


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
    """Evaluate one member against the pool or a named ensemble, then re-rate."""

    kind: Literal["evaluate"] = "evaluate"
    member: Name
    against: Name = Field("pool", description='"pool" or an ensemble name.')


class Exploit(_Params):
    """Exploitability probe: train a fresh attacker against one frozen defender."""

    kind: Literal["exploit"] = "exploit"
    defender: Name
    steps: int = Field(gt=0, le=MAX_ENV_STEPS, strict=True,
                       description="Env steps to train the probe attacker.")


JobParams = Annotated[RunPhases | FillMatrix | Evaluate | Exploit, Field(discriminator="kind")]
KINDS = ("resume", "matrix", "evaluate", "exploit")
_ADAPTER: TypeAdapter[JobParams] = TypeAdapter(JobParams)


def read_params(kind: str, params: dict[str, Any]) -> JobParams:
    """The parameters of a stored job (kind and params columns), validated."""
    return _ADAPTER.validate_python({**params, "kind": kind})


def stored_params(params: JobParams) -> dict[str, Any]:
    """What the row's params column holds: every field but the kind (a column of its own)."""
    return params.model_dump(mode="json", exclude={"kind"})
