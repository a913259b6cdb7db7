"""An opened league: its handle and database sessions, and the lookups every service makes on
its names and phase rows. Below `leagues`, which creates and opens leagues, so that the services
a creation calls (the pool, for a warm start) never import the module that calls them."""

from __future__ import annotations

import re
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from alembic.util.exc import CommandError
from sqlalchemy.exc import DBAPIError, IntegrityError
from sqlalchemy.orm import Session, sessionmaker

from ..config import NAME_PATTERN, LeagueConfig
from ..errors import LeagueError, NotFound, Unavailable, describe
from ..storage import repository
from ..storage.models import Phase, PoolMember

SCRIPTED_MEMBERS = (("boids", "defender", "boids"), ("apf", "attacker", "apf"))


@contextmanager
def readable(name: str, *also: type[Exception]) -> Iterator[None]:
    """A database that is down, is not a league's, or lost its tables, as `Unavailable` naming
    league `name`: one unreadable league is refused on its own and never fails the others."""
    try:
        yield
    except IntegrityError:
        raise  # a rule the rows enforce: the code that writes them handles it
    except (DBAPIError, CommandError, *also) as error:
        cause = error.orig if isinstance(error, DBAPIError) else error
        # The driver's own words, never SQLAlchemy's, which quote the statement.
        reason = cause.strerror if isinstance(cause, OSError) else describe(cause)
        raise Unavailable(f"league {name!r}: its database cannot be read ({reason})") from error


class LeagueSessions:
    """A league's database sessions, used as a `sessionmaker` is (`sessions()`,
    `sessions.begin()`), whose database failures are `Unavailable`."""

    def __init__(self, name: str, factory: sessionmaker[Session]):
        self._name = name
        self._factory = factory

    @contextmanager
    def __call__(self) -> Iterator[Session]:
        with readable(self._name), self._factory() as session:
            yield session

    @contextmanager
    def begin(self) -> Iterator[Session]:
        with readable(self._name), self._factory.begin() as session:
            yield session


@dataclass(frozen=True)
class LeagueHandle:
    """An opened league: its config, its database sessions and its row id."""

    config: LeagueConfig
    sessions: LeagueSessions
    league_id: int

    @property
    def name(self) -> str:
        return self.config.name

    @property
    def directory(self) -> Path:
        return self.config.directory

    def path_of(self, member: PoolMember) -> Path | None:
        return None if member.path is None else self.directory / member.path


def check_name(name: str, what: str = "name") -> str:
    """Names become directory names: refuse anything that could leave the league directory."""
    if not isinstance(name, str) or not re.fullmatch(NAME_PATTERN, name):
        raise LeagueError(f"invalid {what} {name!r}: use lower-case letters, digits, '_' and '-', "
                          f"starting with a letter or digit, at most 64 characters")
    return name


def phase_row(session: Session, league: LeagueHandle, index: int) -> Phase:
    for row in repository.list_phases(session=session, league_id=league.league_id):
        if row.index == index:
            return row
    raise NotFound(f"league {league.name!r} has no phase {index}")
