"""Suite-wide fixtures. One Ray instance serves every test that needs Ray. Tests that run on each
database backend take `database_url`: a SQLite file, then a fresh PostgreSQL schema.

Tests come in two tiers. The `unit` tier (`make unit`, `pytest -m unit`) runs no Ray, no compiled
step, no browser and no other process; every test is in it unless it is marked `slow`, which
this file does for the tests that use Ray or the browser. A unit test that starts a process
fails, saying so, and is marked `slow` by hand.

PostgreSQL tests use a database created for this test run (`arboids_test_<random>`, dropped at
the end) and a fresh schema per test. Without a reachable server they are skipped, except in CI
(`CI=true`), where they fail: CI must exercise both backends.
"""

import os
import subprocess
import uuid

import psycopg
import pytest
from arboids.league.services import leagues
from psycopg import sql

ADMIN_URL = os.environ.get("ARBOIDS_TEST_PG", "postgresql://postgres@127.0.0.1:5432/test")
SLOW_FIXTURES = {"ray_local", "browser"}  # Ray (and the compiled SAC step, which needs it), Chromium


def pytest_collection_modifyitems(items):
    for item in items:
        if SLOW_FIXTURES & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.slow)
        if item.get_closest_marker("slow") is None:
            item.add_marker(pytest.mark.unit)


@pytest.fixture(autouse=True)
def _unit_tests_start_no_process(request, monkeypatch):
    """Keeps the unit tier fast and honest: run as the tier (`-m unit`), a process started from
    one of its tests fails it."""
    if "unit" in request.config.option.markexpr and request.node.get_closest_marker("unit"):
        def refuse(*args, **kwargs):
            raise RuntimeError(f"{request.node.nodeid} starts a process ({args[0] if args else kwargs}): "
                               "mark it @pytest.mark.slow")

        monkeypatch.setattr(subprocess, "Popen", refuse)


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


@pytest.fixture(scope="session")
def pg_database():
    """Name of a database created for this run, or a skip/fail when PostgreSQL is missing."""
    try:
        admin = psycopg.connect(ADMIN_URL, autocommit=True, connect_timeout=3)
    except psycopg.OperationalError as error:
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail(f"CI=true but PostgreSQL at {ADMIN_URL} is unreachable: {error}")
        pytest.skip(f"PostgreSQL unreachable at {ADMIN_URL}: {error}")
    name = f"arboids_test_{uuid.uuid4().hex[:12]}"
    admin.execute(sql.SQL("CREATE DATABASE {}").format(sql.Identifier(name)))
    try:
        yield name
    finally:
        leagues.close_databases()
        admin.execute(sql.SQL("DROP DATABASE IF EXISTS {} WITH (FORCE)").format(
            sql.Identifier(name)))
        admin.close()


@pytest.fixture
def pg_url(pg_database) -> str:
    """A fresh schema in the run's database; the URL puts it first on the search path."""
    schema = f"t_{uuid.uuid4().hex[:12]}"
    base = psycopg.conninfo.conninfo_to_dict(ADMIN_URL)
    with psycopg.connect(**{**base, "dbname": pg_database}, autocommit=True) as connection:
        connection.execute(sql.SQL("CREATE SCHEMA {}").format(sql.Identifier(schema)))
    user = base.get("user", "postgres")
    host, port = base.get("host", "127.0.0.1"), base.get("port", "5432")
    return f"postgresql://{user}@{host}:{port}/{pg_database}?options=-csearch_path%3D{schema}"


@pytest.fixture(params=["sqlite", "postgresql"])
def database_url(request, tmp_path) -> str:
    if request.param == "sqlite":
        yield f"sqlite:///{tmp_path / 'league.db'}"
    else:
        yield request.getfixturevalue("pg_url")
    leagues.close_databases()
