"""What the league shows its users: the `...Public` models of the HTTP API's responses, the CLI's
--json output and the dashboard's pages, and the conversions from what the services return.
One place, so that a route, a command and a page never disagree, and no front end imports
another for them."""

from __future__ import annotations

from datetime import datetime
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from . import leagues, matrix, ratings


class RowPublic(BaseModel):
    """A view read from the attributes of a row or a dataclass."""

    model_config = ConfigDict(from_attributes=True)


class MemberPublic(RowPublic):
    id: int
    name: str
    side: str
    kind: str
    params: dict[str, float | list[float]] = Field(
        default_factory=dict, description="A scripted member's parameters: a value, or "
        "[low, high] drawn per episode (docs/zoo.md).")
    phase: int | None
    env_steps: int
    parent_id: int | None
    config_hash: str | None
    created_at: datetime


class PhasePublic(RowPublic):
    index: int
    side: str
    status: str
    env_steps: int
    target_steps: int
    started_at: datetime | None
    finished_at: datetime | None


class LeaguePublic(BaseModel):
    name: str
    config_hash: str
    phases: list[PhasePublic]
    members: dict[str, int]
    cells_played: int
    cells_total: int


class RatingPublic(BaseModel):
    member: str
    role: str
    mu: float
    sigma: float
    ordinal: float = Field(description="Conservative score mu - 3 sigma (the sort key).")
    updated_at: datetime
    champion: bool = Field(False, description=(
        "Whether this is the league's champion defender (`arboids league champion`): the best "
        "worst case over APF, the gauntlet and the matrix, not the top of the board. At most "
        "one row; none before a defender snapshot is evaluated."))


class NashPublic(BaseModel):
    value: float = Field(description="Defender success at the equilibrium.")
    defender_mixture: dict[str, float]
    attacker_mixture: dict[str, float]
    defender_scores: dict[str, float]
    attacker_scores: dict[str, float]
    left_out: list[str] = Field(description="Members with cells not played yet.")


class RatingsPublic(BaseModel):
    defender: list[RatingPublic]
    attacker: list[RatingPublic]
    nash: NashPublic | None


class CellPublic(BaseModel):
    defender: str
    attacker: str
    matches: int
    episodes: int
    successes: int
    success_rate: float
    capture: int
    breach: int
    collision: int
    timeout: int
    passed: int


class MatrixPublic(BaseModel):
    defenders: list[str]
    attackers: list[str]
    cells: list[CellPublic]


class JobPublic(BaseModel):
    id: str
    league: str
    kind: str
    params: dict[str, Any] = Field(description="The job's parameters (besides its kind).")
    runner: Literal["local", "ray"] = Field(
        description="Where its worker runs: a process of the server's host, or a Ray job.")
    status: Literal["queued", "running", "succeeded", "failed", "cancelled"]
    progress: float = Field(description="Fraction done, 0 to 1.")
    message: str = Field(description="What it is doing, or why it ended.")
    log_tail: str = Field(description="The last lines of its log (server paths as <root>).")
    created_at: datetime
    started_at: datetime | None
    finished_at: datetime | None
    updated_at: datetime


class EnsemblePublic(BaseModel):
    name: str
    mixture: dict[str, float] = Field(description="Member -> normalised weight.")


# --- conversions from what the services return ----------------------------------------------


def ratings_public(boards: dict[str, list], view: ratings.NashView | None,
                   champion: str | None = None) -> RatingsPublic:
    """`boards` as from `ratings.ratings`; `view` from `ratings.nash` (or None); `champion` the
    champion defender's name (`champion.champion`), marked on its row."""
    rows = {role: [RatingPublic(member=m.name, role=r.role, mu=r.mu, sigma=r.sigma,
                                ordinal=r.mu - 3 * r.sigma, updated_at=r.updated_at,
                                champion=r.role == "defender" and m.name == champion)
                   for r, m in pairs] for role, pairs in boards.items()}
    nash = None
    if view is not None and view.result is not None:
        result = view.result
        nash = NashPublic(value=result.value, defender_mixture=result.defender_mixture,
                          attacker_mixture=result.attacker_mixture,
                          defender_scores=result.defender_scores,
                          attacker_scores=result.attacker_scores, left_out=view.left_out)
    return RatingsPublic(**rows, nash=nash)


def matrix_public(current: matrix.Matrix) -> MatrixPublic:
    cells = []
    for defender in current.defenders:
        for attacker in current.attackers:
            cell = current.cell(defender, attacker)
            if cell is not None:
                cells.append(CellPublic(
                    defender=defender.name, attacker=attacker.name, matches=cell.matches,
                    episodes=cell.episodes, successes=cell.successes,
                    success_rate=cell.counts.success_rate, capture=cell.capture,
                    breach=cell.breach, collision=cell.collision, timeout=cell.timeout,
                    passed=cell.passed))
    return MatrixPublic(defenders=[m.name for m in current.defenders],
                        attackers=[m.name for m in current.attackers], cells=cells)


def league_public(current: leagues.LeagueStatus) -> LeaguePublic:
    return LeaguePublic(name=current.name, config_hash=current.config_hash,
                        phases=[PhasePublic.model_validate(p) for p in current.phases],
                        members=current.members, cells_played=current.cells_played,
                        cells_total=current.cells_total)


def ensemble_public(mix) -> EnsemblePublic:
    """`mix` as from `service.get_ensemble` or `service.create_ensemble`."""
    return EnsemblePublic(name=mix.name, mixture=mix.mixture())


def job_public(league_name: str, job) -> JobPublic:
    return JobPublic(id=job.id, league=league_name, kind=job.kind, params=job.params,
                     runner=job.runner, status=job.status, progress=job.progress,
                     message=job.message, log_tail=job.log_tail, created_at=job.created_at,
                     started_at=job.started_at, finished_at=job.finished_at,
                     updated_at=job.updated_at)
