"""Leagues: create, open and list them; their phase rows. An opened league's handle and its
database sessions are `handle`'s."""

from __future__ import annotations

import os
import re
import shutil
import threading
from dataclasses import dataclass
from pathlib import Path

import yaml
from sqlalchemy import make_url
from sqlalchemy.orm import Session, sessionmaker

from arboids.config_files import ConfigError, read_config_mapping
from arboids.training.config import check_fits_memory

from ..config import LEAGUE_FILE, NAME_PATTERN, LeagueConfig, check_database_url
from ..errors import Conflict, InvalidLeague, LeagueError, NotFound, Unavailable, describe
from ..lock import league_lock
from ..storage import open_database, repository
from ..storage.files import atomic_write_text
from ..storage.models import Phase
from .handle import SCRIPTED_MEMBERS, LeagueHandle, LeagueSessions, check_name, phase_row, readable

DATABASE_ENV = "ARBOIDS_DATABASE_URL"  # default database for new leagues (e.g. docker compose)

_open_databases: dict[str, sessionmaker[Session]] = {}
_opening: dict[str, threading.Lock] = {}  # one per URL: a slow database holds up only its own
_open_lock = threading.Lock()


def _sessions(name: str, url: str, *, create: bool) -> LeagueSessions:
    """League `name`'s sessions on the database at `url`: one engine (and one migration check)
    per database per process, which API threads share. Only a creation (`create`) may make a
    SQLite file: a read of a league whose file is gone is refused, never given a new, empty one."""
    with _open_lock:
        opening = _opening.setdefault(url, threading.Lock())
    with opening:
        if url not in _open_databases:
            parsed = make_url(url)
            if not create and parsed.get_backend_name() == "sqlite" and not Path(
                    parsed.database).is_file():
                raise Unavailable(f"league {name!r}: its database cannot be read (its SQLite "
                                  f"file does not exist)")
            # OSError too: SQLite's migration lock file may be refused beside the database.
            with readable(name, OSError):
                sessions = open_database(url)
            with _open_lock:
                _open_databases[url] = sessions
    return LeagueSessions(name, _open_databases[url])


def _close_database(url: str) -> None:
    with _open_lock:
        sessions = _open_databases.pop(url, None)
    if sessions is not None:
        sessions.kw["bind"].dispose()


def close_databases() -> None:
    """Dispose every engine this process opened (server shutdown, tests)."""
    with _open_lock:
        urls = list(_open_databases)
    for url in urls:
        _close_database(url)


# --- leagues -----------------------------------------------------------------------------


def create_league(config: LeagueConfig) -> LeagueHandle:
    """Create the league's directory, rows and config copy; reopen it if it already exists.

    The pool starts with the scripted members (Boids defender, APF attacker) and the path
    sources of `init`, checked and copied in as `<side>-init` (`warm_start`). Re-creating a
    league with a different config is refused, so a finished phase is never redone differently.
    All or nothing: the config copy is written last, and a creation that fails removes the
    directory it made (with the SQLite database in it), so no half-made league is ever listed.
    """
    if config.database_url is None and os.environ.get(DATABASE_ENV):
        try:
            url = check_database_url(os.environ[DATABASE_ENV])
        except ValueError as error:
            raise LeagueError(f"${DATABASE_ENV}: {error}") from None
        config = config.model_copy(update={"database_url": url})
    _existing_config(config)  # a changed config is refused at once, even while a job writes
    try:  # before anything is made: its learners would run out of memory much later
        for side in ("defender", "attacker"):
            check_fits_memory(config.training_for(side), config.env)
    except ValueError as error:
        raise LeagueError(str(error)) from None
    try:
        config.directory.mkdir(parents=True)
        made = True
    except FileExistsError:
        made = False
    with league_lock(config.directory):
        try:
            return _create_or_reopen(config)
        except BaseException:
            if made:
                _close_database(config.resolved_database_url)
                shutil.rmtree(config.directory, ignore_errors=True)
            raise


def _existing_config(config: LeagueConfig) -> LeagueConfig | None:
    """The stored config of the league `config` names (None if new); Conflict if it differs."""
    if not (config.directory / LEAGUE_FILE).is_file():
        return None
    existing = _read_config(config.root, config.name)
    if existing.config_hash() != config.config_hash():
        raise Conflict(f"league {config.name!r} already exists with another config; choose a "
                       f"new name or resume it")
    return existing


def _create_or_reopen(config: LeagueConfig) -> LeagueHandle:
    existing = _existing_config(config)
    named = config.sampling_for("defender")
    if existing is None and named.mode == "ensemble":
        raise LeagueError(f"sampling.mode=ensemble cannot start a league: its ensemble "
                          f"{named.ensemble!r} would mix members of a pool that does not exist "
                          f"yet; start with another mode (pfsp, uniform, latest or mixture)")
    warm_starts = {}
    # The sources are checked before any row is written. Checking one loads the training stack
    # (torch, RLlib: seconds, more on a busy host), which a league without sources, as every
    # league an API request starts, must not wait for.
    if existing is None and (config.init.defender or config.init.attacker):
        from ..warm_start import check_sources

        warm_starts = check_sources(config)
    config = existing or config
    sessions = _sessions(config.name, config.resolved_database_url, create=True)
    # A shared database may be written by another server creating the same league right now.
    with (repository.refuse_taken(f"league {config.name!r} was being created by another "
                                  f"writer of its database at the same time; try again"),
          sessions.begin() as session):
        league = repository.get_league(session=session, name=config.name)
        if league is None:
            league = repository.create_league(session=session, name=config.name,
                                              config_hash=config.config_hash())
        elif league.config_hash != config.config_hash():
            if existing is None or config.database_url is not None:
                raise Conflict(f"the database already holds a league {config.name!r} with "
                               f"another config")
            # The league's own league.yaml says the same, and its own SQLite file holds no
            # other league: the hash moved because a newer schema added a defaulted field.
            league.config_hash = config.config_hash()
        scripted = [(name, side, kind, {}) for name, side, kind in SCRIPTED_MEMBERS] + [
            (a.member_name, "attacker", a.kind, a.params) for a in config.zoo]
        for name, side, kind, params in scripted:
            if repository.get_member(session=session, league_id=league.id, name=name) is None:
                repository.add_member(session=session, league_id=league.id, name=name,
                                      side=side, kind=kind, params=params)
        repository.ensure_phases(session=session, league_id=league.id,
                                 plan=[(p.side, p.env_steps) for p in config.phases])
        league_id = league.id
    handle = LeagueHandle(config, sessions, league_id)
    if warm_starts:
        from ..warm_start import register_sources

        register_sources(handle, warm_starts)
    if existing is None:
        document = config.model_dump(mode="json", exclude={"root"}, exclude_none=True)
        atomic_write_text(config.directory / LEAGUE_FILE, yaml.safe_dump(document, sort_keys=False))
    return handle


def _read_config(root: Path, name: str) -> LeagueConfig:
    # Messages name the league, never the server's folders: they reach open GET responses.
    stored = Path(root) / check_name(name, "league name") / LEAGUE_FILE
    if not stored.is_file():
        raise NotFound(f"no league {name!r}")
    try:
        document = read_config_mapping(stored, "a league config", shown=f"its {LEAGUE_FILE}")
        # The directory's location is where it was found, not where it was first created.
        config = LeagueConfig.model_validate({**document, "root": str(root)})
    except ConfigError as error:  # unreadable, not YAML, or not a plain mapping
        raise InvalidLeague(f"league {name!r}: {describe(error)}") from None
    except ValueError as error:  # a ValidationError
        raise InvalidLeague(f"league {name!r}: its {LEAGUE_FILE} is not a valid league config "
                            f"({describe(error)})") from None
    if config.name != name:  # its directory, files and lock would be another league's
        raise InvalidLeague(f"league {name!r}: its {LEAGUE_FILE} names another league "
                            f"({config.name!r}); a league's name is its directory's")
    return config


def list_leagues(root: Path) -> list[str]:
    """Names of the leagues under `root`, sorted."""
    root = Path(root)
    if not root.is_dir():
        return []
    return sorted(entry.name for entry in root.iterdir()
                  if re.fullmatch(NAME_PATTERN, entry.name) and (entry / LEAGUE_FILE).is_file())


def open_league(root: Path, name: str | None = None) -> LeagueHandle:
    """Open an existing league; `name` may be left out when `root` holds exactly one."""
    if name is None:
        names = list_leagues(root)
        if len(names) != 1:
            found = ", ".join(names) if names else "none"
            raise LeagueError(f"name the league: there are {len(names)} leagues ({found})")
        name = names[0]
    config = _read_config(root, name)
    sessions = _sessions(config.name, config.resolved_database_url, create=False)
    with sessions() as session:
        league = repository.get_league(session=session, name=config.name)
        if league is None:
            raise NotFound(f"league {name!r} has a directory but no rows in its database")
        return LeagueHandle(config, sessions, league.id)


@dataclass(frozen=True)
class LeagueStatus:
    name: str
    directory: Path
    config_hash: str
    phases: list[Phase]
    members: dict[str, int]  # per side
    cells_played: int
    cells_total: int


def status(league: LeagueHandle) -> LeagueStatus:
    with league.sessions() as session:
        phases = repository.list_phases(session=session, league_id=league.league_id)
        members = repository.list_members(session=session, league_id=league.league_id)
        played = repository.matrix_totals(session=session, league_id=league.league_id)
    per_side = {side: sum(m.side == side for m in members) for side in ("defender", "attacker")}
    return LeagueStatus(league.name, league.directory, league.config.config_hash(), phases,
                        per_side, len(played), per_side["defender"] * per_side["attacker"])


# --- phase rows (driven by the phase runner) -------------------------------------------------


def next_phase(league: LeagueHandle) -> Phase | None:
    """The first phase not completed yet (None when the league is done)."""
    with league.sessions() as session:
        phases = repository.list_phases(session=session, league_id=league.league_id)
    return next((p for p in phases if p.status != "completed"), None)


def record_phase_progress(league: LeagueHandle, index: int, env_steps: int) -> Phase:
    """Mark phase `index` running with `env_steps` done so far."""
    with league.sessions.begin() as session:
        return repository.update_phase(session=session, phase=phase_row(session, league, index),
                                       status="running", env_steps=env_steps)
