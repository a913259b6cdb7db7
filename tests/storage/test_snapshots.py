"""Atomic snapshot registration: a row only after its files, nothing half-written visible."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest
from arboids.league.config import LeagueConfig
from arboids.league.errors import Conflict, LeagueError
from arboids.league.services import leagues, pool


@pytest.fixture
def league(database_url, tmp_path):
    config = LeagueConfig(name="alpha", root=tmp_path / "leagues", database_url=database_url,
                          phases=[{"side": "defender", "env_steps": 100},
                                  {"side": "attacker", "env_steps": 100}])
    return leagues.create_league(config)


def _write_weights(directory):
    (directory / "module.pt").write_bytes(b"weights")
    (directory / "meta.json").write_text('{"kind": "arboids"}')


def _visible(league):
    return [m.name for m in pool.pool(league)]


def test_a_new_league_pool_holds_the_scripted_members(league):
    assert [(m.name, m.side, m.kind) for m in pool.pool(league)] == [
        ("boids", "defender", "boids"), ("apf", "attacker", "apf")]
    assert [(p.index, p.side, p.target_steps) for p in leagues.status(league).phases] == [
        (0, "defender", 100), (1, "attacker", 100)]


def test_a_registered_snapshot_has_its_files_and_row(league):
    member = pool.register_snapshot(league, name="d-p0-s100", side="defender",
                                       kind="arboids", write=_write_weights, phase=0,
                                       env_steps=100, completes_phase=True)
    assert (league.path_of(member) / "module.pt").read_bytes() == b"weights"
    assert member.config_hash == league.config.config_hash()
    assert pool.latest_snapshot(league, "defender").name == "d-p0-s100"
    assert leagues.next_phase(league).index == 1  # completed with the same commit


def test_a_writer_that_fails_leaves_no_files_and_no_row(league):
    def crash(directory):
        (directory / "module.pt").write_bytes(b"half")
        raise OSError("disk full")

    with pytest.raises(OSError, match="disk full"):
        pool.register_snapshot(league, name="d-p0-s50", side="defender", kind="arboids",
                                  write=crash, phase=0, env_steps=50)
    assert "d-p0-s50" not in _visible(league)
    assert list((league.directory / "snapshots").iterdir()) == []


def test_a_row_that_cannot_be_written_takes_its_files_back(league):
    with pytest.raises(LeagueError, match="phase"):
        pool.register_snapshot(league, name="imported", side="defender", kind="arboids",
                                  write=_write_weights, completes_phase=True)
    assert "imported" not in _visible(league)
    assert not (league.directory / "snapshots" / "imported").exists()


def test_names_that_could_leave_the_league_directory_are_refused(league):
    for name in ("../escape", "a/b", ".hidden", "Upper"):
        with pytest.raises(LeagueError, match="invalid member name"):
            pool.register_snapshot(league, name=name, side="defender", kind="arboids",
                                      write=_write_weights)
    with pytest.raises(Conflict):
        pool.register_snapshot(league, name="boids", side="defender", kind="boids",
                                  write=_write_weights)


@pytest.mark.slow  # starts a process
def test_a_process_killed_between_files_and_row_leaves_nothing_visible(league, database_url):
    # The child dies (os._exit: no cleanup, like SIGKILL) after the files are in place but
    # before the row is committed.
    script = textwrap.dedent(f"""
        import os
        from pathlib import Path
        from arboids.league.services import leagues, pool
        from arboids.league.storage import repository
        league = leagues.open_league(Path({str(league.config.root)!r}), "alpha")
        repository.add_member = lambda **kw: os._exit(3)
        def write(directory):
            (directory / "module.pt").write_bytes(b"weights")
        pool.register_snapshot(league, name="d-p0-s100", side="defender", kind="arboids",
                                  write=write, phase=0, env_steps=100)
    """)
    child = subprocess.run([sys.executable, "-c", script], capture_output=True, timeout=120)
    assert child.returncode == 3, child.stderr.decode()
    orphan = league.directory / "snapshots" / "d-p0-s100"
    assert orphan.is_dir()  # the files made it, the row did not
    assert "d-p0-s100" not in _visible(league)
    assert pool.latest_snapshot(league, "defender") is None
    assert pool.sweep_orphans(league) == [orphan]  # what resume does first
    assert not orphan.exists()


def test_recreating_a_league_with_another_config_is_refused(league):
    changed = league.config.model_copy(update={"phases": league.config.phases[:1]})
    with pytest.raises(Conflict, match="another config"):
        leagues.create_league(changed)
    same = leagues.create_league(league.config)
    assert same.league_id == league.league_id and len(_visible(same)) == 2
