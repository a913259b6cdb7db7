"""Migrations: an empty database upgrades to the schema the models describe."""

import pytest
from alembic.autogenerate import compare_metadata
from alembic.migration import MigrationContext
from alembic.script import ScriptDirectory
from arboids.league.storage import open_database
from arboids.league.storage.db import alembic_config
from arboids.league.storage.models import Base
from sqlalchemy import inspect, text


def test_upgrade_from_empty_creates_every_table_at_head(database_url):
    engine = open_database(database_url).kw["bind"]
    tables = set(inspect(engine).get_table_names())
    assert set(Base.metadata.tables) <= tables
    head = ScriptDirectory.from_config(alembic_config()).get_current_head()
    with engine.connect() as connection:
        assert connection.execute(text("SELECT version_num FROM alembic_version")).scalar() == head
    engine.dispose()


def test_migrated_schema_matches_the_models(database_url):
    engine = open_database(database_url).kw["bind"]
    with engine.connect() as connection:
        context = MigrationContext.configure(connection, opts={"compare_type": True})
        assert compare_metadata(context, Base.metadata) == []
    engine.dispose()


def test_opening_again_keeps_the_data(database_url):
    sessions = open_database(database_url)
    with sessions.begin() as session:
        session.execute(text("INSERT INTO leagues (name, config_hash, created_at) "
                             "VALUES ('kept', 'h', CURRENT_TIMESTAMP)"))
    sessions.kw["bind"].dispose()
    again = open_database(database_url)
    with again() as session:
        assert session.execute(text("SELECT name FROM leagues")).scalars().all() == ["kept"]
    again.kw["bind"].dispose()


def _open(url: str) -> None:
    from arboids.league.storage import open_database

    open_database(url)


@pytest.mark.slow  # four interpreters, started at once
def test_processes_opening_a_new_sqlite_league_at_once_all_succeed(tmp_path):
    # A job creating its league while `league status` opens it: both migrate the same file.
    import multiprocessing

    url = f"sqlite:///{tmp_path / 'league.db'}"
    context = multiprocessing.get_context("spawn")
    workers = [context.Process(target=_open, args=(url,)) for _ in range(4)]
    for worker in workers:
        worker.start()
    for worker in workers:
        worker.join(60)
    assert [worker.exitcode for worker in workers] == [0, 0, 0, 0]


def test_jobs_of_the_first_schema_survive_the_jobs_as_data_upgrade_and_back(database_url):
    from alembic import command
    from arboids.league.storage.db import create_league_engine, upgrade

    engine = create_league_engine(database_url)
    upgrade(engine, "0001")
    with engine.begin() as connection:
        connection.execute(text("INSERT INTO leagues (id, name, config_hash, created_at) "
                                "VALUES (1, 'old', 'h', CURRENT_TIMESTAMP)"))
        connection.execute(text(
            "INSERT INTO jobs (id, league_id, kind, status, progress, message, created_at, "
            "updated_at) VALUES ('a', 1, 'resume', 'failed', 0, '', CURRENT_TIMESTAMP, "
            "CURRENT_TIMESTAMP)"))
    upgrade(engine)
    with engine.begin() as connection:
        row = connection.execute(text("SELECT params, runner, log_tail FROM jobs")).one()
        assert (row.runner, row.log_tail) == ("local", "") and row.params in ({}, "{}")
        connection.execute(text("UPDATE jobs SET status = 'cancelled'"))
    config = alembic_config()
    with engine.begin() as connection:
        config.attributes["connection"] = connection
        command.downgrade(config, "0001")
    with engine.connect() as connection:
        assert connection.execute(text("SELECT status FROM jobs")).scalar() == "failed"
    engine.dispose()
