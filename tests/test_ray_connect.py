"""A command without RAY_ADDRESS starts its own Ray instance, whatever /tmp/ray remembers."""

import os
import subprocess
import sys

import pytest

SCRIPT = r"""
import os
from pathlib import Path

import ray
from ray._private.utils import get_ray_address_file

from arboids.ray_connect import connect_ray

record = Path(get_ray_address_file(None))
kept = record.read_text() if record.exists() else None
record.parent.mkdir(parents=True, exist_ok=True)
record.write_text("192.0.2.1:6379")  # a cluster that died (TEST-NET: nothing answers there)
try:
    connect_ray(num_cpus=1)
    print(ray.is_initialized(), ray._private.worker.global_worker.node.address)
finally:
    ray.shutdown()
    if kept is None:
        record.unlink(missing_ok=True)
    else:
        record.write_text(kept)
"""


@pytest.mark.slow  # starts a process
def test_a_dead_clusters_record_is_not_joined():
    environment = {k: v for k, v in os.environ.items() if k != "RAY_ADDRESS"}
    done = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True,
                          timeout=120, env=environment)
    assert done.returncode == 0, done.stderr[-2000:]
    connected, address = done.stdout.split()[-2:]
    assert connected == "True" and address != "192.0.2.1:6379"
