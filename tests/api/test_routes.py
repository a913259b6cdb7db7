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


@pytest.mark.slow  # starts a process
def test_an_evaluation_job_fills_the_matrix_and_the_ratings(client, auth):
    response = client.post("/evaluations", json={"member": "boids"}, headers=auth)
    assert response.status_code == 202
    job_id = response.json()["id"]
    deadline = time.monotonic() + 180
    while (job := client.get(f"/jobs/{job_id}").json())["status"] in ("queued", "running"):
        assert time.monotonic() < deadline, job
        time.sleep(0.5)
    assert (job["status"], job["progress"]) == ("succeeded", 1.0), job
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
