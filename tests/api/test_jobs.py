"""Jobs run by a local worker process: cancel, a worker killed with -9, one schema for CLI and API.

The league is the scripted pool of `conftest.league` (boids vs apf, rounds of 4 episodes), so a
worker is busy as long as its matrix target asks, and nothing trains.
"""

from __future__ import annotations

import os
import signal
import socket
import time

import pytest
from arboids.league.cli import app
from arboids.league.domain.jobs import FillMatrix
from arboids.league.lock import Holder, league_lock
from arboids.league.services import jobs, leagues, matrix
from arboids.league.storage import repository
from typer.testing import CliRunner

ENDLESS = 1_000_000  # episodes per cell: the job runs until it is stopped


def _wait(client, job_id: str, done, timeout_s: float = 60.0) -> dict:
    deadline = time.monotonic() + timeout_s
    while not done(job := client.get(f"/jobs/{job_id}").json()):
        assert time.monotonic() < deadline, job
        time.sleep(0.2)
    return job


def _episodes(league) -> int:
    return sum(cell.episodes for cell in matrix.matrix(league).cells.values())


@pytest.mark.slow  # starts a process
def test_a_running_job_is_cancelled_cleanly(client, auth, league):
    job = client.post("/jobs", json={"kind": "matrix", "episodes": ENDLESS}, headers=auth).json()
    running = _wait(client, job["id"], lambda j: j["status"] == "running" and j["progress"] > 0)
    assert running["started_at"] is not None
    pid = jobs.get_job(league, job["id"]).pid

    assert client.delete(f"/jobs/{job['id']}").status_code == 401  # a token, as for every change
    response = client.delete(f"/jobs/{job['id']}", headers=auth)

    assert response.status_code == 200, response.json()
    cancelled = response.json()
    assert (cancelled["status"], cancelled["message"]) == ("cancelled", "cancelled")
    assert cancelled["finished_at"] is not None
    assert not Holder(pid, socket.gethostname()).is_alive()  # the worker is stopped
    with league_lock(league.directory):  # and the league is free for the next writer
        pass
    assert _episodes(league) > 0  # the rounds it finished are kept
    again = client.delete(f"/jobs/{job['id']}", headers=auth)
    assert (again.status_code, again.json()["status"]) == (200, "cancelled")


@pytest.mark.slow  # starts a process
def test_a_worker_killed_with_sigkill_shows_failed_and_resume_continues(client, auth, league):
    with league.sessions.begin() as session:  # the phase is done: a resume goes to the matrix
        [phase] = repository.list_phases(session=session, league_id=league.league_id)
        repository.update_phase(session=session, phase=phase, status="completed")
    first = client.post("/jobs", json={"kind": "resume", "league": "alpha"}, headers=auth).json()
    _wait(client, first["id"], lambda j: j["status"] == "running")
    os.killpg(jobs.get_job(league, first["id"]).pid, signal.SIGKILL)

    failed = _wait(client, first["id"], lambda j: j["status"] != "running", timeout_s=10)
    assert failed["status"] == "failed"
    assert "ended without reporting an end" in failed["message"], failed

    second = client.post("/jobs", json={"kind": "resume", "league": "alpha"}, headers=auth)
    assert second.status_code == 202, second.json()  # the dead worker's lock was released
    done = _wait(client, second.json()["id"], lambda j: j["status"] not in ("queued", "running"))
    assert (done["status"], done["progress"]) == ("succeeded", 1.0), done
    assert _episodes(league) == league.config.evaluation.episodes_per_cell
    assert "100%" in done["log_tail"] and str(league.config.root) not in done["log_tail"]


@pytest.mark.slow  # starts a process
def test_the_cli_and_the_api_queue_the_same_job_row(client, auth, league, root, idle_jobs):
    api = client.post("/jobs", json={"kind": "exploit", "defender": "boids", "steps": 50},
                      headers=auth).json()
    client.delete(f"/jobs/{api['id']}", headers=auth)
    cli = CliRunner().invoke(app, ["exploit", "boids", "--steps", "50", "--detach",
                                   "--root", str(root)])
    assert cli.exit_code == 0, cli.output
    [cli_row, api_row] = jobs.list_jobs(league)
    assert (cli_row.kind, cli_row.params) == (api_row.kind, api_row.params) \
        == ("exploit", {"defender": "boids", "steps": 50, "seeds": 1, "every": None, "start": None})
    assert cli_row.id in cli.output and cli_row.status == "queued"


@pytest.mark.parametrize(("cli", "body", "field"), [
    (["exploit", "boids", "--steps", "0"], {"kind": "exploit", "defender": "boids", "steps": 0},
     "steps"),
    (["exploit", "boids", "--steps", "100", "--every", "200"],
     {"kind": "exploit", "defender": "boids", "steps": 100, "every": 200}, "every"),
    (["exploit", "boids", "--steps", "100", "--every", "1"],
     {"kind": "exploit", "defender": "boids", "steps": 100, "every": 1}, "every"),
    (["exploit", "boids", "--steps", "100", "--seeds", "9"],
     {"kind": "exploit", "defender": "boids", "steps": 100, "seeds": 9}, "seeds"),
    (["matrix", "--fill", "--episodes", "0"], {"kind": "matrix", "episodes": 0}, "episodes"),
    (["evaluate", "Bad/Name"], {"kind": "evaluate", "member": "Bad/Name"}, "member"),
])
def test_the_cli_and_the_api_refuse_the_same_bad_parameters(client, auth, league, root, cli,
                                                            body, field):
    response = client.post("/jobs", json=body, headers=auth)
    assert response.status_code == 422 and field in response.json()["message"]
    result = CliRunner().invoke(app, [*cli, "--root", str(root)])
    assert result.exit_code == 2 and field in result.output.lower(), result.output
    assert jobs.list_jobs(league) == []


def test_cancelling_is_refused_clearly(client, auth, league):
    job = jobs.create_job(league, FillMatrix())
    with league.sessions.begin() as session:
        repository.update_job(session=session, job_id=job.id, only_if=("queued",),
                              status="succeeded")
    assert client.delete(f"/jobs/{job.id}", headers=auth).status_code == 409
    assert client.delete("/jobs/0123456789abcdef0123456789abcdef", headers=auth).status_code == 404
    assert client.delete("/jobs/not-an-id", headers=auth).status_code == 422
    assert client.delete(f"/jobs/{job.id}",
                         headers={"Authorization": "Bearer wrong"}).status_code == 403


@pytest.mark.slow  # starts a process
def test_the_cli_lists_and_cancels_jobs(league, root, idle_jobs):
    job = jobs.submit_job(league, FillMatrix(episodes=8))
    listed = CliRunner().invoke(app, ["jobs", "--root", str(root)])
    assert listed.exit_code == 0 and f"{job.id} matrix" in listed.output
    cancelled = CliRunner().invoke(app, ["cancel", job.id, "--root", str(root)])
    assert cancelled.exit_code == 0 and "cancelled" in cancelled.output
    assert idle_jobs[0].wait(10) is not None  # its worker was stopped
    leagues.close_databases()
