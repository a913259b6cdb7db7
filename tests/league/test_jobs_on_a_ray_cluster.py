"""With RAY_ADDRESS set, a job goes to the cluster through Ray's job-submission API.

A two-node `ray.cluster_utils.Cluster` (its head runs the dashboard, which serves the job API)
runs in a subprocess, so that it never meets the session's local Ray instance (`ray_local`):
one process can be connected to one Ray cluster only. The script submits a job, reads its
status from the row and from Ray, then kills the worker of a second job with -9: Ray reports
that job failed, and reading the row says so.
"""

import json
import os
import subprocess
import sys

import pytest

SCRIPT = r"""
import json, os, signal, socket, sys, time

from ray.cluster_utils import Cluster
from ray.job_submission import JobSubmissionClient

from arboids.league.config import LeagueConfig
from arboids.league.domain.jobs import FillMatrix
from arboids.league.services import jobs, leagues, matrix



def free_ports(count):
    # Every probe stays bound until all are chosen: a port released at once may be the
    # kernel's next answer, and Ray refuses two components on one port.
    probes = [socket.socket() for _ in range(count)]
    for probe in probes:
        probe.bind(("127.0.0.1", 0))
    ports = [probe.getsockname()[1] for probe in probes]
    for probe in probes:
        probe.close()
    return ports


# Ports of their own: another Ray instance on this machine may hold the default ones.
dashboard, head_agent, node_agent = free_ports(3)
cluster = Cluster(initialize_head=True, head_node_args={
    "num_cpus": 1, "include_dashboard": True, "dashboard_port": dashboard,
    "dashboard_agent_listen_port": head_agent})
cluster.add_node(num_cpus=1, dashboard_agent_listen_port=node_agent)
cluster.wait_for_nodes()
os.environ["RAY_ADDRESS"] = cluster.address  # the head tells where its job API listens


def wait(job_id, done, timeout_s=300):
    deadline = time.monotonic() + timeout_s
    while not done(job := jobs.get_job(league, job_id)):
        assert time.monotonic() < deadline, (job.status, job.message, job.log_tail)
        time.sleep(0.5)
    return job


league = leagues.create_league(LeagueConfig(
    name="alpha", root=sys.argv[1], phases=[{"side": "defender", "env_steps": 10}],
    evaluation={"episodes_per_cell": 4, "batch": 4}))
client = JobSubmissionClient()
deadline = time.monotonic() + 120
while True:  # the head's job agent answers a while after the nodes are up
    try:
        client.submit_job(entrypoint="true", submission_id="ready")
        break
    except RuntimeError:
        assert time.monotonic() < deadline, "the cluster's job API never became ready"
        time.sleep(1)
report = {}

done = wait(jobs.submit_job(league, FillMatrix(episodes=8)).id,
            lambda j: j.status not in ("queued", "running"))
while not client.get_job_status(jobs.RAY_ID_PREFIX + done.id).is_terminal():
    time.sleep(0.2)  # the worker ended the row just before its process exits
report["done"] = {"runner": done.runner, "status": done.status, "progress": done.progress,
                  "ray": client.get_job_status(jobs.RAY_ID_PREFIX + done.id).value,
                  "episodes": [c.episodes for c in matrix.matrix(league).cells.values()]}

endless = jobs.submit_job(league, FillMatrix(episodes=1_000_000))
running = wait(endless.id, lambda j: j.status == "running" and j.progress > 0)
os.kill(running.pid, signal.SIGKILL)  # the worker runs on this machine, as every node does
dead = wait(endless.id, lambda j: j.status != "running", timeout_s=60)
report["killed"] = {"status": dead.status, "message": dead.message,
                    "ray": client.get_job_status(jobs.RAY_ID_PREFIX + dead.id).value}
print(json.dumps(report))
sys.stdout.flush()
leagues.close_databases()
cluster.shutdown()
os._exit(0)  # Ray can hang at interpreter exit after a cluster shutdown
"""


@pytest.mark.slow
def test_a_job_runs_on_a_two_node_cluster_through_the_job_api(tmp_path):
    # The nodes start the worker with this interpreter; their environment is this one's.
    environment = {key: value for key, value in os.environ.items() if key != "RAY_ADDRESS"}
    done = subprocess.run([sys.executable, "-c", SCRIPT, str(tmp_path / "leagues")],
                          capture_output=True, text=True, timeout=540, env=environment)
    assert done.returncode == 0, done.stderr[-3000:]
    report = json.loads(done.stdout.strip().splitlines()[-1])
    assert report["done"] == {"runner": "ray", "status": "succeeded", "progress": 1.0,
                              "ray": "SUCCEEDED", "episodes": [8]}
    assert report["killed"]["ray"] == "FAILED"
    assert report["killed"]["status"] == "failed"
    assert "its Ray job arboids-" in report["killed"]["message"]
    assert "FAILED" in report["killed"]["message"]
