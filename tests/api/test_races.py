"""Requests racing on one unique name, on each backend: one wins, every other one gets 409, none
a 500 (on PostgreSQL the loser's insert used to raise UniqueViolation out of the route)."""

from __future__ import annotations

import threading
from concurrent.futures import ThreadPoolExecutor

import pytest
from arboids.league.config import LeagueConfig
from arboids.league.errors import Conflict
from arboids.league.services import leagues
from arboids.league.storage import repository

RACERS = 12
ON_EACH_BACKEND = pytest.mark.parametrize("league", ["sqlite", "postgresql"], indirect=True)


def _race(client, auth, body: dict) -> list[int]:
    """The status codes of RACERS posts of `body` to /ensembles, sent all at once, sorted."""
    start = threading.Barrier(RACERS)

    def post(_: int) -> int:
        start.wait(10)  # so that the transactions overlap
        return client.post("/ensembles", json=body, headers=auth).status_code

    with ThreadPoolExecutor(RACERS) as pool:
        return sorted(pool.map(post, range(RACERS)))


@ON_EACH_BACKEND
def test_parallel_posts_of_one_ensemble_name_give_one_201_and_409s(client, auth, league):
    for round_ in range(3):
        codes = _race(client, auth, {"name": f"mix-{round_}", "weights": {"apf": 1.0}})
        assert codes == [201] + [409] * (RACERS - 1), codes
    assert client.get("/ensembles").json() == [
        {"name": f"mix-{round_}", "mixture": {"apf": 1.0}} for round_ in range(3)]


@ON_EACH_BACKEND
def test_a_taken_ensemble_name_is_a_409_from_the_database_itself(client, auth, league):
    body = {"name": "mix", "weights": {"apf": 1.0}}
    assert client.post("/ensembles", json=body, headers=auth).status_code == 201
    again = client.post("/ensembles", json={**body, "weights": {"apf": 2.0}}, headers=auth)
    assert again.status_code == 409
    assert again.json()["detail"] == "league 'alpha' already has an ensemble 'mix'"


def test_two_servers_creating_one_league_in_a_shared_database_give_a_409(tmp_path, database_url,
                                                                         monkeypatch):
    config = {"name": "gamma", "phases": [{"side": "defender", "env_steps": 10}],
              "database_url": database_url}
    leagues.create_league(LeagueConfig(root=tmp_path / "server-a", **config))
    # The second server looked before the first committed: it found no row and inserts its own.
    monkeypatch.setattr(repository, "get_league", lambda **_: None)
    with pytest.raises(Conflict, match="'gamma' was being created by another writer"):
        leagues.create_league(LeagueConfig(root=tmp_path / "server-b", **config))
    assert not (tmp_path / "server-b" / "gamma").exists()  # nothing half-made is left
