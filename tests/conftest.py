"""Suite-wide fixtures. One Ray instance serves every test that needs Ray. Tests that run on each
database backend take `database_url`: a SQLite file, then a fresh PostgreSQL schema.

Tests come in two tiers. The `unit` tier (`make unit`, `pytest -m unit`) runs no Ray, no compiled
step, no browser and no other process; every test is in it unless it is marked `slow`, which
this file does for the tests that use Ray or the browser. A unit test that starts a process
fails, saying so, and is marked `slow` by hand, as is one that needs long rollouts.

A new SQLite league database starts as a copy of one migrated once per run (`_migrated_sqlite`).
Alembic's SQLite migrations rebuild tables; run again for every test, they took about 40% of the
API and CLI tests' time. The copy is what they produce, and a real `upgrade` still checks its
revision. tests/storage/test_migrations.py and every PostgreSQL test still migrate from empty.

PostgreSQL tests use a database created for this test run (`arboids_test_<random>`, dropped at
the end) and a fresh schema per test. Without a reachable server they are skipped, except in CI
(`CI=true`), where they fail: CI must exercise both backends.
"""

import multiprocessing.process
import os
import shutil
import signal
import subprocess
import sys
import uuid
from pathlib import Path

import psycopg
import pytest
from arboids.league.services import leagues
from arboids.league.storage import db
from psycopg import sql

ADMIN_URL = os.environ.get("ARBOIDS_TEST_PG", "postgresql://postgres@127.0.0.1:5432/test")
SLOW_FIXTURES = {"ray_local", "browser"}  # Ray (and the compiled SAC step, which needs it), Chromium


def pytest_collection_modifyitems(items):
    for item in items:
        if SLOW_FIXTURES & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.slow)
        if item.get_closest_marker("slow") is None:
            item.add_marker(pytest.mark.unit)


@pytest.hookimpl(tryfirst=True)
def pytest_runtest_setup(item):
    """One torch thread in the test process, as a training process has by default
    (`runners.torch_threads`): on the shared 2-core box a second thread spins against the other
    work there and made a behaviour clone 10-40x slower (docs/benchmarks.md)."""
    torch = sys.modules.get("torch")  # not imported here: a test that never needs torch skips it
    if torch is not None and torch.get_num_threads() != 1:
        torch.set_num_threads(1)


@pytest.fixture(autouse=True)
def _unit_tests_start_no_process(request, monkeypatch):
    """Keeps the unit tier fast and honest: run as the tier (`-m unit`), a process started from
    one of its tests fails it."""
    if "unit" in request.config.option.markexpr and request.node.get_closest_marker("unit"):
        def refuse(what):
            raise RuntimeError(f"{request.node.nodeid} starts a process ({what}): "
                               "mark it @pytest.mark.slow")

        def refused_popen(self, *args, **kwargs):
            self._child_created = False  # what Popen.__del__ reads of a Popen that never started
            refuse(args[0] if args else kwargs)

        # Methods, not the classes: a module imported during the test may subclass Popen (Ray does).
        monkeypatch.setattr(subprocess.Popen, "__init__", refused_popen)
        monkeypatch.setattr(multiprocessing.process.BaseProcess, "start", refuse)


@pytest.fixture(scope="session")
def _sqlite_template(tmp_path_factory) -> Path:
    """A SQLite league database migrated from empty to the latest revision, once per run."""
    path = tmp_path_factory.mktemp("template") / "league.db"
    engine = db.create_league_engine(f"sqlite:///{path}")
    db.upgrade(engine)
    engine.dispose()  # the last connection's close folds the WAL into the file
    return path


@pytest.fixture(autouse=True)
def _migrated_sqlite(request, monkeypatch):
    """A database file that does not exist yet begins as the template's copy; `upgrade` then
    runs as ever and finds it at the latest revision. Not for the migration tests."""
    if request.node.path.name == "test_migrations.py":
        return
    template = request.getfixturevalue("_sqlite_template")
    real_upgrade = db.upgrade

    def upgrade(engine, revision="head"):
        url = engine.url
        if (revision == "head" and url.get_backend_name() == "sqlite" and not url.query
                and url.database not in (None, "", ":memory:")):
            # Under the migration lock, as a migrator would: a second opener waits for the copy.
            with db._sqlite_migration_lock(url):
                target = Path(url.database)
                if not target.exists() or target.stat().st_size == 0:
                    staging = target.with_name(f".{target.name}.{uuid.uuid4().hex}")
                    shutil.copyfile(template, staging)
                    os.replace(staging, target)
        real_upgrade(engine, revision)

    monkeypatch.setattr(db, "upgrade", upgrade)


@pytest.fixture(scope="session")
def ray_local(request):
    """A local Ray instance shared by the whole test session (2 CPUs, no dashboard). With a
    compiled test ahead, it also starts warming the compile cache (`compile_cache`)."""
    import ray

    from arboids.ray_connect import connect_ray

    connect_ray(num_cpus=2, log_to_driver=False, runtime_env={"env_vars": {"PYTHONWARNINGS": "ignore"}})
    warming = request.config.stash[WARMING_PROCESS] = _warm_compile_cache(ray, request.session.items)
    yield ray
    if warming is not None and warming.poll() is None:
        os.killpg(warming.pid, signal.SIGKILL)  # the warming pytest and its compilers
        warming.wait()
    # Shut down once, at the end of the session.
    ray.shutdown()


COMPILED_TESTS = ("test_resume_is_exact[compiled]", "test_the_sac_step_takes_sacs_plain_steps[compiled",
                  "test_compiled_constants.py")
WARMING = "ARBOIDS_TEST_WARMING"  # set in the process that warms the cache, so it warms nothing
WARMING_PROCESS = pytest.StashKey()


def _warm_compile_cache(ray, items) -> subprocess.Popen | None:
    """Every compiled test builds one graph (`tiny(compiled=True)`), and its first compile, on
    an empty inductor cache, is about 150 s of g++ on this box. So one compiled case runs in a
    second pytest process as soon as the session's Ray is up, on the same Ray instance and into
    the same cache, while the other tests run: a compiled test then loads the graph from the
    cache (`compile_cache` waits for it). If the warming fails, the test compiles for itself."""
    if os.environ.get(WARMING) or not any(any(name in item.nodeid for name in COMPILED_TESTS)
                                          for item in items):
        return None
    case = Path(__file__).parent / "training" / "test_algorithm.py"
    env = {**os.environ, WARMING: "1", "RAY_ADDRESS": ray.get_runtime_context().gcs_address}
    return subprocess.Popen(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-o", "addopts=",
         f"{case}::test_the_sac_step_takes_sacs_plain_steps[compiled-0.5]"],
        env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)


@pytest.fixture(scope="session")
def compile_cache(request, ray_local):
    """Waits for the compile cache's warming (`_warm_compile_cache`), if it runs."""
    warming = request.config.stash[WARMING_PROCESS]
    if warming is not None:
        try:
            warming.wait(timeout=900)
        except subprocess.TimeoutExpired:
            os.killpg(warming.pid, signal.SIGKILL)
            warming.wait()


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
