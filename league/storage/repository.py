"""Keyword-only functions that read and write league rows.

Each takes the caller's `Session` and only flushes: the service layer owns the transaction,
so a multi-row operation becomes visible all at once or not at all.
"""

from __future__ import annotations

import uuid
from collections.abc import Iterable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass

from sqlalchemy import delete, func, select, update
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from arboids.stats import OutcomeCounts

from ..domain.jobs import FINAL
from ..errors import Conflict
from .models import (
    LOG_TAIL_CHARS,
    OUTCOME_COLUMNS,
    Ensemble,
    EnsembleMember,
    Job,
    League,
    Match,
    Phase,
    PoolMember,
    Rating,
    utcnow,
)

# --- unique keys -------------------------------------------------------------------------

# What each driver says when a unique constraint (or a primary key) refuses a row: PostgreSQL's
# SQLSTATE, and the extended result code that Python's sqlite3 names.
_UNIQUE_SQLSTATE = "23505"
_SQLITE_UNIQUE = ("SQLITE_CONSTRAINT_UNIQUE", "SQLITE_CONSTRAINT_PRIMARYKEY")


def is_unique_violation(error: IntegrityError) -> bool:
    return (getattr(error.orig, "sqlstate", None) == _UNIQUE_SQLSTATE
            or getattr(error.orig, "sqlite_errorname", None) in _SQLITE_UNIQUE)


@contextmanager
def refuse_taken(message: str) -> Iterator[None]:
    """Turn a unique key that refuses a write of the block into `Conflict(message)`.

    A name is taken when the database says so, not when a look beforehand finds it: two writers
    that race on one name both look before either commits, and only the constraint sees the
    second one (PostgreSQL raises at once, SQLite once the first writer commits). Wrap the whole
    transaction, `with refuse_taken(...), sessions.begin() as session:`, so that it has been
    rolled back when the Conflict is raised. Any other integrity error is left as it is: it is
    a bug, not a race.
    """
    try:
        yield
    except IntegrityError as error:
        if not is_unique_violation(error):
            raise
        raise Conflict(message) from None


# --- leagues -----------------------------------------------------------------------------


def get_league(*, session: Session, name: str) -> League | None:
    return session.scalar(select(League).where(League.name == name))


def create_league(*, session: Session, name: str, config_hash: str) -> League:
    league = League(name=name, config_hash=config_hash)
    session.add(league)
    session.flush()
    return league


# --- pool members ------------------------------------------------------------------------


def add_member(*, session: Session, league_id: int, name: str, side: str, kind: str,
               phase: int | None = None, env_steps: int = 0, parent_id: int | None = None,
               config_hash: str | None = None, path: str | None = None,
               params: dict | None = None) -> PoolMember:
    member = PoolMember(league_id=league_id, name=name, side=side, kind=kind, phase=phase,
                        env_steps=env_steps, parent_id=parent_id, config_hash=config_hash,
                        path=path, params=dict(params or {}))
    session.add(member)
    session.flush()
    return member


def list_members(*, session: Session, league_id: int, side: str | None = None) -> list[PoolMember]:
    query = select(PoolMember).where(PoolMember.league_id == league_id)
    if side is not None:
        query = query.where(PoolMember.side == side)
    return list(session.scalars(query.order_by(PoolMember.id)))


def get_member(*, session: Session, league_id: int, name: str) -> PoolMember | None:
    return session.scalar(select(PoolMember).where(PoolMember.league_id == league_id,
                                                   PoolMember.name == name))


def latest_snapshot(*, session: Session, league_id: int, side: str) -> PoolMember | None:
    """The side's most recent training snapshot (imported and scripted members excluded)."""
    return session.scalar(
        select(PoolMember)
        .where(PoolMember.league_id == league_id, PoolMember.side == side,
               PoolMember.phase.is_not(None))
        .order_by(PoolMember.id.desc()).limit(1))


# --- phases ------------------------------------------------------------------------------


def ensure_phases(*, session: Session, league_id: int,
                  plan: Iterable[tuple[str, int]]) -> list[Phase]:
    """Create the phase rows of `plan` [(side, target_steps)] that do not exist yet."""
    existing = {phase.index: phase for phase in list_phases(session=session, league_id=league_id)}
    for index, (side, target_steps) in enumerate(plan):
        if index not in existing:
            session.add(Phase(league_id=league_id, index=index, side=side,
                              target_steps=target_steps))
    session.flush()
    return list_phases(session=session, league_id=league_id)


def list_phases(*, session: Session, league_id: int) -> list[Phase]:
    return list(session.scalars(select(Phase).where(Phase.league_id == league_id)
                                .order_by(Phase.index)))


def update_phase(*, session: Session, phase: Phase, status: str | None = None,
                 env_steps: int | None = None) -> Phase:
    """Move a phase along: running stamps `started_at`, completed stamps `finished_at`."""
    if env_steps is not None:
        phase.env_steps = env_steps
    if status is not None and status != phase.status:
        phase.status = status
        if status == "running" and phase.started_at is None:
            phase.started_at = utcnow()
        if status == "completed":
            phase.finished_at = utcnow()
    session.flush()
    return phase


# --- matches and the cross-play matrix -----------------------------------------------------


@dataclass(frozen=True)
class CellTotals:
    """Sum of every match played in one (defender, attacker) cell."""

    defender_id: int
    attacker_id: int
    matches: int
    episodes: int
    successes: int
    capture: int
    breach: int
    collision: int
    timeout: int
    passed: int

    @property
    def counts(self) -> OutcomeCounts:
        return OutcomeCounts(episodes=self.episodes,
                             **{column: getattr(self, column) for column in OUTCOME_COLUMNS})


def record_match(*, session: Session, defender_id: int, attacker_id: int, seed: int,
                 counts: OutcomeCounts) -> tuple[Match, bool]:
    """Store one round; returns (match, created). A round already stored is kept as it was."""
    match = Match(defender_id=defender_id, attacker_id=attacker_id, seed=seed,
                  episodes=counts.episodes, successes=counts.successes,
                  **{column: getattr(counts, column) for column in OUTCOME_COLUMNS})
    try:
        with session.begin_nested():
            session.add(match)
    except IntegrityError:
        existing = session.scalar(select(Match).where(
            Match.defender_id == defender_id, Match.attacker_id == attacker_id,
            Match.seed == seed))
        if existing is None:  # the violation was not the duplicate round
            raise
        return existing, False
    return match, True


def matrix_totals(*, session: Session, league_id: int) -> list[CellTotals]:
    """Totals of every cell with at least one match, in (defender, attacker) id order."""
    sums = [func.sum(getattr(Match, column)) for column in ("episodes", "successes",
                                                            *OUTCOME_COLUMNS)]
    query = (select(Match.defender_id, Match.attacker_id, func.count(Match.id), *sums)
             .join(PoolMember, PoolMember.id == Match.defender_id)
             .where(PoolMember.league_id == league_id)
             .group_by(Match.defender_id, Match.attacker_id)
             .order_by(Match.defender_id, Match.attacker_id))
    return [CellTotals(*(int(value) for value in row)) for row in session.execute(query)]


# --- ratings -----------------------------------------------------------------------------


def replace_ratings(*, session: Session, league_id: int, role: str,
                    ratings: Mapping[int, tuple[float, float]]) -> None:
    """Make `ratings` {member_id: (mu, sigma)} the role's whole leaderboard."""
    members = select(PoolMember.id).where(PoolMember.league_id == league_id)
    session.execute(delete(Rating).where(Rating.role == role, Rating.member_id.in_(members)))
    now = utcnow()
    session.add_all(Rating(member_id=member_id, role=role, mu=mu, sigma=sigma, updated_at=now)
                    for member_id, (mu, sigma) in ratings.items())
    session.flush()


def list_ratings(*, session: Session, league_id: int,
                 role: str | None = None) -> list[tuple[Rating, PoolMember]]:
    """Ratings with their members, best (highest mu - 3 sigma) first."""
    query = (select(Rating, PoolMember).join(PoolMember, PoolMember.id == Rating.member_id)
             .where(PoolMember.league_id == league_id)
             .order_by(Rating.role, (Rating.mu - 3 * Rating.sigma).desc()))
    if role is not None:
        query = query.where(Rating.role == role)
    return [(rating, member) for rating, member in session.execute(query)]


# --- ensembles ---------------------------------------------------------------------------


def create_ensemble(*, session: Session, league_id: int, name: str,
                    weights: Mapping[int, float]) -> Ensemble:
    ensemble = Ensemble(league_id=league_id, name=name, members=[
        EnsembleMember(member_id=member_id, weight=weight) for member_id, weight in weights.items()
    ])
    session.add(ensemble)
    session.flush()
    return ensemble


def get_ensemble(*, session: Session, league_id: int, name: str) -> Ensemble | None:
    return session.scalar(select(Ensemble).where(Ensemble.league_id == league_id,
                                                 Ensemble.name == name))


def list_ensembles(*, session: Session, league_id: int) -> list[Ensemble]:
    return list(session.scalars(select(Ensemble).where(Ensemble.league_id == league_id)
                                .order_by(Ensemble.name)))


# --- jobs --------------------------------------------------------------------------------


def create_job(*, session: Session, league_id: int, kind: str, params: dict, runner: str,
               message: str = "") -> Job:
    job = Job(id=uuid.uuid4().hex, league_id=league_id, kind=kind, params=params, runner=runner,
              message=message)
    session.add(job)
    session.flush()
    return job


def get_job(*, session: Session, job_id: str) -> Job | None:
    return session.get(Job, job_id)


def list_jobs(*, session: Session, league_id: int, statuses: Iterable[str] | None = None) -> list[Job]:
    query = select(Job).where(Job.league_id == league_id)
    if statuses is not None:
        query = query.where(Job.status.in_(list(statuses)))
    return list(session.scalars(query.order_by(Job.created_at.desc())))


def update_job(*, session: Session, job_id: str, only_if: Iterable[str], **values) -> bool:
    """Write `values` to the job if its status is one of `only_if`; True if it was.

    One conditional UPDATE, so a worker reporting progress, a reader marking its death and a
    cancel never overwrite each other's verdict. A status of running stamps `started_at`, a
    final one `finished_at`; text is cut to fit its column.
    """
    now = utcnow()
    values["updated_at"] = now
    if values.get("status") == "running":
        values["started_at"] = now
    if values.get("status") in FINAL:
        values["finished_at"] = now
    if "message" in values:
        values["message"] = values["message"][:1000]
    if "log_tail" in values:
        values["log_tail"] = values["log_tail"][-LOG_TAIL_CHARS:]  # a log's end is what counts
    if "progress" in values:
        values["progress"] = min(max(values["progress"], 0.0), 1.0)
    result = session.execute(update(Job).where(Job.id == job_id, Job.status.in_(list(only_if)))
                             .values(**values).execution_options(synchronize_session=False))
    return result.rowcount == 1
