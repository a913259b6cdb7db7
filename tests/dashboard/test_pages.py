"""The dashboard's pages through TestClient: what they show, what they refuse, what they hide."""

from __future__ import annotations

import re

import pytest
from arboids.league.services import evaluations
from arboids.league.storage import repository
from dashboard_harness import PAGES
from fastapi.testclient import TestClient


@pytest.fixture(scope="module")
def client(app):
    with TestClient(app) as test_client:
        yield test_client


@pytest.mark.parametrize("path", PAGES)
def test_every_page_is_html_with_only_local_assets_and_no_server_path(client, root, path):
    response = client.get(path)
    assert response.status_code == 200
    assert response.headers["content-type"].startswith("text/html")
    assert "default-src 'self'" in response.headers["content-security-policy"]
    assets = re.findall(r'(?:src|href)="([^"]+)"', response.text)
    assert assets and all(a.startswith("/") and not a.startswith("//") for a in assets), assets
    assert str(root.parent) not in response.text and "league.db" not in response.text
    assert "dashboard-token" not in response.text  # the token is never in a page


def test_leagues_are_listed_with_their_progress(client):
    page = client.get("/").text
    assert 'href="/ui/demo"' in page and 'href="/ui/tiny"' in page
    assert "4 of 4" in page and "12 of 12" in page  # phases done, cells played


def test_unknown_league_and_member_are_404_pages(client):
    response = client.get("/ui/nope")
    assert response.status_code == 404 and response.headers["content-type"].startswith("text/html")
    assert "no league &#39;nope&#39;" in response.text
    member = client.get("/ui/demo/members/ghost")
    assert member.status_code == 404 and "no member &#39;ghost&#39;" in member.text


@pytest.mark.parametrize("path", ["/ui/Demo", "/ui/-x/pool", "/ui/demo/members/a%20b"])
def test_malformed_names_in_urls_are_refused_like_the_api_does(client, path):
    response = client.get(path)
    assert response.status_code == 422
    assert response.headers["content-type"].startswith("text/html")
    assert "should match pattern" in response.text


def test_every_matrix_cell_links_to_its_episode(client):
    page = client.get("/ui/demo/matrix").text
    links = re.findall(r'<a href="(/ui/demo/episode/[^"]+)"><g class="matrix-cell" '
                       r'data-defender="([^"]+)" data-attacker="([^"]+)"', page)
    assert len(links) == 4 * 3
    assert all(href == f"/ui/demo/episode/{d}/{a}?seed=0" for href, d, a in links)


def test_the_episode_page_names_its_json_and_its_neighbouring_seeds(client):
    page = client.get("/ui/demo/episode/boids/apf?seed=5&agility=2.5").text
    assert 'data-source="/leagues/demo/episode?defender=boids&amp;attacker=apf&amp;seed=5&amp;' \
           'agility=2.5"' in page
    assert 'href="/ui/demo/episode/boids/apf?seed=4&amp;agility=2.5"' in page
    assert 'href="/ui/demo/episode/boids/apf?seed=6&amp;agility=2.5"' in page
    assert "?seed=-1" not in client.get("/ui/demo/episode/boids/apf").text
    assert re.findall(r"<script[^>]*>", page) == [
        '<script src="/static/dashboard.js" defer>', '<script src="/static/episode.js" defer>']


@pytest.mark.parametrize("path, code, message", [
    ("/ui/demo/episode/boids/ghost", 404, "no member &#39;ghost&#39;"),
    ("/ui/demo/episode/apf/boids", 400, "apf plays the attacker side"),
    ("/ui/demo/episode/boids/apf?seed=-1", 422, "query.seed"),
    ("/ui/demo/episode/boids/apf?agility=0", 422, "query.agility"),
    ("/ui/demo/episode/Boids/apf", 422, "should match pattern"),
])
def test_a_bad_episode_page_is_refused_like_the_api_does(client, path, code, message):
    response = client.get(path)
    assert response.status_code == code and message in response.text
    assert response.headers["content-type"].startswith("text/html")


def test_a_path_in_a_name_matches_no_page(client):
    assert client.get("/ui/demo/members/..%2F..%2Fleague.yaml").status_code == 404


def test_job_messages_are_escaped(client, demo):
    with demo.sessions.begin() as session:
        job = repository.create_job(session=session, league_id=demo.league_id, kind="matrix",
                                    params={"kind": "matrix", "episodes": None}, runner="local",
                                    message='<script>alert("x")</script>')
    page = client.get("/ui/demo").text
    assert '<script>alert("x")</script>' not in page
    assert "&lt;script&gt;alert(&#34;x&#34;)&lt;/script&gt;" in page
    with demo.sessions.begin() as session:
        session.delete(repository.get_job(session=session, job_id=job.id))


def test_the_pool_shows_lineage_and_links_every_member(client):
    page = client.get("/ui/demo/pool").text
    row = re.search(r'<tr data-member="defender-p2-2000">(.*?)</tr>', page, re.S).group(1)
    assert 'href="/ui/demo/members/defender-p0-2000"' in row  # its parent
    assert ">arboids<" in row and ">2<" in row and "2,000" in row
    for name in ("boids", "apf", "defender-init", "attacker-p3-2000"):
        assert f'href="/ui/demo/members/{name}"' in page


def test_a_trained_defender_page_shows_its_overfitting_report(client, demo):
    page = client.get("/ui/demo/members/defender-p0-2000").text
    report = evaluations.evaluation_report(demo, "defender-p0-2000").overfitting
    # Trained against what was in the pool before it: APF; held out: the later attackers.
    assert report.trained.member_ids == ("apf",)
    assert report.held_out.member_ids == ("attacker-p1-2000", "attacker-p3-2000")
    assert f"{report.gap_vs_held_out * 100:+.1f} points" in page
    assert "attacker-p1-2000, attacker-p3-2000" in page
    assert "hard-mix" in page  # its report against the ensemble


def test_the_curves_are_drawn_with_every_snapshot_evaluation(client):
    page = client.get("/ui/demo").text
    svg = re.search(r"<svg.*?</svg>", page, re.S).group(0)
    assert svg.count("<polyline") >= 3 * 4  # three panels, training in each of four phases
    # Three panels, in each a marker per APF / Boids / frozen evaluation row (6) and, for each
    # of the two defender snapshots, its gauntlet mean and its gauntlet worst.
    assert len(re.findall(r"<title>(defender|attacker)-p\d-2000 at", svg)) == 3 * (6 + 2 * 2)
    assert "defender vs gauntlet, worst" in svg


def test_ensembles_are_created_through_the_api_with_the_token(client, auth):
    body = {"league": "demo", "name": "even-mix", "weights": {"apf": 1, "attacker-p1-2000": 1}}
    assert client.post("/ensembles", json=body).status_code == 401
    created = client.post("/ensembles", json=body, headers=auth)
    assert created.status_code == 201, created.text
    assert created.json() == {"name": "even-mix",
                              "mixture": {"apf": 0.5, "attacker-p1-2000": 0.5}}
    listed = client.get("/ensembles", params={"league": "demo"}).json()
    assert sorted(e["name"] for e in listed) == ["even-mix", "hard-mix"]
    assert ">even-mix<" in client.get("/ui/demo/pool").text


@pytest.mark.parametrize("weights, code", [
    ({"apf": 0}, 422), ({"apf": float("inf")}, 422), ({}, 422),
    ({"boids": 1}, 400),  # a defender
    ({"ghost": 1}, 404),  # not in the pool, as for an evaluation
])
def test_bad_ensembles_are_refused(client, auth, weights, code):
    body = {"league": "demo", "name": "bad-mix", "weights": weights}
    response = client.post("/ensembles", content=_json(body), headers={
        **auth, "Content-Type": "application/json"})
    assert response.status_code == code, response.text


def _json(body) -> str:
    import json

    return json.dumps(body)  # allows inf, which the API must refuse


def test_the_pool_shows_a_zoo_members_parameters(tmp_path):
    from arboids.league.api import Settings, create_app
    from arboids.league.config import LeagueConfig
    from arboids.league.services import leagues
    from dashboard_harness import TOKEN
    from fastapi.testclient import TestClient

    leagues.create_league(LeagueConfig(
        name="zoo", root=tmp_path, phases=[{"side": "defender", "env_steps": 1000}],
        zoo=[{"name": "feint-wide", "kind": "feint", "params": {"offset": [25, 35], "side": 1}}]))
    with TestClient(create_app(Settings(root=tmp_path, token=TOKEN))) as client:
        page = client.get("/ui/zoo/pool").text
    row = re.search(r'<tr data-member="feint-wide">.*?</tr>', page, re.S).group(0)
    assert "feint" in row and "offset=25.0–35.0" in row and "side=1.0" in row


def test_the_league_page_names_its_champion(client, demo):
    from arboids.league.champion import champion

    best = champion(demo)
    paragraph = re.search(r'<p id="champion">.*?</p>', client.get("/ui/demo").text, re.S).group(0)
    assert best.member in paragraph and best.worst_opponent in paragraph
    assert f"{100 * best.worst:.1f}%" in paragraph


def test_the_ratings_page_marks_the_champion_defender(client, demo):
    from arboids.league.champion import champion

    best = champion(demo)
    page = client.get("/ui/demo/ratings").text
    board = re.search(r'<table class="data leaderboard" id="leaderboard-defender">.*?</table>',
                      page, re.S).group(0)
    marked = re.findall(r'<tr data-member="([^"]+)" data-champion="true">', board)
    assert marked == [best.member]
    row = re.search(rf'<tr data-member="{best.member}".*?</tr>', board, re.S).group(0)
    assert re.search(r'<td data-field="champion"><span[^>]*>champion</span></td>', row)
    assert board.count(">champion</span>") == 1
    attackers = re.search(r'id="leaderboard-attacker">.*?</table>', page, re.S).group(0)
    assert "data-champion" not in attackers and 'data-field="champion"' not in attackers
    tiny = client.get("/ui/tiny/ratings").text  # nothing evaluated: no champion, no error
    assert "data-champion" not in tiny and ">champion</span>" not in tiny
