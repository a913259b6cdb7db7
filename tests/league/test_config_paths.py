"""Where a config's paths lead: relative ones from the config file's folder, shipped policies
from the installed package, a relative SQLite database inside the league, whichever folder the
process runs in; and database URLs that cannot hold a league are refused."""

from __future__ import annotations

import tomllib
from fnmatch import fnmatch
from pathlib import Path

import pytest
import yaml
from arboids.league.cli import app
from arboids.league.config import InitConfig, LeagueConfig, load_league_config
from arboids.league.services import leagues
from pydantic import ValidationError
from typer.testing import CliRunner

REPO = Path(__file__).resolve().parents[2]
BASE = {"name": "alpha", "phases": [{"side": "defender", "env_steps": 100}]}


def test_relative_paths_are_relative_to_the_config_file(tmp_path, monkeypatch):
    folder = tmp_path / "experiments"
    folder.mkdir()
    (folder / "league.yaml").write_text(yaml.safe_dump(
        {**BASE, "root": "leagues", "init": {"defender": "runs/start", "attacker": "my-attacker"}}))
    monkeypatch.chdir(tmp_path)
    config = load_league_config("experiments/league.yaml")
    assert config.root == folder / "leagues"
    assert config.init.defender == str(folder / "runs" / "start")
    assert config.init.attacker == "my-attacker"  # a pool member, not a path


def test_the_quick_league_finds_its_shipped_start_from_anywhere(tmp_path, monkeypatch):
    copy = tmp_path / "league-quick.yaml"
    copy.write_text((REPO / "configs" / "league-quick.yaml").read_text())
    monkeypatch.chdir(tmp_path)
    start = InitConfig.path_of(load_league_config(copy).init.defender)
    assert (start / "module.pt").is_file() and (start / "meta.json").is_file()


def test_every_shipped_policy_file_is_package_data():
    patterns = tomllib.loads((REPO / "pyproject.toml").read_text())[
        "tool"]["setuptools"]["package-data"]["arboids.policies"]
    shipped = [path.relative_to(REPO / "policies").as_posix()
               for path in (REPO / "policies" / "pretrained").rglob("*") if path.is_file()]
    assert shipped and all(any(fnmatch(name, p) for p in patterns) for name in shipped)


@pytest.mark.parametrize("url", ["sqlite://", "sqlite:///:memory:",
                                 "sqlite:///file::memory:?uri=true", "mysql://db/league",
                                 "not a url"])
def test_a_database_url_that_cannot_hold_a_league_is_refused(url):
    with pytest.raises(ValidationError, match="database_url"):
        LeagueConfig.model_validate({**BASE, "database_url": url})


def test_an_in_memory_default_database_is_refused_at_creation(tmp_path, monkeypatch):
    monkeypatch.setenv(leagues.DATABASE_ENV, "sqlite://")
    config = tmp_path / "league.yaml"
    config.write_text(yaml.safe_dump(BASE))
    result = CliRunner().invoke(app, ["init", str(config)])
    assert result.exit_code == 2 and "in-memory" in result.output
    assert not (tmp_path / "leagues").exists()


def test_a_relative_sqlite_database_lives_in_the_league_directory(tmp_path, monkeypatch):
    config = tmp_path / "league.yaml"
    config.write_text(yaml.safe_dump({**BASE, "database_url": "sqlite:///odd-rel.db"}))
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    try:
        assert CliRunner().invoke(app, ["init", str(config)]).exit_code == 0
        leagues.close_databases()
        status = CliRunner().invoke(app, ["status", "--root", str(tmp_path / "leagues")])
        assert status.exit_code == 0, status.output
        assert "league alpha" in status.output
    finally:
        leagues.close_databases()
    assert (tmp_path / "leagues" / "alpha" / "odd-rel.db").is_file()
    assert list(elsewhere.iterdir()) == []
