"""The API through TestClient: open GETs, token-guarded POSTs, clear 422s, real jobs."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest
from arboids.league.services import jobs, leagues

QUICK_CONFIG = {"name": "beta", "phases": [{"side": "defender", "env_steps": 10}]}


def test_openapi_is_served_and_lists_every_resource(client):
    paths = client.get("/openapi.json").json()["paths"]
    assert {"/jobs", "/jobs/{job_id}", "/pool", "/ratings", "/matrix", "/evaluations"} <= set(paths)


def test_pool_lists_the_scripted_members_without_a_token(client):
    response = client.get("/pool")
    assert response.status_code == 200
    assert [(m["name"], m["side"], m["kind"]) for m in response.json()] == [
        ("boids", "defender", "boids"), ("apf", "attacker", "apf")]
    assert "path" not in response.json()[0]  # rows never leak as-is
    assert [m["name"] for m in client.get("/pool?side=attacker").json()] == ["apf"]


def test_leagues_are_listed_with_their_phases(client):
    assert client.get("/leagues").json() == ["alpha"]
    league = client.get("/leagues/alpha").json()
    assert [(p["side"], p["status"]) for p in league["phases"]] == [("defender", "pending")]
    assert (league["cells_played"], league["cells_total"]) == (0, 1)
    assert client.get("/leagues/beta").status_code == 404


def test_unknown_and_malformed_league_names_are_refused(client):
    assert client.get("/pool?league=nope").status_code == 404
    response = client.get("/pool", params={"league": "../etc"})
    assert response.status_code == 422 and "league" in response.json()["message"]


@pytest.mark.parametrize("path, body", [
    ("/jobs", {"kind": "matrix"}),
    ("/evaluations", {"member": "boids"}),
])
def test_posts_need_the_bearer_token(client, path, body):
    missing = client.post(path, json=body)
    assert missing.status_code == 401 and missing.headers["WWW-Authenticate"] == "Bearer"
    wrong = client.post(path, json=body, headers={"Authorization": "Bearer not-the-token"})
    assert wrong.status_code == 403


@pytest.mark.parametrize("body, field", [
    ({"kind": "matrix", "episodes": 0}, "body.matrix.episodes"),
    ({"kind": "fly"}, "body"),
    ({"kind": "matrix", "colour": "red"}, "body.matrix.colour"),
    ({"kind": "start", "config": {**QUICK_CONFIG, "phases": [{"side": "referee",
                                                             "env_steps": 5}]}},
     "body.start.config.phases.0.side"),
    ({"kind": "start", "config": {**QUICK_CONFIG, "root": "/etc"}}, "config.root"),
    ({"kind": "start", "config": {**QUICK_CONFIG, "name": "../up"}}, "body.start.config.name"),
    ({"kind": "exploit", "defender": "boids"}, "body.exploit.steps"),
])
def test_bad_job_bodies_get_422_naming_the_field(client, auth, body, field):
    response = client.post("/jobs", json=body, headers=auth)
    assert response.status_code == 422
    assert field in response.json()["message"]


def test_an_exploit_probe_needs_a_defender(client, auth, league):
    response = client.post("/jobs", json={"kind": "exploit", "defender": "apf", "steps": 10},
                           headers=auth)
    assert response.status_code == 400 and "not a defender" in response.json()["detail"]
    assert jobs.list_jobs(league) == []


@pytest.mark.parametrize(("start", "status"), [("apf", 400), ("boids", 400), ("ghost", 404)])
def test_an_exploit_probe_starts_only_from_a_learned_attacker(client, auth, league, start, status):
    response = client.post("/jobs", json={"kind": "exploit", "defender": "boids", "steps": 10,
                                          "start": start}, headers=auth)
    assert response.status_code == status and start in response.json()["detail"]
    assert jobs.list_jobs(league) == []


def test_evaluating_an_unknown_member_is_a_404_before_any_job(client, auth, league):
    response = client.post("/evaluations", json={"member": "ghost"}, headers=auth)
    assert response.status_code == 404 and "ghost" in response.json()["detail"]
    response = client.post("/evaluations", json={"member": "boids", "against": "no-such-mix"},
                           headers=auth)
    assert response.status_code == 404 and "no-such-mix" in response.json()["detail"]
    assert jobs.list_jobs(league) == []


@pytest.mark.slow  # starts a process
def test_a_killed_job_is_reported_failed(client, auth, league):
    job = client.post("/jobs", json={"kind": "matrix"}, headers=auth).json()
    assert job["status"] == "queued" and job["league"] == "alpha"
    os.kill(jobs.get_job(league, job["id"]).pid, signal.SIGKILL)
    deadline = time.monotonic() + 30
    while (state := client.get(f"/jobs/{job['id']}").json())["status"] in ("queued", "running"):
        assert time.monotonic() < deadline, state
        time.sleep(0.2)
    assert state["status"] == "failed" and "ended without reporting an end" in state["message"]
    assert state["finished_at"] is not None


def test_unknown_job_ids_are_404(client):
    assert client.get("/jobs/0123456789abcdef0123456789abcdef").status_code == 404
    assert client.get("/jobs/..%2F..%2Fetc").status_code == 404


def _finished(client, job_id: str) -> dict:
    """The job once it has run, which it must do within 3 minutes and successfully."""
    deadline = time.monotonic() + 180
    while (job := client.get(f"/jobs/{job_id}").json())["status"] in ("queued", "running"):
        assert time.monotonic() < deadline, job
        time.sleep(0.5)
    assert (job["status"], job["progress"]) == ("succeeded", 1.0), job
    return job


@pytest.mark.slow  # starts a process
def test_an_evaluation_job_fills_the_matrix_and_the_ratings(client, auth):
    response = client.post("/evaluations", json={"member": "boids"}, headers=auth)
    assert response.status_code == 202
    _finished(client, response.json()["id"])
    [cell] = client.get("/matrix").json()["cells"]
    assert (cell["defender"], cell["attacker"], cell["episodes"]) == ("boids", "apf", 4)
    assert cell["successes"] == cell["capture"] + cell["timeout"]
    assert cell["capture"] + cell["breach"] + cell["collision"] + cell["timeout"] \
        + cell["passed"] == 4
    ratings = client.get("/ratings", params={"nash": "true"}).json()
    assert [r["member"] for r in ratings["defender"]] == ["boids"]
    assert [r["member"] for r in ratings["attacker"]] == ["apf"]
    assert ratings["nash"]["value"] == pytest.approx(cell["success_rate"])


@pytest.mark.slow  # starts a process
def test_start_creates_the_league_and_launches_its_job(client, auth, root):
    response = client.post("/jobs", json={"kind": "start", "config": QUICK_CONFIG}, headers=auth)
    assert response.status_code == 202, response.json()
    job = response.json()
    beta = leagues.open_league(root, "beta")
    os.killpg(jobs.get_job(beta, job["id"]).pid, signal.SIGKILL)  # no training in this test
    assert (job["league"], job["kind"]) == ("beta", "resume")
    assert client.get("/leagues").json() == ["alpha", "beta"]
    assert (root / "beta" / "league.yaml").is_file()
    changed = {**QUICK_CONFIG, "phases": [{"side": "attacker", "env_steps": 10}]}
    conflict = client.post("/jobs", json={"kind": "start", "config": changed}, headers=auth)
    assert conflict.status_code == 409 and "another config" in conflict.json()["detail"]


# A fresh server process starts a league; its worker only sleeps. What the request loaded is
# then printed: the training stack (torch, RLlib) takes seconds to import, more on a busy host,
# and belongs to the worker alone.
START_IN_A_FRESH_SERVER = textwrap.dedent("""
    import json, subprocess, sys
    from arboids.league.api import Settings, create_app
    from arboids.league.services import jobs, leagues
    from fastapi.testclient import TestClient

    real_popen = subprocess.Popen
    jobs.subprocess.Popen = lambda _command, **options: real_popen(
        [sys.executable, "-c", "import time; time.sleep(60)"], **options)
    token = "t" * 20
    with TestClient(create_app(Settings(root=sys.argv[1], token=token))) as client:
        response = client.post("/jobs", json={"kind": "start", "config": json.loads(sys.argv[2])},
                               headers={"Authorization": "Bearer " + token})
    heavy = sorted(name for name in ("torch", "ray.rllib") if name in sys.modules)
    print(json.dumps({"status": response.status_code, "pid": jobs.get_job(
        leagues.open_league(sys.argv[1], "beta"), response.json()["id"]).pid, "heavy": heavy}))
""")


@pytest.mark.slow  # starts a process
def test_starting_a_league_leaves_the_training_stack_to_its_worker(tmp_path):
    output = subprocess.run([sys.executable, "-c", START_IN_A_FRESH_SERVER, str(tmp_path),
                             json.dumps(QUICK_CONFIG)], capture_output=True, text=True, timeout=120)
    assert output.returncode == 0, output.stderr
    answer = json.loads(output.stdout.splitlines()[-1])
    os.killpg(answer["pid"], signal.SIGKILL)
    assert (answer["status"], answer["heavy"]) == (202, [])


def _rate_with_a_champion(league) -> None:
    """Two learned defenders rated from matches written straight into the rows (nothing plays):
    defender-top wins every episode of the matrix, defender-steady three in four; on the
    evaluation seeds defender-top falls to 50% against the gauntlet and defender-steady holds
    80%. The champion, the best worst case, is defender-steady, second on the board."""
    from arboids.league import curves
    from arboids.league.services import ratings
    from arboids.league.storage import repository

    from arboids.stats import OutcomeCounts

    with league.sessions.begin() as session:
        ids = {m.name: m.id for m in repository.list_members(session=session,
                                                             league_id=league.league_id)}
        for name in ("defender-top", "defender-steady"):
            ids[name] = repository.add_member(session=session, league_id=league.league_id,
                                              name=name, side="defender", kind="sac", phase=0).id
        for defender, wins in (("boids", 4), ("defender-top", 16), ("defender-steady", 12)):
            repository.record_match(
                session=session, defender_id=ids[defender], attacker_id=ids["apf"], seed=0,
                counts=OutcomeCounts(episodes=16, capture=wins, timeout=0, breach=16 - wins,
                                     collision=0, passed=0))
    ratings.update_ratings(league)
    rows = [{"phase": 0, "side": "defender", "member": member, "phase_steps": 10,
             "league_steps": 10, "against": against, "opponent": opponent, "episodes": 10,
             "defender_success": success, "attacker_success": 1 - success,
             "capture": round(10 * success), "timeout": 0, "breach": 10 - round(10 * success),
             "collision": 0, "passed": 0}
            for member, against, opponent, success in (
                ("defender-top", "scripted", "apf", 1.0), ("defender-top", "gauntlet", "g", 0.5),
                ("defender-steady", "scripted", "apf", 0.9),
                ("defender-steady", "gauntlet", "g", 0.8))]
    curves.append_rows(league.directory / curves.EVALUATIONS_FILE, curves.EVALUATION_COLUMNS, rows)


@pytest.mark.parametrize("league", ["sqlite", "postgresql"], indirect=True)
def test_the_ratings_mark_the_champion_defender(client, league):
    _rate_with_a_champion(league)
    for nash in ("false", "true"):
        ratings = client.get("/ratings", params={"nash": nash}).json()
        assert [(r["member"], r["champion"]) for r in ratings["defender"]] == [
            ("defender-top", False), ("defender-steady", True), ("boids", False)]
        assert [(r["member"], r["champion"]) for r in ratings["attacker"]] == [("apf", False)]
    (league.directory / "evaluations.csv").unlink()  # rated, but no snapshot evaluated
    ratings = client.get("/ratings").json()
    assert ratings["defender"] and not any(r["champion"] for r in ratings["defender"])
    row = client.get("/openapi.json").json()["components"]["schemas"]["RatingPublic"]
    assert "champion" in row["properties"] and "champion" not in row.get("required", [])


ZOO_SPEC = "orbit:radius=22,cone=0.5..0.9"


def test_the_openapi_pattern_names_every_scripted_attacker_and_its_parameters(client):
    from arboids.envs.scripted import SCRIPTED

    schemas = client.get("/openapi.json").json()["components"]["schemas"]
    for name in ("EvaluationCreate", "EvaluateJob"):
        against = schemas[name]["properties"]["against"]
        assert against["maxLength"] == 256 and against["default"] == "pool"
        for kind, policy in SCRIPTED.items():
            assert (f"{kind}:" in against["pattern"]) == (policy.side == "attacker")
            assert all(parameter in against["pattern"] for parameter in policy.params)


@pytest.mark.parametrize("league", ["sqlite", "postgresql"], indirect=True)
@pytest.mark.parametrize("path, kind", [("/evaluations", {}), ("/jobs", {"kind": "evaluate"})])
@pytest.mark.parametrize("against, message", [
    ("fly:speed=2", "'fly' is not a scripted attacker"),
    ("boids:", "'boids' is not a scripted attacker"),
    ("weave:speed=2", "weave has no parameter 'speed'"),
    ("weave:amplitude=2..1", "low <= high"),
    ("weave:amplitude=nan", "finite number"),
    ("weave:amplitude=1e3", "plain decimal numbers"),
    ("weave:amplitude=0.9;rm", "NAME=NUMBER or NAME=LOW..HIGH"),
])
def test_a_bad_zoo_spec_is_a_422_naming_against(client, auth, league, path, kind, against,
                                               message):
    response = client.post(path, json={**kind, "member": "boids", "against": against},
                           headers=auth)
    assert response.status_code == 422, response.json()
    assert "against" in response.json()["message"] and message in response.json()["message"]
    assert jobs.list_jobs(league) == []


@pytest.mark.parametrize("league", ["sqlite", "postgresql"], indirect=True)
def test_a_zoo_spec_the_league_cannot_play_is_refused_before_any_job(client, auth, league):
    response = client.post("/evaluations", json={"member": "apf", "against": "weave"},
                           headers=auth)
    assert response.status_code == 400
    assert "a scripted attacker plays defenders" in response.json()["detail"]
    response = client.post("/evaluations", json={"member": "boids", "against": "fly"},
                           headers=auth)
    assert response.status_code == 404 and "no ensemble 'fly'" in response.json()["detail"]
    assert jobs.list_jobs(league) == []


@pytest.mark.slow  # starts a process
@pytest.mark.parametrize("league", ["sqlite", "postgresql"], indirect=True)
@pytest.mark.parametrize("against", [ZOO_SPEC, "apf"])
def test_a_zoo_spec_is_queued_as_an_evaluation(client, auth, league, idle_jobs, against):
    response = client.post("/evaluations", json={"member": "boids", "against": against},
                           headers=auth)
    assert response.status_code == 202, response.json()
    assert response.json()["params"] == {"member": "boids", "against": against}
    [job] = jobs.list_jobs(league)
    assert (job.kind, job.params) == ("evaluate", {"member": "boids", "against": against})


@pytest.mark.slow  # starts a process
def test_a_zoo_evaluation_job_reports_its_cell_and_stores_nothing(client, auth, league):
    response = client.post("/evaluations", json={"member": "boids", "against": "weave:"},
                           headers=auth)
    assert response.status_code == 202, response.json()
    job = _finished(client, response.json()["id"])
    episodes = league.config.evaluation.snapshot_episodes
    assert "boids vs weave: " in job["log_tail"] and f"of {episodes} (capture " in job["log_tail"]
    assert client.get("/matrix").json()["cells"] == []
    assert client.get("/ratings").json()["defender"] == []
