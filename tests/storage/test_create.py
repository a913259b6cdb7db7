"""Creating a league is all or nothing, on SQLite and on PostgreSQL."""

from __future__ import annotations

import pytest
from arboids.league.config import LeagueConfig
from arboids.league.errors import Conflict, LeagueError
from arboids.league.services import leagues
from arboids.league.storage import repository


@pytest.fixture
def config(database_url, tmp_path):
    return LeagueConfig(name="alpha", root=tmp_path / "leagues", database_url=database_url,
                        phases=[{"side": "defender", "env_steps": 100}])


def test_a_creation_that_fails_in_the_database_leaves_nothing(config, monkeypatch):
    def fail(**_):
        raise RuntimeError("the database refused the phases")

    monkeypatch.setattr(repository, "ensure_phases", fail)
    with pytest.raises(RuntimeError, match="refused the phases"):
        leagues.create_league(config)
    assert not config.directory.exists()
    assert leagues.list_leagues(config.root) == []
    monkeypatch.undo()
    league = leagues.create_league(config)  # no rows were left behind to conflict with
    assert [p.target_steps for p in leagues.status(league).phases] == [100]


def test_a_creation_that_cannot_write_its_config_leaves_no_listed_league(config, monkeypatch):
    def fail(*_):
        raise OSError("disk full")

    monkeypatch.setattr(leagues, "atomic_write_text", fail)
    with pytest.raises(OSError, match="disk full"):
        leagues.create_league(config)
    assert not config.directory.exists() and leagues.list_leagues(config.root) == []
    monkeypatch.undo()
    leagues.create_league(config)  # PostgreSQL kept the rows committed before: taken up again
    assert leagues.list_leagues(config.root) == ["alpha"]


def test_ensemble_sampling_cannot_create_a_league(config):
    ensemble = config.model_copy(update={"sampling": config.sampling.model_copy(
        update={"mode": "ensemble", "ensemble": "mix"})})
    with pytest.raises(LeagueError, match="sampling.mode=ensemble"):
        leagues.create_league(ensemble)
    assert not config.directory.exists()


def test_reopening_a_league_keeps_its_directory_when_refused(config):
    leagues.create_league(config)
    changed = config.model_copy(update={"phases": [config.phases[0].model_copy(
        update={"env_steps": 200})]})
    with pytest.raises(Conflict, match="another config"):
        leagues.create_league(changed)
    assert leagues.list_leagues(config.root) == ["alpha"]


def _as_if_made_by_an_older_schema(league) -> None:
    with league.sessions.begin() as session:
        repository.get_league(session=session, name=league.name).config_hash = "0" * 16


def test_a_league_in_its_own_sqlite_file_reopens_after_the_schema_grew(tmp_path):
    config = LeagueConfig(name="alpha", root=tmp_path, phases=[{"side": "defender", "env_steps": 100}])
    _as_if_made_by_an_older_schema(leagues.create_league(config))
    league = leagues.create_league(config)  # the same league.yaml: starting it again resumes it
    with league.sessions() as session:
        assert repository.get_league(session=session, name="alpha").config_hash == config.config_hash()


def test_a_named_database_still_refuses_a_row_whose_hash_differs(config):
    # A named database may hold another directory's league of the same name: never adopted.
    _as_if_made_by_an_older_schema(leagues.create_league(config))
    with pytest.raises(Conflict, match="another config"):
        leagues.create_league(config)
