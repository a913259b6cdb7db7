"""Migrations: an empty database upgrades to the schema the models describe."""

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
