"""The dashboard's leagues under a temporary root (one per test module) and the app serving them."""

from __future__ import annotations

import pytest
from arboids.league.api import Settings, create_app
from arboids.league.services import leagues
from dashboard_harness import TOKEN, build_demo_league, build_tiny_league


@pytest.fixture(scope="module")
def root(tmp_path_factory):
    return tmp_path_factory.mktemp("dashboard") / "leagues"


@pytest.fixture(scope="module")
def demo(root):
    league = build_demo_league(root)
    build_tiny_league(root)
    yield league
    leagues.close_databases()


@pytest.fixture(scope="module")
def app(root, demo):
    return create_app(Settings(root=root, token=TOKEN))


@pytest.fixture
def auth() -> dict[str, str]:
    return {"Authorization": f"Bearer {TOKEN}"}
