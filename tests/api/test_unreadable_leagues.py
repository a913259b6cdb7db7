"""A league that cannot be read (its database gone, down or not a database, its league.yaml
naming another league) is refused on its own routes and listed as such; every other league of
the server keeps working."""

from __future__ import annotations

import pytest
import yaml
from arboids.league.config import LEAGUE_FILE, LeagueConfig
from arboids.league.domain.jobs import FillMatrix
from arboids.league.errors import Unavailable
from arboids.league.services import jobs, leagues
from sqlalchemy import text

PHASES = [{"side": "defender", "env_steps": 10}]


def _break_database(root, how: str) -> None:
    """League `beta` under `root`, made unreadable in one of the ways a league can be."""
    beta = leagues.create_league(LeagueConfig(name="beta", root=root, phases=PHASES))
    leagues.close_databases()  # a fresh server: nothing of beta is open yet
    stored = beta.directory / LEAGUE_FILE
    document = yaml.safe_load(stored.read_text())
    if how == "not a database":
        (beta.directory / "league.db").write_bytes(b"this is no SQLite file " * 100)
    elif how == "database gone":
        (beta.directory / "league.db").unlink()
    elif how == "unreachable PostgreSQL":
        document["database_url"] = "postgresql://league@127.0.0.1:1/league"  # nothing listens
    elif how == "in-memory database":
        document["database_url"] = "sqlite://"
    elif how == "another league's name":
        document["name"] = "gamma"
    stored.write_text(yaml.safe_dump(document))


BROKEN = ["not a database", "database gone", "unreachable PostgreSQL", "in-memory database",
          "another league's name"]


@pytest.mark.slow  # the readable league's job runs in a worker process of its own
@pytest.mark.parametrize("how", BROKEN)
def test_one_unreadable_league_leaves_the_others_working(client, auth, league, root, how,
                                                         idle_jobs):
    job = jobs.submit_job(league, FillMatrix())
    _break_database(root, how)

    page = client.get("/")
    assert page.status_code == 200
    assert 'href="/ui/alpha"' in page.text and "League beta cannot be read: league" in page.text
    assert client.get(f"/jobs/{job.id}").json()["status"] in ("queued", "running")
    own = client.get("/leagues/beta")
    assert own.status_code in (409, 503) and own.json()["detail"].startswith("league 'beta':")
    assert str(root) not in own.json()["detail"]
    assert client.get("/pool", params={"league": "beta"}).status_code in (409, 503)
    assert client.post("/jobs", json={"kind": "matrix", "league": "beta"},
                       headers=auth).status_code in (409, 503)
    # A job of the readable league can still be cancelled; one found nowhere may be in the
    # league that cannot be read, and the answer says so.
    assert client.delete(f"/jobs/{job.id}", headers=auth).json()["status"] == "cancelled"
    missing = client.get("/jobs/" + "0" * 32)
    assert missing.status_code == 404 and "'beta' cannot be read" in missing.json()["detail"]


def test_reading_a_league_whose_sqlite_file_is_gone_creates_no_file(root):
    beta = leagues.create_league(LeagueConfig(name="beta", root=root, phases=PHASES))
    leagues.close_databases()
    (beta.directory / "league.db").unlink()
    with pytest.raises(Unavailable, match="SQLite file does not exist"):
        leagues.open_league(root, "beta")
    assert not (beta.directory / "league.db").exists()


def test_a_database_failure_after_opening_is_unavailable_too(league):
    with pytest.raises(Unavailable, match="league 'alpha': its database cannot be read"):
        with league.sessions() as session:
            session.execute(text("SELECT * FROM no_such_table"))
