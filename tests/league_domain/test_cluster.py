"""The multi-node path: an evaluation spread over a two-node `ray.cluster_utils.Cluster`.

The cluster runs in a subprocess so that it never meets the session's local Ray instance
(`ray_local`): one process can be connected to only one Ray cluster.
"""

import json
import subprocess
import sys

import pytest

SCRIPT = r"""
import json, os, sys

import ray
from ray.cluster_utils import Cluster

from arboids.envs.config import EnvConfig
from arboids.league.evaluation import Member, cross_play_cells, evaluate_cells

cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1, "include_dashboard": False})
cluster.add_node(num_cpus=1)
cluster.wait_for_nodes()
ray.init(address=cluster.address, log_to_driver=False)
defenders = [Member(f"boids-{i}", "boids") for i in range(3)]
attackers = [Member(f"apf-{i}", "apf") for i in range(2)]
results = evaluate_cells(cross_play_cells(defenders, attackers), episodes=30, seed=0,
                         env_cfg=EnvConfig())
print(json.dumps({
    "cluster_nodes": sorted(n["NodeID"] for n in ray.nodes() if n["Alive"]),
    "task_nodes": [r.node_id for r in results],
    "episodes": [r.counts.episodes for r in results],
}))
sys.stdout.flush()
ray.shutdown()
cluster.shutdown()
os._exit(0)  # Ray can hang at interpreter exit after a cluster shutdown
"""


@pytest.mark.slow
def test_evaluation_runs_on_both_nodes_of_a_two_node_cluster():
    done = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    report = json.loads(done.stdout.strip().splitlines()[-1])
    assert len(report["cluster_nodes"]) == 2
    assert report["episodes"] == [30] * 6
    assert set(report["task_nodes"]) == set(report["cluster_nodes"])  # both nodes did work
