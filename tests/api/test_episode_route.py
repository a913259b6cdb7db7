"""`GET /leagues/{name}/episode`: one episode of a pairing, open like every GET, bounded inputs."""

from __future__ import annotations

import pytest
from arboids.league.api.schemas import EpisodePublic
from arboids.league.services import episodes

URL = "/leagues/alpha/episode"


def test_an_episode_is_the_services_as_json_without_a_token(client, league):
    response = client.get(URL, params={"defender": "boids", "attacker": "apf", "seed": 2})
    assert response.status_code == 200
    assert "default-src 'self'" in response.headers["content-security-policy"]
    answer = response.json()
    assert answer == EpisodePublic.model_validate(
        episodes.episode(league, "boids", "apf", 2)).model_dump()
    assert (answer["outcome"], answer["target_radius"], answer["capture_radius"]) == (
        "capture", 15.0, 5.0)
    assert len(answer["x"]) == answer["steps"] + 1 and len(answer["x"][0]) == 4


def test_the_seed_defaults_to_0_and_an_agility_is_the_episodes(client):
    default = client.get(URL, params={"defender": "boids", "attacker": "apf"}).json()
    assert default == client.get(URL, params={"defender": "boids", "attacker": "apf",
                                              "seed": 0}).json()
    faster = client.get(URL, params={"defender": "boids", "attacker": "apf", "agility": 3.5})
    assert (default["agility"], faster.json()["agility"]) == (2.0, 3.5)


@pytest.mark.parametrize("path, params, message", [
    (URL, {"defender": "ghost", "attacker": "apf"}, "league 'alpha' has no member 'ghost'"),
    (URL, {"defender": "boids", "attacker": "ghost"}, "league 'alpha' has no member 'ghost'"),
    ("/leagues/nope/episode", {"defender": "boids", "attacker": "apf"}, "no league 'nope'"),
])
def test_an_unknown_league_or_member_is_404(client, path, params, message):
    response = client.get(path, params=params)
    assert response.status_code == 404 and message in response.json()["detail"]


def test_a_member_on_the_wrong_side_is_400(client):
    response = client.get(URL, params={"defender": "apf", "attacker": "boids"})
    assert response.status_code == 400
    assert response.json() == {"detail": "apf plays the attacker side, not the defender side"}


@pytest.mark.parametrize("params, field", [
    ({"seed": -1}, "seed"), ({"seed": 2**31}, "seed"), ({"seed": "1.5"}, "seed"),
    ({"seed": "true"}, "seed"), ({"agility": 0.05}, "agility"), ({"agility": 11}, "agility"),
    ({"agility": "nan"}, "agility"), ({"defender": "Boids"}, "defender"),
    ({"attacker": "../apf"}, "attacker"),
])
def test_bad_input_is_422_naming_the_field(client, params, field):
    response = client.get(URL, params={"defender": "boids", "attacker": "apf", **params})
    assert response.status_code == 422
    assert [error["loc"] for error in response.json()["detail"]] == [["query", field]]


def test_the_openapi_document_states_the_bounds(client):
    operation = client.get("/openapi.json").json()["paths"]["/leagues/{name}/episode"]["get"]
    schemas = {p["name"]: p["schema"] for p in operation["parameters"]}
    assert schemas["seed"]["minimum"] == 0 and schemas["seed"]["maximum"] == 2**31 - 1
    assert schemas["agility"]["anyOf"][0] == {"type": "number", "minimum": 0.1, "maximum": 10.0}
    for name in ("name", "defender", "attacker"):
        assert schemas[name]["pattern"] == "^[a-z0-9][a-z0-9_-]{0,63}$"
    assert {"200", "400", "404", "422"} <= set(operation["responses"])
