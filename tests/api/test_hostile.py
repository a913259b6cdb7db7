"""Hostile input to the API: no 5xx, no secrets or server paths in open answers, one writer."""

from __future__ import annotations

import asyncio
import json
import os
import signal
import socket
import time

import pytest
import yaml
from arboids.league.api import Settings, create_app
from arboids.league.api.guard import MAX_BODY_BYTES, BodyGuard
from arboids.league.api.headers import SECURITY_HEADERS
from arboids.league.domain.jobs import FillMatrix
from arboids.league.services import jobs, leagues

PASSWORD = "s3cret-pw"
START = '{"kind": "start", "config": {"name": "beta", "phases": [{"side": "defender", "env_steps": 10}]%s}}'


def _start(extra: str) -> str:
    """A start body for league beta with `extra` JSON members added to its config."""
    return START % (", " + extra if extra else "")


# Raw JSON text, so that NaN, Infinity, 1e400, huge integers and lone surrogates arrive as sent.
HOSTILE_JOBS = [
    '{"kind": "matrix", "episodes": NaN}',
    '{"kind": "matrix", "episodes": Infinity}',
    '{"kind": "matrix", "episodes": -Infinity}',
    '{"kind": "matrix", "episodes": 1e400}',
    '{"kind": "matrix", "episodes": 10000000000000000000}',
    '{"kind": "matrix", "episodes": "' + "9" * 5000 + '"}',
    '{"kind": "matrix", "episodes": ' + "9" * 5000 + '}',
    '{"kind": "matrix", "league": "\\ud800"}',
    '{"kind": "matrix", "\\ud800": 1}',
    '{"kind": "\\ud800"}',
    '{"kind": "resume", "league": NaN}',
    '{"kind": "exploit", "defender": "boids", "steps": 10000000000000000000}',
    '{"kind": "exploit", "defender": "boids", "steps": 1e400}',
    START.replace("10", "10000000000000000000") % "",
    START.replace("10", "3000000000") % "",
    START.replace("10", "NaN") % "",
    START.replace("beta", "\\ud800") % "",
    _start('"evaluation": {"seed": 1e30}'),
    _start('"evaluation": {"seed": 1000000000000000000000000000000}'),
    _start('"evaluation": {"episodes_per_cell": Infinity}'),
    _start('"sampling": {"k": 1e400}'),
    _start('"sampling": {"k": NaN}'),
    _start('"env": {"obs_noise_distance": Infinity}'),
    _start('"env": {"agility": NaN}'),
    _start('"env": {"agility": [1.0, 1e400]}'),
    _start('"training": {"sac": {"gamma": NaN}}'),
    _start('"training": {"sac": {"target_entropy": -Infinity}}'),
    _start('"training": {"seed": 100000000000000000000}'),
    _start('"\\ud800": 1'),
    _start('"env": {"\\udfff": "\\ud800"}'),
    _start('"database_url": "postgresql://u:' + PASSWORD + '@h/db"'),
    _start('"sampling": {"mode": "ensemble", "ensemble": "mix"}'),
    '{"kind": "start", "config": {"name": "beta", "phases": []}}',
    '{"kind": "start", "config": {"name": "beta", "phases": "all"}}',
    '{"kind": "start", "config": []}',
    '{"kind": "start", "config": null}',
    '{"kind": "start"}',
    "[]", '"matrix"', "null", "0", "", "{", '{"kind": ', "not json",
    "[" * 50_000 + "]" * 50_000,
    '{"a":' * 20_000 + "1" + "}" * 20_000,
]
HOSTILE_EVALUATIONS = [
    '{"member": NaN}', '{"member": "\\ud800"}', '{"member": "boids", "against": 1e400}',
    '{"member": "boids", "league": "../etc"}', '{"member": ["boids"]}', "{}", "[]", "",
    '{"member": "boids", "against": "weave:amplitude=\\ud800"}',
    '{"member": "boids", "against": "weave:amplitude=1%s"}' % ("0" * 400),
    '{"member": "boids", "against": "weave:amplitude=1e400"}',
]


def _post(client, path: str, body: str, headers: dict[str, str]):
    """POST raw JSON text; a lone surrogate escape stays as sent."""
    return client.post(path, content=body.encode("utf-8", "surrogatepass"),
                       headers={**headers, "Content-Type": "application/json"})


def _safe(response) -> dict:
    assert response.status_code < 500, response.text
    return response.json()  # always JSON, and so always encodable


@pytest.mark.parametrize("body", HOSTILE_JOBS)
def test_hostile_job_bodies_are_refused_without_a_5xx(client, auth, league, root, idle_jobs,
                                                      body):
    response = _post(client, "/jobs", body, auth)
    answer = _safe(response)
    assert response.status_code in (400, 409, 422), answer
    assert PASSWORD not in response.text
    assert idle_jobs == [] and jobs.list_jobs(league) == []
    assert leagues.list_leagues(root) == ["alpha"] and not (root / "beta").exists()


@pytest.mark.parametrize("body", HOSTILE_EVALUATIONS)
def test_hostile_evaluation_bodies_are_refused_without_a_5xx(client, auth, league, idle_jobs,
                                                             body):
    response = _post(client, "/evaluations", body, auth)
    _safe(response)
    assert response.status_code in (400, 404, 422)
    assert idle_jobs == []


@pytest.mark.parametrize("extra, field", [
    ('"evaluation": {"seed": 1000000000000000000000000000000}', "evaluation.seed"),
    ('"env": {"obs_noise_distance": Infinity}', "env.obs_noise_distance"),
    ('"training": {"sac": {"target_entropy": -Infinity}}', "training.sac.target_entropy"),
    ('"sampling": {"window": 10000000000}', "sampling.window"),
])
def test_out_of_range_numbers_are_named(client, auth, extra, field):
    response = _post(client, "/jobs", _start(extra), auth)
    assert response.status_code == 422 and field in response.json()["message"]


def test_a_phase_too_long_for_the_database_is_refused_before_any_row(client, auth, root):
    body = json.loads(START.replace("10", "3000000000") % "")
    response = client.post("/jobs", json=body, headers=auth)
    assert response.status_code == 422
    assert "phases.0.env_steps" in response.json()["message"]


def test_ensemble_sampling_cannot_start_a_league(client, auth, root):
    response = _post(client, "/jobs", _start('"sampling": {"mode": "ensemble", "ensemble": "mix"}'),
                     auth)
    assert response.status_code == 400
    assert "sampling.mode=ensemble" in response.json()["detail"]
    assert not (root / "beta").exists()


@pytest.mark.parametrize("path", [
    "/pool?side=%ED%A0%80", "/pool?league=%00", "/pool?league=%ff%fe", "/jobs/%ED%A0%80",
    "/jobs/" + "a" * 10_000, "/ratings?nash=NaN", "/leagues/%2e%2e", "/leagues/%ED%A0%80",
    "/matrix?league=" + "a" * 100, "/jobs?league=ALPHA",
])
def test_hostile_query_and_path_parameters_get_no_5xx(client, path):
    response = client.get(path)
    _safe(response)
    assert response.status_code in (400, 404, 422)


@pytest.fixture
def broken_leagues(root, league):
    """Two leagues whose league.yaml is bad (one invalid, one not YAML), with a password in it."""
    url = f"postgresql://arboids:{PASSWORD}@db.example:5432/leagues"
    (root / "broken").mkdir()
    (root / "broken" / "league.yaml").write_text(yaml.safe_dump(
        {"name": "broken", "database_url": url, "phases": [{"side": "referee"}]}))
    (root / "garbled").mkdir()
    (root / "garbled" / "league.yaml").write_text(f"database_url: {url}\nphases: [\n")


def test_no_open_get_shows_a_password_or_the_server_root(client, root, league, broken_leagues,
                                                        monkeypatch):
    # A job that failed on an error quoting a database URL and a server path, also in its log.
    job = jobs.create_job(league, FillMatrix())
    secret = f"postgresql://u:{PASSWORD}@h/db for {root.resolve() / 'alpha' / 'league.db'}"
    jobs.log_path(league, job.id).parent.mkdir(parents=True, exist_ok=True)
    jobs.log_path(league, job.id).write_text(f"connecting to {secret}\n")

    def fail(*_args):
        raise RuntimeError(f"cannot reach {secret}")

    monkeypatch.setattr(jobs, "_run", fail)
    with pytest.raises(RuntimeError):
        jobs.run_job(league, job.id)
    assert jobs.get_job(league, job.id).log_tail.startswith("connecting to postgresql://u:***@")
    answers = {path: client.get(path) for path in [
        "/leagues", "/leagues/broken", "/leagues/garbled", "/leagues/nope", "/pool",
        "/pool?league=broken", "/pool?league=garbled", "/pool?league=nope", "/jobs?league=broken",
        "/ratings?league=broken", "/matrix?league=garbled", "/jobs?league=alpha",
        f"/jobs/{job.id}", "/jobs/0123456789abcdef0123456789abcdef"]}
    for path, response in answers.items():
        _safe(response)
        for secret in (PASSWORD, str(root), str(root.resolve())):
            assert secret not in response.text, (path, response.text)
    assert answers["/leagues/broken"].status_code == 409
    assert "phases.0.side" in answers["/leagues/broken"].json()["detail"]
    assert answers["/leagues/nope"].status_code == 404
    assert answers["/pool"].status_code == 400  # three leagues: name one
    failed = answers[f"/jobs/{job.id}"].json()
    assert failed["status"] == "failed" and "postgresql://u:***@h/db" in failed["message"]


def test_an_oversize_body_is_refused_before_the_token_is_checked(client, auth):
    oversize = b"{" + b" " * MAX_BODY_BYTES + b"}"
    for headers in ({}, {"Authorization": "Bearer wrong-token-0123456789"}, auth):
        response = client.post("/jobs", content=oversize,
                               headers={**headers, "Content-Type": "application/json"})
        assert response.status_code == 413, (headers, response.text)
    streamed = client.post("/jobs", content=iter([b" " * 65536] * 32), headers=auth)
    assert streamed.status_code == 413  # no Content-Length: cut off at the cap


def test_a_body_without_a_token_is_refused(client):
    response = client.post("/jobs", json={"kind": "matrix"})
    assert response.status_code == 401


@pytest.mark.parametrize("method, path, status", [
    ("DELETE", "/jobs", 405), ("PUT", "/pool", 405), ("POST", "/ratings", 405),
    ("POST", "/nowhere", 404),
])
def test_a_request_no_route_takes_gets_the_routers_answer(client, method, path, status):
    response = client.request(method, path, content=b"x" * (2 * MAX_BODY_BYTES))
    assert response.status_code == status


@pytest.mark.slow  # the first job's worker is a real process, killed to free the league
def test_a_second_writer_gets_409_and_a_dead_one_frees_the_league(client, auth, league,
                                                                  idle_jobs):
    first = client.post("/jobs", json={"kind": "matrix"}, headers=auth)
    assert first.status_code == 202, first.text
    for path, body in (("/jobs", {"kind": "matrix"}), ("/jobs", {"kind": "resume",
                                                                 "league": "alpha"}),
                       ("/evaluations", {"member": "boids"})):
        second = client.post(path, json=body, headers=auth)
        assert second.status_code == 409, second.text
        detail = second.json()["detail"]
        assert f"another job is writing league 'alpha' (job {first.json()['id']})" in detail
        assert str(idle_jobs[0].pid) not in detail and socket.gethostname() not in detail
    other = client.post("/jobs", json={"kind": "start", "config": {
        "name": "beta", "phases": [{"side": "defender", "env_steps": 10}]}}, headers=auth)
    assert other.status_code == 202  # another league has its own lock
    os.kill(idle_jobs[0].pid, signal.SIGKILL)
    deadline = time.monotonic() + 30
    while client.get(f"/jobs/{first.json()['id']}").json()["status"] != "failed":
        assert time.monotonic() < deadline
        time.sleep(0.1)
    again = client.post("/jobs", json={"kind": "matrix", "league": "alpha"}, headers=auth)
    assert again.status_code == 202, again.text


def test_the_openapi_document_says_what_the_server_does(client):
    spec = client.get("/openapi.json").json()
    for path in ("/jobs", "/evaluations"):
        assert {"202", "400", "401", "403", "404", "409", "413", "422"} <= set(
            spec["paths"][path]["post"]["responses"])
    for path in ("/pool", "/ratings", "/matrix", "/jobs"):
        assert {"200", "400", "404", "409", "422"} <= set(spec["paths"][path]["get"]["responses"])
    assert {"404", "409"} <= set(spec["paths"]["/leagues/{name}"]["get"]["responses"])
    accepted = spec["components"]["schemas"]["LeagueCreate"]["properties"]
    assert "name" in accepted and not {"root", "database_url", "init"} & set(accepted)


def test_no_byte_of_a_body_is_read_without_a_valid_token_or_within_an_oversize_length():
    async def app(_scope, _receive, _send):
        raise AssertionError("the app must not be reached")

    def call(headers: dict[str, str]) -> tuple[int, int]:
        """(status, receive calls) of one POST through the guard."""
        reads, sent = [], []

        async def receive():
            reads.append(1)
            return {"type": "http.request", "body": b" " * 65536, "more_body": True}

        async def send(message):
            sent.append(message)

        scope = {"type": "http", "method": "POST", "path": "/jobs", "query_string": b"",
                 "headers": [(k.lower().encode(), v.encode()) for k, v in headers.items()]}
        settings = Settings(root="leagues", token="t" * 20)
        guard = BodyGuard(app, settings, routes=create_app(settings).router.routes)
        asyncio.run(guard(scope, receive, send))
        return sent[0]["status"], len(reads)

    assert call({}) == (401, 0)
    assert call({"Authorization": "Bearer wrong-token-wrong"}) == (403, 0)
    assert call({"Authorization": "Bearer " + "t" * 20, "Content-Length": str(10**9)}) == (413, 0)
    assert call({"Content-Length": str(10**9)}) == (413, 0)  # size first: no token needed
    status, reads = call({"Authorization": "Bearer " + "t" * 20})  # a stream without a length
    assert status == 413 and reads == MAX_BODY_BYTES // 65536 + 1  # stopped right at the cap


@pytest.mark.parametrize("method, path, body", [
    ("GET", "/openapi.json", None), ("GET", "/pool", None), ("GET", "/", None),
    ("GET", "/static/dashboard.js", None), ("GET", "/nowhere", None),
    ("POST", "/jobs", {"kind": "matrix"}),  # refused by the body guard: no token
    ("POST", "/ensembles", {"name": "x"}),  # refused by validation
])
def test_every_response_carries_the_security_headers(client, method, path, body):
    response = client.request(method, path, json=body)
    assert {name: response.headers.get(name) for name in SECURITY_HEADERS} == SECURITY_HEADERS


@pytest.mark.parametrize("path", ["/docs", "/redoc", "/docs/oauth2-redirect"])
def test_no_page_loads_scripts_from_another_origin(client, path):
    # FastAPI's documentation pages load Swagger UI and ReDoc from a CDN: they are not served.
    assert client.get(path).status_code == 404
