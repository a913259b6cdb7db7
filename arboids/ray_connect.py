"""Which Ray a command talks to: the cluster at RAY_ADDRESS, else a new local instance.

`ray.init()` with no address would also join "the latest cluster started on this machine", as
recorded under /tmp/ray. A cluster that has since died (a killed test's, a stopped `ray start`)
leaves that record behind, and every later call then waits on its dead address. So a command
without RAY_ADDRESS always starts its own instance, with no dashboard. (Ray itself decides the
address its nodes listen on: it maps 127.0.0.1 to the machine's address on purpose, and
protects its ports with its own token, on by default since Ray 2.60.)
"""

from __future__ import annotations

import os

import ray


def connect_ray(**local_options) -> None:
    """Connect this process to Ray once; `local_options` go to a new local instance only."""
    if ray.is_initialized():
        return
    if os.environ.get("RAY_ADDRESS"):
        ray.init(log_to_driver=local_options.get("log_to_driver", True))
        return
    ray.init(address="local", include_dashboard=False, **local_options)
