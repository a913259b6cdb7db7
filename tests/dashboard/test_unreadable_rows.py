"""A page shows what it can read: a row edited by hand leaves the rest of the page standing."""

from __future__ import annotations

import pytest
from arboids.league import curves
from arboids.league.services import pool
from arboids.league.storage import repository
from fastapi.testclient import TestClient


@pytest.fixture(scope="module")
def client(app):
    with TestClient(app) as test_client:
        yield test_client


def _evaluation(member: str, **changed) -> dict:
    return {"phase": 0, "side": "defender", "member": member, "phase_steps": 5,
            "league_steps": 5, "against": "scripted", "opponent": "apf", "episodes": 10,
            "defender_success": 0.5, "attacker_success": 0.5, "capture": 5, "timeout": 0,
            "breach": 5, "collision": 0, "passed": 0, **changed}


def test_malformed_evaluation_rows_are_left_out_of_the_league_page(client, demo):
    path = demo.directory / curves.EVALUATIONS_FILE
    curves.append_rows(path, curves.EVALUATION_COLUMNS, [
        _evaluation("defender-p0-readable"), _evaluation("defender-p0-words", episodes="ten"),
        _evaluation("defender-p0-empty", episodes=0)])
    with path.open("a") as handle:
        handle.write("0,defender,defender-p0-cut\n")  # a line cut short
    response = client.get("/ui/demo")
    assert response.status_code == 200
    assert "defender-p0-readable" in response.text
    assert not any(name in response.text for name in ("p0-words", "p0-empty", "p0-cut"))


def test_an_ensemble_edited_by_hand_is_named_on_the_pool_page(client, demo):
    apf = pool.get_member(demo, "apf")
    with demo.sessions.begin() as session:
        repository.create_ensemble(session=session, league_id=demo.league_id,
                                   name="Not A Name", weights={apf.id: 1.0})
    response = client.get("/ui/demo/pool")
    assert response.status_code == 200
    assert "Ensemble Not A Name cannot be read" in response.text
    assert 'id="pool"' in response.text  # the members are still listed
    assert client.get("/ui/demo/members/boids").status_code == 200
