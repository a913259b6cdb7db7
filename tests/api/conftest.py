"""A league on SQLite under a temporary root, a TestClient for the API serving it, idle jobs."""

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
def league(root):
    config = LeagueConfig(name="alpha", root=root, phases=[{"side": "defender", "env_steps": 10}],
                          evaluation={"episodes_per_cell": 4, "batch": 4})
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
