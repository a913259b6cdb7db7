"""Suite-wide fixtures. One Ray instance serves every test that needs Ray."""

import os

import pytest


@pytest.fixture(scope="session")
def ray_local():
    """A local Ray instance shared by the whole test session (2 CPUs, no dashboard)."""
    import ray

    from arboids.ray_connect import connect_ray

    connect_ray(num_cpus=2, log_to_driver=False, runtime_env={"env_vars": {"PYTHONWARNINGS": "ignore"}})
    yield ray
    # Shut down once, at the end of the session.
    ray.shutdown()


@pytest.fixture
def in_ci() -> bool:
    return os.environ.get("CI", "").lower() == "true"
