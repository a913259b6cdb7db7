"""A league under a temporary root (on SQLite, or on PostgreSQL when asked), a TestClient for the
API serving it, idle jobs."""

from __future__ import annotations

import subprocess
import sys

import pytest
from arboids.league.api import Settings, create_app
from arboids.league.config import LeagueConfig
from arboids.league.services import jobs, leagues
from fastapi.testclient import TestClient

TOKEN = "test-token-0123456789abcdef"


@pytest.fixture
def root(tmp_path):
    return tmp_path / "leagues"


@pytest.fixture
def league(request, root):
    """The league `alpha`, in its own SQLite file. A test that parametrizes it with
    "postgresql" (`parametrize("league", ["sqlite", "postgresql"], indirect=True)`) gets it in a
    fresh PostgreSQL schema instead, where the leagues its requests start go too."""
    url = None
    if getattr(request, "param", "sqlite") == "postgresql":
        url = request.getfixturevalue("pg_url")
        request.getfixturevalue("monkeypatch").setenv(leagues.DATABASE_ENV, url)
    config = LeagueConfig(name="alpha", root=root, phases=[{"side": "defender", "env_steps": 10}],
                          evaluation={"episodes_per_cell": 4, "batch": 4}, database_url=url)
    yield leagues.create_league(config)
    leagues.close_databases()


@pytest.fixture
def app(root, league):
    return create_app(Settings(root=root, token=TOKEN))


@pytest.fixture
def client(app):
    with TestClient(app) as test_client:
        yield test_client


@pytest.fixture
def auth() -> dict[str, str]:
    return {"Authorization": f"Bearer {TOKEN}"}


@pytest.fixture
def idle_jobs(monkeypatch):
    """Jobs are launched for real (lock, row, process, watcher), but the process only sleeps:
    nothing trains or plays. Yields the processes started; they are killed at the end."""
    started: list[subprocess.Popen] = []
    real_popen = subprocess.Popen

    def popen(_command, **options):
        started.append(real_popen([sys.executable, "-c", "import time; time.sleep(120)"],
                                  **options))
        return started[-1]

    monkeypatch.setattr(jobs.subprocess, "Popen", popen)
    yield started
    for process in started:
        process.kill()
        process.wait()
