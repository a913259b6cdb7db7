"""Repository functions on both backends: constraints, scoping per league, idempotent rounds."""

from __future__ import annotations

import pytest
from arboids.league.storage import open_database, repository
from sqlalchemy.exc import IntegrityError

from arboids.stats import OutcomeCounts


@pytest.fixture
def sessions(database_url):
    factory = open_database(database_url)
    yield factory
    factory.kw["bind"].dispose()


@pytest.fixture
def league_id(sessions) -> int:
    with sessions.begin() as session:
        return repository.create_league(session=session, name="alpha", config_hash="h").id


def _member(sessions, league_id, name, side="attacker", **fields):
    with sessions.begin() as session:
        return repository.add_member(session=session, league_id=league_id, name=name, side=side,
                                     kind=fields.pop("kind", "apf"), **fields)


def _counts(capture=0, breach=0, collision=0, timeout=0, passed=0) -> OutcomeCounts:
    return OutcomeCounts(episodes=capture + breach + collision + timeout + passed, breach=breach,
                         collision=collision, capture=capture, passed=passed, timeout=timeout)


def test_member_names_are_unique_within_a_league_only(sessions, league_id):
    _member(sessions, league_id, "apf")
    with pytest.raises(IntegrityError), sessions.begin() as session:
        repository.add_member(session=session, league_id=league_id, name="apf",
                              side="attacker", kind="apf")
    with sessions.begin() as session:
        other = repository.create_league(session=session, name="beta", config_hash="h")
        repository.add_member(session=session, league_id=other.id, name="apf",
                              side="attacker", kind="apf")
    with sessions() as session:
        assert [m.name for m in repository.list_members(session=session,
                                                        league_id=league_id)] == ["apf"]


def test_a_member_side_outside_defender_attacker_is_refused(sessions, league_id):
    with pytest.raises(IntegrityError):
        _member(sessions, league_id, "ref", side="referee")


def test_latest_snapshot_skips_scripted_and_imported_members(sessions, league_id):
    first = _member(sessions, league_id, "d-p0-s100", side="defender", kind="arboids", phase=0,
                    env_steps=100)
    _member(sessions, league_id, "d-p0-s200", side="defender", kind="arboids", phase=0,
            env_steps=200, parent_id=first.id)
    _member(sessions, league_id, "imported", side="defender", kind="arboids")
    _member(sessions, league_id, "boids", side="defender", kind="boids")
    with sessions() as session:
        latest = repository.latest_snapshot(session=session, league_id=league_id,
                                            side="defender")
        assert (latest.name, latest.parent_id) == ("d-p0-s200", first.id)
        assert repository.latest_snapshot(session=session, league_id=league_id,
                                          side="attacker") is None


def test_phases_are_created_once_and_stamped_as_they_move(sessions, league_id):
    plan = [("defender", 100), ("attacker", 50)]
    with sessions.begin() as session:
        repository.ensure_phases(session=session, league_id=league_id, plan=plan)
        phases = repository.ensure_phases(session=session, league_id=league_id, plan=plan)
        assert [(p.index, p.side, p.status) for p in phases] == [
            (0, "defender", "pending"), (1, "attacker", "pending")]
        running = repository.update_phase(session=session, phase=phases[0], status="running",
                                          env_steps=40)
        assert running.started_at is not None and running.finished_at is None
        done = repository.update_phase(session=session, phase=phases[0], status="completed",
                                       env_steps=100)
        assert done.finished_at >= done.started_at


def test_a_round_is_stored_once_and_cells_sum_their_rounds(sessions, league_id):
    defender = _member(sessions, league_id, "boids", side="defender", kind="boids")
    attacker = _member(sessions, league_id, "apf")
    with sessions.begin() as session:
        for seed, counts in [(0, _counts(capture=6, breach=4)), (1, _counts(timeout=3, passed=7))]:
            _, created = repository.record_match(session=session, defender_id=defender.id,
                                                 attacker_id=attacker.id, seed=seed,
                                                 counts=counts)
            assert created
        # Replaying round 0 (a job resumed after a crash) does not count it twice.
        again, created = repository.record_match(session=session, defender_id=defender.id,
                                                 attacker_id=attacker.id, seed=0,
                                                 counts=_counts(breach=10))
        assert not created and again.capture == 6
    with sessions() as session:
        [cell] = repository.matrix_totals(session=session, league_id=league_id)
    assert (cell.matches, cell.episodes, cell.successes) == (2, 20, 9)
    assert (cell.capture, cell.breach, cell.timeout, cell.passed) == (6, 4, 3, 7)
    assert cell.counts.success_rate == pytest.approx(0.45)


def test_matrix_totals_belong_to_their_league(sessions, league_id):
    with sessions.begin() as session:
        other = repository.create_league(session=session, name="beta", config_hash="h").id
    for lid in (league_id, other):
        d = _member(sessions, lid, "boids", side="defender", kind="boids")
        a = _member(sessions, lid, "apf")
        with sessions.begin() as session:
            repository.record_match(session=session, defender_id=d.id, attacker_id=a.id, seed=0,
                                    counts=_counts(capture=lid))
    with sessions() as session:
        [cell] = repository.matrix_totals(session=session, league_id=other)
    assert cell.capture == other


def test_ratings_are_replaced_per_role(sessions, league_id):
    d = _member(sessions, league_id, "boids", side="defender", kind="boids")
    a = _member(sessions, league_id, "apf")
    b = _member(sessions, league_id, "a-p1", kind="attacker_sac", phase=1)
    with sessions.begin() as session:
        repository.replace_ratings(session=session, league_id=league_id, role="defender",
                                   ratings={d.id: (25.0, 8.0)})
        repository.replace_ratings(session=session, league_id=league_id, role="attacker",
                                   ratings={a.id: (20.0, 1.0), b.id: (30.0, 5.0)})
        repository.replace_ratings(session=session, league_id=league_id, role="attacker",
                                   ratings={a.id: (21.0, 1.0), b.id: (22.0, 1.0)})
    with sessions() as session:
        rows = repository.list_ratings(session=session, league_id=league_id)
    assert [(r.role, m.name, r.mu) for r, m in rows] == [
        ("attacker", "a-p1", 22.0), ("attacker", "apf", 21.0), ("defender", "boids", 25.0)]


def test_ensembles_keep_their_weights_and_refuse_non_positive_ones(sessions, league_id):
    a = _member(sessions, league_id, "apf")
    b = _member(sessions, league_id, "a-p1", kind="attacker_sac", phase=1)
    with sessions.begin() as session:
        repository.create_ensemble(session=session, league_id=league_id, name="mix",
                                   weights={a.id: 0.25, b.id: 0.75})
    with sessions() as session:
        mix = repository.get_ensemble(session=session, league_id=league_id, name="mix")
        assert [(e.member_id, e.weight) for e in mix.members] == [(a.id, 0.25), (b.id, 0.75)]
    with pytest.raises(IntegrityError), sessions.begin() as session:
        repository.create_ensemble(session=session, league_id=league_id, name="zero",
                                   weights={a.id: 0.0})


def test_job_progress_is_clamped_and_timestamps_advance(sessions, league_id):
    with sessions.begin() as session:
        job = repository.create_job(session=session, league_id=league_id, kind="matrix",
                                    params={"episodes": 8}, runner="local")
        created = job.updated_at
        assert repository.update_job(session=session, job_id=job.id, only_if=("queued",),
                                     status="running", progress=1.7, message="x" * 2000,
                                     log_tail="y" * 5000, pid=123)
    with sessions() as session:
        stored = repository.get_job(session=session, job_id=job.id)
    assert (stored.status, stored.progress, len(stored.message), stored.pid) == (
        "running", 1.0, 1000, 123)
    assert (stored.params, len(stored.log_tail)) == ({"episodes": 8}, 4000)
    assert stored.updated_at >= created and stored.started_at is not None
    assert stored.finished_at is None
    with pytest.raises(IntegrityError), sessions.begin() as session:
        repository.update_job(session=session, job_id=job.id, only_if=("running",), status="lost")


def test_a_job_write_applies_only_in_the_status_its_writer_expects(sessions, league_id):
    with sessions.begin() as session:
        job = repository.create_job(session=session, league_id=league_id, kind="resume",
                                    params={}, runner="ray")
        assert repository.update_job(session=session, job_id=job.id, only_if=("queued", "running"),
                                     status="cancelled")
        # A worker's late success, or a reader's verdict of death, does not replace the cancel.
        assert not repository.update_job(session=session, job_id=job.id,
                                         only_if=("queued", "running"), status="succeeded")
    with sessions() as session:
        stored = repository.get_job(session=session, job_id=job.id)
    assert (stored.status, stored.runner) == ("cancelled", "ray")
    assert stored.finished_at is not None
