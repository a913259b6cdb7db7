"""Tables of the league database (SQLAlchemy 2.0 typed declarative models).

One database may hold several leagues (a shared PostgreSQL server), so every pool member,
phase, ensemble and job belongs to a `League` row. Matches are immutable records of one
evaluation round of one (defender, attacker) cell; a matrix cell is their sum.
"""

from __future__ import annotations

from datetime import UTC, datetime

from sqlalchemy import (
    JSON,
    CheckConstraint,
    DateTime,
    Float,
    ForeignKey,
    Integer,
    MetaData,
    String,
    TypeDecorator,
    UniqueConstraint,
)
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column, relationship

from ..domain.jobs import RUNNERS
from ..domain.jobs import STATUSES as JOB_STATUSES

SIDES = ("defender", "attacker")
PHASE_STATUSES = ("pending", "running", "completed")
LOG_TAIL_CHARS = 4000
OUTCOME_COLUMNS = ("capture", "breach", "collision", "timeout", "passed")


def utcnow() -> datetime:
    return datetime.now(UTC)


def _one_of(column: str, values: tuple[str, ...]) -> CheckConstraint:
    allowed = ", ".join(f"'{v}'" for v in values)
    return CheckConstraint(f"{column} IN ({allowed})", name=f"{column}_valid")


class Base(DeclarativeBase):
    # Deterministic constraint names keep migrations identical on SQLite and PostgreSQL.
    metadata = MetaData(naming_convention={
        "ix": "ix_%(column_0_label)s",
        "uq": "uq_%(table_name)s_%(column_0_N_name)s",
        "ck": "ck_%(table_name)s_%(constraint_name)s",
        "fk": "fk_%(table_name)s_%(column_0_name)s_%(referred_table_name)s",
        "pk": "pk_%(table_name)s",
    })


class Timestamp(TypeDecorator):
    """A UTC timestamp that reads back timezone-aware on every backend (SQLite drops the zone)."""

    impl = DateTime(timezone=True)
    cache_ok = True

    def process_bind_param(self, value: datetime | None, dialect) -> datetime | None:
        return None if value is None else value.astimezone(UTC)

    def process_result_value(self, value: datetime | None, dialect) -> datetime | None:
        if value is None:
            return None
        return value.replace(tzinfo=UTC) if value.tzinfo is None else value.astimezone(UTC)


class League(Base):
    __tablename__ = "leagues"

    id: Mapped[int] = mapped_column(primary_key=True)
    name: Mapped[str] = mapped_column(String(64), unique=True)
    config_hash: Mapped[str] = mapped_column(String(64))
    created_at: Mapped[datetime] = mapped_column(Timestamp(), default=utcnow)


class PoolMember(Base):
    """A frozen policy in the pool: scripted, a training snapshot, or imported."""

    __tablename__ = "pool_members"
    __table_args__ = (UniqueConstraint("league_id", "name"), _one_of("side", SIDES))

    id: Mapped[int] = mapped_column(primary_key=True)
    league_id: Mapped[int] = mapped_column(ForeignKey("leagues.id", ondelete="CASCADE"), index=True)
    name: Mapped[str] = mapped_column(String(64))
    side: Mapped[str] = mapped_column(String(16))
    kind: Mapped[str] = mapped_column(String(32))
    phase: Mapped[int | None] = mapped_column(Integer)  # None: scripted or imported
    env_steps: Mapped[int] = mapped_column(Integer, default=0)
    parent_id: Mapped[int | None] = mapped_column(ForeignKey("pool_members.id"))
    config_hash: Mapped[str | None] = mapped_column(String(64))
    path: Mapped[str | None] = mapped_column(String(255))  # relative to the league directory
    # A scripted member's parameters: {name: value or [low, high]} (`arboids.envs.scripted`).
    params: Mapped[dict] = mapped_column(JSON, default=dict)
    created_at: Mapped[datetime] = mapped_column(Timestamp(), default=utcnow)


class Phase(Base):
    __tablename__ = "phases"
    __table_args__ = (UniqueConstraint("league_id", "index"), _one_of("side", SIDES),
                      _one_of("status", PHASE_STATUSES))

    id: Mapped[int] = mapped_column(primary_key=True)
    league_id: Mapped[int] = mapped_column(ForeignKey("leagues.id", ondelete="CASCADE"), index=True)
    index: Mapped[int] = mapped_column(Integer)
    side: Mapped[str] = mapped_column(String(16))
    status: Mapped[str] = mapped_column(String(16), default="pending")
    env_steps: Mapped[int] = mapped_column(Integer, default=0)  # done so far
    target_steps: Mapped[int] = mapped_column(Integer)
    started_at: Mapped[datetime | None] = mapped_column(Timestamp())
    finished_at: Mapped[datetime | None] = mapped_column(Timestamp())


class Match(Base):
    """One evaluation round of a cell: `episodes` episodes played from `seed`."""

    __tablename__ = "matches"
    # A round is identified by its seed, so replaying it after a crash cannot double-count.
    __table_args__ = (UniqueConstraint("defender_id", "attacker_id", "seed"),
                      CheckConstraint("successes <= episodes", name="successes_bounded"))

    id: Mapped[int] = mapped_column(primary_key=True)
    defender_id: Mapped[int] = mapped_column(
        ForeignKey("pool_members.id", ondelete="CASCADE"), index=True)
    attacker_id: Mapped[int] = mapped_column(
        ForeignKey("pool_members.id", ondelete="CASCADE"), index=True)
    seed: Mapped[int] = mapped_column(Integer)
    episodes: Mapped[int] = mapped_column(Integer)
    successes: Mapped[int] = mapped_column(Integer)
    capture: Mapped[int] = mapped_column(Integer)
    breach: Mapped[int] = mapped_column(Integer)
    collision: Mapped[int] = mapped_column(Integer)
    timeout: Mapped[int] = mapped_column(Integer)
    passed: Mapped[int] = mapped_column(Integer)
    created_at: Mapped[datetime] = mapped_column(Timestamp(), default=utcnow)


class Rating(Base):
    """A member's rating in one role (defenders and attackers are rated apart)."""

    __tablename__ = "ratings"
    __table_args__ = (_one_of("role", SIDES),)

    member_id: Mapped[int] = mapped_column(
        ForeignKey("pool_members.id", ondelete="CASCADE"), primary_key=True)
    role: Mapped[str] = mapped_column(String(16), primary_key=True)
    mu: Mapped[float] = mapped_column(Float)
    sigma: Mapped[float] = mapped_column(Float)
    updated_at: Mapped[datetime] = mapped_column(Timestamp(), default=utcnow)


class Ensemble(Base):
    """A named mixture of attacker pool members."""

    __tablename__ = "ensembles"
    __table_args__ = (UniqueConstraint("league_id", "name"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    league_id: Mapped[int] = mapped_column(ForeignKey("leagues.id", ondelete="CASCADE"), index=True)
    name: Mapped[str] = mapped_column(String(64))
    created_at: Mapped[datetime] = mapped_column(Timestamp(), default=utcnow)
    members: Mapped[list[EnsembleMember]] = relationship(
        cascade="all, delete-orphan", order_by="EnsembleMember.member_id", lazy="selectin")


class EnsembleMember(Base):
    __tablename__ = "ensemble_members"
    __table_args__ = (CheckConstraint("weight > 0", name="weight_positive"),)

    ensemble_id: Mapped[int] = mapped_column(
        ForeignKey("ensembles.id", ondelete="CASCADE"), primary_key=True)
    member_id: Mapped[int] = mapped_column(
        ForeignKey("pool_members.id", ondelete="CASCADE"), primary_key=True)
    weight: Mapped[float] = mapped_column(Float)


class Job(Base):
    """A long-running operation on a league (`domain.jobs`): what it does, where its worker runs,
    how far it got."""

    __tablename__ = "jobs"
    __table_args__ = (_one_of("status", JOB_STATUSES), _one_of("runner", RUNNERS))

    id: Mapped[str] = mapped_column(String(32), primary_key=True)
    league_id: Mapped[int] = mapped_column(ForeignKey("leagues.id", ondelete="CASCADE"), index=True)
    kind: Mapped[str] = mapped_column(String(16))
    params: Mapped[dict] = mapped_column(JSON, default=dict)  # `domain.jobs.stored_params`
    runner: Mapped[str] = mapped_column(String(8), default="local")
    status: Mapped[str] = mapped_column(String(16), default="queued")
    progress: Mapped[float] = mapped_column(Float, default=0.0)  # 0..1
    message: Mapped[str] = mapped_column(String(1000), default="")
    log_tail: Mapped[str] = mapped_column(String(LOG_TAIL_CHARS), default="")
    # The worker's process (local runner: judged alive from `host`; ray runner: informative).
    pid: Mapped[int | None] = mapped_column(Integer)
    host: Mapped[str | None] = mapped_column(String(255))
    created_at: Mapped[datetime] = mapped_column(Timestamp(), default=utcnow)
    started_at: Mapped[datetime | None] = mapped_column(Timestamp())
    finished_at: Mapped[datetime | None] = mapped_column(Timestamp())
    updated_at: Mapped[datetime] = mapped_column(Timestamp(), default=utcnow, onupdate=utcnow)
