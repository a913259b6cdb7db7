"""Request bodies and error answers. Responses are the `...Public` models of `services.views`,
which the CLI's --json output and the dashboard share, so rows never leak as-is."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from arboids.config_files import plain_value_problems

from ..config import LeagueConfig
from ..domain.jobs import Exploit, FillMatrix, JobParams, Name, RunPhases, read_params
from ..services.evaluations import EvaluateRequest
from ..services.views import RowPublic


class _Request(BaseModel):
    model_config = ConfigDict(extra="forbid")


class EpisodePublic(RowPublic):
    """One episode of a pairing, as `services.episodes.episode` plays it."""

    defender: str
    attacker: str
    seed: int
    agility: float = Field(description="The episode's attacker agility L.")
    n_defenders: int
    outcome: Literal["breach", "collision", "capture", "passed", "timeout"]
    defenders_win: bool = Field(description="A capture or a timeout.")
    steps: int = Field(description="Actions taken; the outcome came on the last one.")
    step_seconds: float = Field(description="Seconds per action.")
    target_radius: float = Field(description="Metres: the attacker breaches inside it.")
    capture_radius: float = Field(description="Metres: a defender this close captures.")
    x: list[list[float]] = Field(description=(
        "Metres, one row per step 0..steps, one column per boat: the defenders, then the attacker."))
    y: list[list[float]] = Field(description="Metres, as `x`.")
    heading: list[list[float]] = Field(description="Radians in (-pi, pi] from the x axis, as `x`.")


# Which of the server's files and rows a league writes, or reads (a warm start copies the
# server's files in), is the server's decision.
SERVER_CHOSEN = ("root", "database_url", "init")


def _hide_server_chosen(schema: dict[str, Any]) -> None:
    for key in SERVER_CHOSEN:
        schema["properties"].pop(key)


class LeagueCreate(LeagueConfig):
    """A league config as a client sends it: everything but where it is stored."""

    model_config = ConfigDict(json_schema_extra=_hide_server_chosen)

    @model_validator(mode="before")
    @classmethod
    def _plain_and_unplaced(cls, value: Any) -> Any:
        if isinstance(value, dict):
            for key in SERVER_CHOSEN:
                if key in value:
                    raise ValueError(f"config.{key} is the server's choice and may not be sent")
            problems = plain_value_problems(value)
            if problems:
                raise ValueError("; ".join(problems))
        return value


class StartJob(_Request):
    """Create a league from `config` and run its phases (a `resume` job)."""

    kind: Literal["start"]
    config: LeagueCreate


# The other jobs are the shared job parameters (`domain.jobs`) and the league they run on.


class _OnLeague(_Request):
    league: Name | None = Field(None, description=(
        "League name; may be left out when the server holds exactly one league."))


class ResumeJob(RunPhases, _OnLeague):
    kind: Literal["resume"]
    league: Name


class MatrixJob(FillMatrix, _OnLeague):
    kind: Literal["matrix"]


class EvaluateJob(EvaluateRequest, _OnLeague):
    kind: Literal["evaluate"]


class ExploitJob(Exploit, _OnLeague):
    kind: Literal["exploit"]


JobCreate = Annotated[StartJob | ResumeJob | MatrixJob | EvaluateJob | ExploitJob,
                      Field(discriminator="kind")]


class EvaluationCreate(EvaluateRequest, _OnLeague):
    """Evaluate one member against the pool or a named ensemble, or a defender against one
    scripted attacker on the league's evaluation seeds (runs as a job)."""


def job_params(body: _OnLeague) -> JobParams:
    """The job parameters a request carries (all of it but the league)."""
    return read_params(body.kind, body.model_dump(exclude={"kind", "league"}))


# Weights are relative. The bounds keep the sum of 256 of them finite and every normalised weight
# above 0, which the database requires (1e308 twice sums to infinity; 5e-324 beside 1 is 0).
MIN_WEIGHT, MAX_WEIGHT = 1e-6, 1e6
Weight = Annotated[float, Field(ge=MIN_WEIGHT, le=MAX_WEIGHT, allow_inf_nan=False)]


class EnsembleCreate(_Request):
    """A named mixture of attacker pool members; the weights are normalised to sum to 1."""

    league: Name | None = None
    name: Name
    # The keys' pattern alone (patternProperties) would leave any other key open in the schema.
    weights: dict[Name, Weight] = Field(min_length=1, max_length=256,
                                        json_schema_extra={"additionalProperties": False},
                                        examples=[{"apf": 0.5, "attacker-p1-2000": 0.5}])


# --- error answers, as the OpenAPI document lists them -----------------------------------------


class ErrorPublic(BaseModel):
    detail: str = Field(description="What was refused and why, in one line.")


class FieldErrorPublic(BaseModel):
    loc: list[str | int] = Field(description="Where the field is, e.g. body, start, config, name.")
    msg: str
    type: str


class ValidationErrorPublic(BaseModel):
    detail: list[FieldErrorPublic]
    message: str = Field(description="One line naming each field and its problem.")


_ERRORS = {
    400: "Refused: the league is not named where several exist, or the request is not possible "
         "(the detail says why).",
    401: "No bearer token.",
    403: "The bearer token is not valid.",
    404: "No such league, member, ensemble or job.",
    409: "The league is being written by another job or process, exists with another config, "
         "or its stored league.yaml no longer validates.",
    413: "The request body is over the size limit.",
    422: "A parameter or a field of the body is invalid; `message` names each.",
    503: "The league's database cannot be reached or read (the detail says why).",
}


def error_responses(*codes: int) -> dict[int | str, dict[str, Any]]:
    """The `responses` of a route that answers with these error codes."""
    return {code: {"model": ValidationErrorPublic if code == 422 else ErrorPublic,
                   "description": _ERRORS[code]} for code in codes}
