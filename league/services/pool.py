"""The pool of frozen policies: scripted members, training snapshots and imported ones."""

from __future__ import annotations

import os
import shutil
from collections.abc import Callable
from pathlib import Path

from ..errors import Conflict, LeagueError, NotFound
from ..storage import repository
from ..storage.files import atomic_directory, copy_regular_file, is_staging
from ..storage.models import PoolMember
from .handle import LeagueHandle, check_name, phase_row

SNAPSHOTS_DIR = "snapshots"
SNAPSHOT_FILES = ("module.pt", "meta.json")  # what an imported snapshot may bring along


def _check_side(side: str) -> str:
    # A side that no member can have would list nothing, as if the pool were empty.
    if side not in ("defender", "attacker"):
        raise LeagueError(f"side must be 'defender' or 'attacker', got {side!r}")
    return side


def pool(league: LeagueHandle, side: str | None = None) -> list[PoolMember]:
    if side is not None:
        _check_side(side)
    with league.sessions() as session:
        return repository.list_members(session=session, league_id=league.league_id, side=side)


def player(league: LeagueHandle, member: PoolMember):
    """`member` as an `arboids.policies.controllers.Member`: what a task needs to play it."""
    from arboids.policies.controllers import Member

    path = league.path_of(member)
    # Absolute: a Ray task may run in another working directory (or on another node).
    return Member(member.name, member.kind, None if path is None else str(path.resolve()),
                  dict(member.params or {}))


def get_member(league: LeagueHandle, name: str) -> PoolMember:
    with league.sessions() as session:
        member = repository.get_member(session=session, league_id=league.league_id, name=name)
    if member is None:
        raise NotFound(f"league {league.name!r} has no member {name!r}")
    return member


def learned_member(league: LeagueHandle, name: str, side: str) -> PoolMember:
    """Pool member `name`, refused unless it is of `side` and has weights (not scripted)."""
    member = get_member(league, name)
    if member.side != side or league.path_of(member) is None:
        raise LeagueError(f"{name!r} is not a learned {side} of league {league.name!r}")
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
    _check_side(side)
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
                row = phase_row(session, league, phase)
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
    # Absolute, not resolved: resolving would follow a link, which is refused instead.
    source = Path(source).absolute()
    if source.is_symlink():
        raise LeagueError(f"{source} is a link; copy the files instead")
    if not source.is_dir():
        raise LeagueError(f"{source} is not a snapshot directory")

    from arboids.policies.controllers import controller_for
    from arboids.policies.kinds import SIDES
    from arboids.policies.snapshot import read_meta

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


def latest_snapshot(league: LeagueHandle, side: str) -> PoolMember | None:
    """Where a side's learner resumes from: its newest training snapshot."""
    with league.sessions() as session:
        return repository.latest_snapshot(session=session, league_id=league.league_id, side=side)
