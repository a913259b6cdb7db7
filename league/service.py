"""League operations shared by the CLI and the HTTP API.

Every function here owns its transactions: a command or a route calls one function and never
commits itself. A league is a directory `<root>/<name>/` holding `league.yaml` (its validated
config), `snapshots/<member>/` (frozen policies) and `jobs/<id>.log`, plus a database (the
SQLite file `league.db` there unless the config names another URL).

Crash safety: a league's rows are committed before its league.yaml is written (a league is
listed only once complete), snapshot files are complete before their row is committed (a
directory is staged under a hidden name and moved into place), matches are committed one per
cell as results arrive, and `sweep_orphans` removes what an interrupted writer left behind.
One process writes a league at a time (`writing`, `lock.league_lock`).
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import yaml
from sqlalchemy.orm import Session, sessionmaker

from .config import LEAGUE_FILE, NAME_PATTERN, LeagueConfig
from .domain.ensembles import Ensemble as EnsembleMix
from .domain.ensembles import EnsembleReport, OverfittingReport, ensemble_report, overfitting_report
from .domain.ratings import NashResult, leaderboards, nash_averaging
from .errors import Conflict, InvalidLeague, LeagueError, NotFound, describe
from .lock import HANDOVER_ENV, hand_over, league_lock
from .storage import open_database, repository
from .storage.files import atomic_directory, atomic_write_text, copy_regular_file, is_staging
from .storage.models import Job, Phase, PoolMember, Rating
from .storage.repository import CellTotals

DATABASE_ENV = "ARBOIDS_DATABASE_URL"  # default database for new leagues (e.g. docker compose)
SNAPSHOTS_DIR = "snapshots"
JOBS_DIR = "jobs"
SNAPSHOT_FILES = ("module.pt", "meta.json")  # what an imported snapshot may bring along
SCRIPTED_MEMBERS = (("boids", "defender", "boids"), ("apf", "attacker", "apf"))
JOB_ID_PATTERN = r"^[0-9a-f]{32}$"

Progress = Callable[[float, str], None]  # (fraction done in [0, 1], what is happening)


@dataclass(frozen=True)
class LeagueHandle:
    """An opened league: its config, its database sessions and its row id."""

    config: LeagueConfig
    sessions: sessionmaker[Session]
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


_open_databases: dict[str, sessionmaker[Session]] = {}
_open_lock = threading.Lock()


def _sessions(url: str) -> sessionmaker[Session]:
    # One engine (and one migration check) per database per process; API threads share it.
    with _open_lock:
        if url not in _open_databases:
            _open_databases[url] = open_database(url)
        return _open_databases[url]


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
        config = config.model_copy(update={"database_url": os.environ[DATABASE_ENV]})
    _existing_config(config)  # a changed config is refused at once, even while a job writes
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
    if existing is None and config.sampling.mode == "ensemble":
        raise LeagueError(f"sampling.mode=ensemble cannot start a league: its ensemble "
                          f"{config.sampling.ensemble!r} would mix members of a pool that does "
                          f"not exist yet; start with another mode (pfsp, uniform or latest)")
    warm_starts = {}
    if existing is None:  # the sources are checked before any row is written
        from .warm_start import check_sources

        warm_starts = check_sources(config)
    config = existing or config
    sessions = _sessions(config.resolved_database_url)
    with sessions.begin() as session:
        league = repository.get_league(session=session, name=config.name)
        if league is None:
            league = repository.create_league(session=session, name=config.name,
                                              config_hash=config.config_hash())
        elif league.config_hash != config.config_hash():
            raise Conflict(f"the database already holds a league {config.name!r} with another "
                           f"config")
        for name, side, kind in SCRIPTED_MEMBERS:
            if repository.get_member(session=session, league_id=league.id, name=name) is None:
                repository.add_member(session=session, league_id=league.id, name=name,
                                      side=side, kind=kind)
        repository.ensure_phases(session=session, league_id=league.id,
                                 plan=[(p.side, p.env_steps) for p in config.phases])
        league_id = league.id
    handle = LeagueHandle(config, sessions, league_id)
    if warm_starts:
        from .warm_start import register_sources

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
        document = yaml.safe_load(stored.read_text(encoding="utf-8"))
        if not isinstance(document, dict):
            raise ValueError(f"a mapping is needed, not {type(document).__name__}")
        # The directory's location is where it was found, not where it was first created.
        return LeagueConfig.model_validate({**document, "root": str(root)})
    except OSError as error:
        raise InvalidLeague(f"league {name!r}: cannot read its {LEAGUE_FILE} "
                            f"({error.strerror})") from None
    except (yaml.YAMLError, ValueError) as error:  # a ValidationError is a ValueError
        raise InvalidLeague(f"league {name!r}: its {LEAGUE_FILE} is not a valid league config "
                            f"({describe(error)})") from None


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
    sessions = _sessions(config.resolved_database_url)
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
    jobs: list[Job]


def status(league: LeagueHandle) -> LeagueStatus:
    with league.sessions() as session:
        phases = repository.list_phases(session=session, league_id=league.league_id)
        members = repository.list_members(session=session, league_id=league.league_id)
        played = repository.matrix_totals(session=session, league_id=league.league_id)
        jobs = repository.list_jobs(session=session, league_id=league.league_id)
    per_side = {side: sum(m.side == side for m in members) for side in ("defender", "attacker")}
    return LeagueStatus(league.name, league.directory, league.config.config_hash(), phases,
                        per_side, len(played), per_side["defender"] * per_side["attacker"], jobs)


# --- pool and snapshots ------------------------------------------------------------------


def pool(league: LeagueHandle, side: str | None = None) -> list[PoolMember]:
    with league.sessions() as session:
        return repository.list_members(session=session, league_id=league.league_id, side=side)


def get_member(league: LeagueHandle, name: str) -> PoolMember:
    with league.sessions() as session:
        member = repository.get_member(session=session, league_id=league.league_id, name=name)
    if member is None:
        raise NotFound(f"league {league.name!r} has no member {name!r}")
    return member


def register_snapshot(league: LeagueHandle, *, name: str, side: str, kind: str,
                      write: Callable[[Path], object], phase: int | None = None,
                      env_steps: int = 0, parent_id: int | None = None,
                      completes_phase: bool = False) -> PoolMember:
    """Add a frozen policy to the pool: `write(directory)` writes its files, then its row.

    The files go to a staging directory that is moved into `snapshots/<name>` only when
    `write` returns; the row (and, with `completes_phase`, the phase's completion) is committed
    after that, in one transaction. A crash at any point leaves no row without its files.
    """
    check_name(name, "member name")
    if side not in ("defender", "attacker"):
        raise LeagueError(f"side must be 'defender' or 'attacker', got {side!r}")
    with league.sessions() as session:
        if repository.get_member(session=session, league_id=league.league_id, name=name):
            raise Conflict(f"league {league.name!r} already has a member {name!r}")
    relative = f"{SNAPSHOTS_DIR}/{name}"
    with atomic_directory(league.directory / relative) as staging:
        write(staging)
    try:
        with league.sessions.begin() as session:
            member = repository.add_member(
                session=session, league_id=league.league_id, name=name, side=side, kind=kind,
                phase=phase, env_steps=env_steps, parent_id=parent_id, path=relative,
                config_hash=league.config.config_hash() if phase is not None else None)
            if completes_phase:
                if phase is None:
                    raise LeagueError("only a training snapshot (with a phase) completes a phase")
                row = _phase(session, league, phase)
                repository.update_phase(session=session, phase=row, status="completed",
                                        env_steps=env_steps)
    except BaseException:
        shutil.rmtree(league.directory / relative, ignore_errors=True)
        raise
    return member


def import_snapshot(league: LeagueHandle, source: Path, *, name: str,
                    kind: str | None = None) -> PoolMember:
    """Copy a user's snapshot directory into the pool, then check that the copy loads.

    Only the snapshot's own files are copied, as regular files: a link is refused, never
    followed or kept, and nothing else from `source` comes along. The copy is what is checked
    (weights loaded with `weights_only=True`), so a broken or foreign file is refused, as is
    one of another policy kind than `kind` when it is given.
    """
    from arboids.policies.kinds import SIDES
    from arboids.policies.snapshot import controller_for, read_meta

    source = Path(source).resolve()
    if not source.is_dir():
        raise LeagueError(f"{source} is not a snapshot directory")
    try:
        found = read_meta(source)["kind"]
    except Exception as error:  # a foreign file can fail in any way json allows
        raise LeagueError(f"{source} is not a loadable snapshot: {error}") from error
    if kind is not None and found != kind:
        raise LeagueError(f"{source} holds a {found!r} policy, not {kind!r}")

    def copy_and_check(directory: Path) -> None:
        try:
            for file_name in SNAPSHOT_FILES:
                if os.path.lexists(source / file_name):
                    copy_regular_file(source / file_name, directory / file_name)
            controller_for(found, directory)
        except Exception as error:  # a foreign file can fail in any way torch or json allow
            raise LeagueError(f"{source} is not a loadable snapshot: {error}") from error

    return register_snapshot(league, name=name, side=SIDES[found], kind=found,
                             write=copy_and_check)


def sweep_orphans(league: LeagueHandle) -> list[Path]:
    """Remove snapshot directories without a row and staging leftovers; returns what went.

    Call it only while no other process writes snapshots to this league (at resume).
    """
    snapshots = league.directory / SNAPSHOTS_DIR
    if not snapshots.is_dir():
        return []
    with league.sessions() as session:
        known = {m.path for m in repository.list_members(session=session,
                                                         league_id=league.league_id)}
    removed = []
    for entry in sorted(snapshots.iterdir()):
        if is_staging(entry) or f"{SNAPSHOTS_DIR}/{entry.name}" not in known:
            shutil.rmtree(entry) if entry.is_dir() else entry.unlink()
            removed.append(entry)
    return removed


# --- phases (driven by the phase runner) ---------------------------------------------------


def _phase(session: Session, league: LeagueHandle, index: int) -> Phase:
    for row in repository.list_phases(session=session, league_id=league.league_id):
        if row.index == index:
            return row
    raise NotFound(f"league {league.name!r} has no phase {index}")


def next_phase(league: LeagueHandle) -> Phase | None:
    """The first phase not completed yet (None when the league is done)."""
    with league.sessions() as session:
        phases = repository.list_phases(session=session, league_id=league.league_id)
    return next((p for p in phases if p.status != "completed"), None)


def record_phase_progress(league: LeagueHandle, index: int, env_steps: int) -> Phase:
    """Mark phase `index` running with `env_steps` done so far."""
    with league.sessions.begin() as session:
        return repository.update_phase(session=session, phase=_phase(session, league, index),
                                       status="running", env_steps=env_steps)


def latest_snapshot(league: LeagueHandle, side: str) -> PoolMember | None:
    """Where a side's learner resumes from: its newest training snapshot."""
    with league.sessions() as session:
        return repository.latest_snapshot(session=session, league_id=league.league_id, side=side)


# --- cross-play matrix and ratings ----------------------------------------------------------


@dataclass(frozen=True)
class Matrix:
    defenders: list[PoolMember]
    attackers: list[PoolMember]
    cells: dict[tuple[int, int], CellTotals]  # (defender id, attacker id) -> totals

    def cell(self, defender: PoolMember, attacker: PoolMember) -> CellTotals | None:
        return self.cells.get((defender.id, attacker.id))


def matrix(league: LeagueHandle) -> Matrix:
    with league.sessions() as session:
        members = repository.list_members(session=session, league_id=league.league_id)
        totals = repository.matrix_totals(session=session, league_id=league.league_id)
    return Matrix([m for m in members if m.side == "defender"],
                  [m for m in members if m.side == "attacker"],
                  {(c.defender_id, c.attacker_id): c for c in totals})


def _named_cells(current: Matrix) -> list[dict]:
    # The domain and the evaluation seeds key members by name, stable across databases.
    names = {m.id: m.name for m in current.defenders + current.attackers}
    return [{"defender_id": names[c.defender_id], "attacker_id": names[c.attacker_id],
             "episodes": c.episodes, "successes": c.successes} for c in current.cells.values()]


def play_matrix(league: LeagueHandle, *, defenders: list[str] | None = None,
                attackers: list[str] | None = None, episodes: int | None = None,
                progress: Progress | None = None) -> int:
    """Fill the cross-play matrix until each cell has `episodes` (default: episodes_per_cell).

    Rounds of `evaluation.episodes_per_cell` episodes go to the least-played cells first, as Ray
    tasks; round r of a cell plays from seed `evaluation.seed + r` and is committed as soon as
    its result arrives, so an interrupted run keeps every finished round. `defenders` /
    `attackers` (names) restrict the cells; returns the number of rounds played.
    """
    target = episodes if episodes is not None else league.config.evaluation.episodes_per_cell
    if target < 1:
        raise LeagueError(f"episodes must be >= 1, got {target}")
    played = 0
    while (count := _play_round(league, defenders, attackers, target, progress, played)):
        played += count
    return played


def _play_round(league: LeagueHandle, defenders: list[str] | None, attackers: list[str] | None,
                target: int, progress: Progress | None, played: int) -> int:
    """Play the least-played round of the cells below `target`; returns how many cells."""
    from .evaluation import Member, cross_play_cells, evaluate_cells

    settings = league.config.evaluation
    current = matrix(league)
    rows = _select(current.defenders, defenders, "defender")
    columns = _select(current.attackers, attackers, "attacker")
    ids = {m.name: m.id for m in rows + columns}
    names = {m.id: m.name for m in current.defenders + current.attackers}
    done = {(names[d], names[a]): (cell.episodes, cell.matches)
            for (d, a), cell in current.cells.items()}
    zero = (0, 0)  # (episodes, rounds) of a cell never played
    specs = [spec for spec in cross_play_cells(
                 [Member(m.name, m.kind, _path_text(league, m)) for m in rows],
                 [Member(m.name, m.kind, _path_text(league, m)) for m in columns],
                 _named_cells(current))
             if done.get((spec.defender_id, spec.attacker_id), zero)[0] < target]
    if not specs:
        return 0
    progress_of = [done.get((s.defender_id, s.attacker_id), zero) for s in specs]
    goal = played + sum(-(-(target - episodes) // settings.episodes_per_cell)
                        for episodes, _ in progress_of)
    # Cells at the same round share a seed; the least-played round goes first.
    round_index = min(rounds for _, rounds in progress_of)
    batch = [s for s, (_, rounds) in zip(specs, progress_of) if rounds == round_index]
    seed = settings.seed + round_index
    stored = 0

    def store(result) -> None:
        nonlocal stored
        with league.sessions.begin() as session:
            repository.record_match(
                session=session, defender_id=ids[result.defender_id],
                attacker_id=ids[result.attacker_id], seed=seed, counts=result.counts)
        stored += 1
        if progress is not None:
            progress((played + stored) / goal, f"{result.defender_id} vs {result.attacker_id}: "
                     f"{result.counts.success_rate:.0%} of {result.counts.episodes}")

    evaluate_cells(batch, settings.episodes_per_cell, seed, league.config.env, store,
                   batch=settings.batch)
    return stored


def _select(members: list[PoolMember], names: list[str] | None, side: str) -> list[PoolMember]:
    if names is None:
        return members
    known = {m.name: m for m in members}
    unknown = [n for n in names if n not in known]
    if unknown:
        raise NotFound(f"no {side} members {unknown}")
    return [known[n] for n in names]


def _path_text(league: LeagueHandle, member: PoolMember) -> str | None:
    # Absolute: a Ray task may run in another working directory (or on another node).
    path = league.path_of(member)
    return None if path is None else str(path.resolve())


def update_ratings(league: LeagueHandle) -> dict[str, list[tuple[Rating, PoolMember]]]:
    """Re-rate every member from the stored evaluation matches (never training episodes)."""
    current = matrix(league)
    boards = leaderboards(_named_cells(current))
    by_name = {m.name: m for m in current.defenders + current.attackers}
    with league.sessions.begin() as session:
        for role, rows in boards.items():
            repository.replace_ratings(
                session=session, league_id=league.league_id, role=role,
                ratings={by_name[row.member_id].id: (row.mu, row.sigma) for row in rows})
    return ratings(league)


def ratings(league: LeagueHandle) -> dict[str, list[tuple[Rating, PoolMember]]]:
    """Stored leaderboards per role, best (highest mu - 3 sigma) first."""
    with league.sessions() as session:
        rows = repository.list_ratings(session=session, league_id=league.league_id)
    return {role: [(r, m) for r, m in rows if r.role == role] for role in ("defender", "attacker")}


@dataclass(frozen=True)
class NashView:
    result: NashResult | None
    left_out: list[str]  # members whose cells are not all played yet


def nash(league: LeagueHandle) -> NashView:
    """Nash averaging over the members whose cells are all played (the others are listed)."""
    current = matrix(league)
    defenders, attackers = list(current.defenders), list(current.attackers)
    left_out: list[str] = []
    # Drop the member with the most unplayed cells until the rest of the matrix is complete.
    while defenders and attackers:
        gaps = {("d", d.name): sum(current.cell(d, a) is None for a in attackers)
                for d in defenders}
        gaps |= {("a", a.name): sum(current.cell(d, a) is None for d in defenders)
                 for a in attackers}
        (role, worst), missing = max(gaps.items(), key=lambda item: item[1])
        if missing == 0:
            break
        group = defenders if role == "d" else attackers
        group[:] = [m for m in group if m.name != worst]
        left_out.append(worst)
    if not defenders or not attackers:
        return NashView(None, left_out + [m.name for m in defenders + attackers])
    success = [[current.cell(d, a).counts.success_rate for a in attackers] for d in defenders]
    return NashView(nash_averaging(success, [d.name for d in defenders],
                                   [a.name for a in attackers]), left_out)


# --- ensembles and evaluation reports ------------------------------------------------------


def create_ensemble(league: LeagueHandle, name: str, weights: Mapping[str, float]) -> EnsembleMix:
    """Store a named mixture of attacker members (weights > 0, normalised to sum to 1)."""
    check_name(name, "ensemble name")
    if any(not weight > 0 for weight in weights.values()):
        raise LeagueError(f"ensemble weights must be > 0, got {dict(weights)}")
    try:
        mix = EnsembleMix.from_weights(name, weights)
    except ValueError as error:
        raise LeagueError(str(error)) from error
    with league.sessions.begin() as session:
        if repository.get_ensemble(session=session, league_id=league.league_id, name=name):
            raise Conflict(f"league {league.name!r} already has an ensemble {name!r}")
        ids = {}
        for member_name in mix.members:
            member = repository.get_member(session=session, league_id=league.league_id,
                                           name=member_name)
            if member is None or member.side != "attacker":
                raise LeagueError(f"ensemble members must be attackers of the pool; "
                                  f"{member_name!r} is not")
            ids[member.id] = mix.mixture()[member_name]
        repository.create_ensemble(session=session, league_id=league.league_id, name=name,
                                   weights=ids)
    return mix


def get_ensemble(league: LeagueHandle, name: str) -> EnsembleMix:
    with league.sessions() as session:
        row = repository.get_ensemble(session=session, league_id=league.league_id, name=name)
        if row is None:
            raise NotFound(f"league {league.name!r} has no ensemble {name!r}")
        names = {m.id: m.name for m in repository.list_members(session=session,
                                                               league_id=league.league_id)}
        return EnsembleMix.from_weights(name, {names[e.member_id]: e.weight for e in row.members})


def list_ensembles(league: LeagueHandle) -> list[str]:
    with league.sessions() as session:
        return [e.name for e in repository.list_ensembles(session=session,
                                                          league_id=league.league_id)]


@dataclass(frozen=True)
class Evaluation:
    """A member's results against a set of opponents, from stored evaluation matches."""

    member: str
    side: str
    against: str  # "pool" or an ensemble name
    opponents: dict[str, CellTotals]  # opponent name -> totals (the member's view is counts)
    ensemble: EnsembleReport | None
    overfitting: OverfittingReport | None


def evaluate(league: LeagueHandle, member_name: str, against: str = "pool",
             progress: Progress | None = None) -> Evaluation:
    """Play what is missing of `member` vs the pool (or an ensemble), then report
    (`evaluation_report`)."""
    member, mix, opponents = _evaluation_opponents(league, member_name, against)
    if member.side == "defender":
        play_matrix(league, defenders=[member.name], attackers=opponents, progress=progress)
    else:
        play_matrix(league, defenders=opponents, attackers=[member.name], progress=progress)
    return evaluation_report(league, member_name, against)


def evaluation_report(league: LeagueHandle, member_name: str,
                      against: str = "pool") -> Evaluation:
    """`member` vs the pool (or an ensemble) from the stored matches alone; refused while
    a cell is missing.

    Against an ensemble (defenders only): success vs each member, the mixture and the worst
    member. A trained defender against the pool also gets the overfitting report: attackers
    that were in the pool before it (trained against), APF, and those added after (held out).
    """
    member, mix, opponents = _evaluation_opponents(league, member_name, against)
    current = matrix(league)
    by_name = {m.name: m for m in current.defenders + current.attackers}
    results = {name: (current.cell(member, by_name[name]) if member.side == "defender"
                      else current.cell(by_name[name], member)) for name in opponents}
    missing = [name for name, cell in results.items() if cell is None]
    if missing:
        raise LeagueError(f"{member.name} has not played {', '.join(missing)} yet: evaluate it "
                        f"against {against}")
    report = ensemble_report({n: c.counts for n, c in results.items()}, mix) if mix else None
    overfit = None
    if mix is None and member.side == "defender" and member.phase is not None:
        trained = [n for n in opponents if by_name[n].id < member.id]
        held_out = [n for n in opponents if by_name[n].id > member.id]
        overfit = overfitting_report({n: c.counts for n, c in results.items()}, trained, held_out)
    return Evaluation(member.name, member.side, against, results, report, overfit)


def _evaluation_opponents(league: LeagueHandle, member_name: str,
                          against: str) -> tuple[PoolMember, EnsembleMix | None, list[str]]:
    """(the member, the ensemble or None for the pool, the names of its opponents)."""
    member = get_member(league, member_name)
    mix = None if against == "pool" else get_ensemble(league, against)
    if mix is not None and member.side != "defender":
        raise LeagueError(f"ensembles are attackers: evaluate a defender against {against!r}, "
                          f"not the attacker {member_name!r}")
    opponent_side = "attacker" if member.side == "defender" else "defender"
    opponents = list(mix.members) if mix else [m.name for m in pool(league, opponent_side)]
    return member, mix, opponents


# --- jobs ----------------------------------------------------------------------------------


def submit_job(league: LeagueHandle, kind: str, args: list[str]) -> Job:
    """Run `python -m arboids.league.cli <kind> <args>` in the background, tracked as a Job.

    Every job writes the league, so it needs the league's lock: taken here (a second writer is
    refused with `LeagueLocked`) and handed to the job's process, which holds it until it ends.
    The process reports its progress into the job's row; its output goes to `jobs/<id>.log`.
    """
    with league_lock(league.directory):
        with league.sessions.begin() as session:
            job = repository.create_job(session=session, league_id=league.league_id, kind=kind,
                                        message="queued")
        log_path = league.directory / JOBS_DIR / f"{job.id}.log"
        log_path.parent.mkdir(parents=True, exist_ok=True)
        command = [sys.executable, "-m", "arboids.league.cli", kind, *args,
                   "--root", str(league.config.root), "--league", league.name, "--job", job.id]
        try:
            with open(log_path, "wb") as log:
                process = subprocess.Popen(
                    command, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
                    start_new_session=True, env={**os.environ, HANDOVER_ENV: str(os.getpid())})
        except OSError as error:
            with league.sessions.begin() as session:
                repository.update_job(session=session, job=session.merge(job), status="failed",
                                      message=f"could not start: {error.strerror}")
            raise
        hand_over(league.directory, process.pid)
    with league.sessions.begin() as session:
        job = repository.update_job(session=session, job=session.merge(job), pid=process.pid)
    threading.Thread(target=_watch_job, args=(league, job.id, process), daemon=True).start()
    return job


def _watch_job(league: LeagueHandle, job_id: str, process: subprocess.Popen) -> None:
    """Reap the job's process; a process that died without reporting its end marks it failed."""
    code = process.wait()
    with league.sessions.begin() as session:
        job = repository.get_job(session=session, job_id=job_id)
        if job.status in ("queued", "running"):
            repository.update_job(session=session, job=job, status="failed",
                                  message=f"the job's process exited with code {code} before "
                                  f"finishing; see {JOBS_DIR}/{job_id}.log")


def get_job(league: LeagueHandle, job_id: str) -> Job:
    with league.sessions() as session:
        job = repository.get_job(session=session, job_id=job_id)
    if job is None or job.league_id != league.league_id:
        raise NotFound(f"league {league.name!r} has no job {job_id!r}")
    return job


def find_job(root: Path, job_id: str) -> tuple[LeagueHandle, Job]:
    """The job with this id in any league under `root`."""
    if not re.fullmatch(JOB_ID_PATTERN, job_id):
        raise NotFound(f"no job {job_id!r}")
    for name in list_leagues(root):
        try:
            league = open_league(root, name)
        except LeagueError:
            continue  # a league without rows yet cannot hold the job
        with league.sessions() as session:
            job = repository.get_job(session=session, job_id=job_id)
        if job is not None and job.league_id == league.league_id:
            return league, job
    raise NotFound(f"no job {job_id!r}")


@contextmanager
def writing(league: LeagueHandle, job_id: str | None = None) -> Iterator[Progress]:
    """Be the league's one writer for the block: hold its lock (`LeagueLocked` if another
    process holds it) and track the block in job `job_id`, as `running_job` does."""
    with running_job(league, job_id) as report, league_lock(league.directory):
        yield report


@contextmanager
def running_job(league: LeagueHandle, job_id: str | None,
                min_interval_s: float = 1.0) -> Iterator[Progress]:
    """Track the work inside the block in job `job_id` (if given); yields a progress reporter.

    The job is running while the block runs, then succeeded, or failed with the error's message.
    Progress is written at most once per `min_interval_s`, so a tight loop does not hammer the DB.
    """
    if job_id is None:
        yield lambda fraction, message: None
        return
    get_job(league, job_id)
    last_write = 0.0

    def update(**fields) -> None:
        with league.sessions.begin() as session:
            job = repository.get_job(session=session, job_id=job_id)
            repository.update_job(session=session, job=job, **fields)

    def report(fraction: float, message: str) -> None:
        nonlocal last_write
        if time.monotonic() - last_write >= min_interval_s:
            update(progress=fraction, message=message)
            last_write = time.monotonic()

    update(status="running", pid=os.getpid(), message="running")
    try:
        yield report
    except BaseException as error:
        # The message is served by open GETs: one line, no passwords, no server folders.
        message = describe(error).replace(str(league.config.root.resolve()), "<root>")
        update(status="failed", message=f"{type(error).__name__}: {message}"[:1000])
        raise
    update(status="succeeded", progress=1.0, message="done")
