"""Database fixtures: every storage test runs on SQLite and on PostgreSQL.

PostgreSQL tests use a database created for this test run (`arboids_test_<random>`, dropped at
the end) and a fresh schema per test. Without a reachable server they are skipped, except in CI
(`CI=true`), where they fail: CI must exercise both backends.
"""

from __future__ import annotations

import os
import uuid

import psycopg
import pytest
from arboids.league.services import leagues
from psycopg import sql

ADMIN_URL = os.environ.get("ARBOIDS_TEST_PG", "postgresql://postgres@127.0.0.1:5432/test")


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


def _pg_schema_url(database: str) -> str:
    """A fresh schema in the run's database; the URL puts it first on the search path."""
    schema = f"t_{uuid.uuid4().hex[:12]}"
    base = psycopg.conninfo.conninfo_to_dict(ADMIN_URL)
    with psycopg.connect(**{**base, "dbname": database}, autocommit=True) as connection:
        connection.execute(sql.SQL("CREATE SCHEMA {}").format(sql.Identifier(schema)))
    user = base.get("user", "postgres")
    host, port = base.get("host", "127.0.0.1"), base.get("port", "5432")
    return f"postgresql://{user}@{host}:{port}/{database}?options=-csearch_path%3D{schema}"


@pytest.fixture(params=["sqlite", "postgresql"])
def database_url(request, tmp_path) -> str:
    if request.param == "sqlite":
        yield f"sqlite:///{tmp_path / 'league.db'}"
    else:
        yield _pg_schema_url(request.getfixturevalue("pg_database"))
    leagues.close_databases()
