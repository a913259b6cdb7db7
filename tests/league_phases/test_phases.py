"""The league manager on tiny budgets: alternation, snapshots, crash and resume."""

import dataclasses
import hashlib
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
import torch
from arboids.envs import EnvConfig, core
from arboids.league import curves, phases
from arboids.league.errors import LeagueError, NotFound
from arboids.league.services import leagues, pool
from arboids.policies.controllers import controller_for
from arboids.policies.snapshot import load_module
from tiny_league import tiny_config


def digest(directory: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(directory.iterdir())}


@pytest.fixture(scope="module")
def two_phase_league(ray_local, tmp_path_factory):
    """Defender phase, then attacker phase; the state between them is kept for the tests."""
    root = tmp_path_factory.mktemp("leagues")
    league = leagues.create_league(tiny_config(root, "alt", [
        {"side": "defender", "env_steps": 1000}, {"side": "attacker", "env_steps": 1000}]))
    first = leagues.next_phase(league)
    phases.run_phase(league, first)
    after_defender = {m.name: digest(league.path_of(m)) for m in pool.pool(league) if m.path}
    pointer = phases.Pointer.read(league, "defender")
    phases.run_phase(league, leagues.next_phase(league))
    return league, after_defender, pointer


def test_phases_alternate_and_snapshot_each_side(two_phase_league):
    league, _, _ = two_phase_league
    members = {m.name: m for m in pool.pool(league)}
    assert {"boids", "apf", "defender-p0-1000", "attacker-p1-1000"} <= set(members)
    assert members["defender-p0-1000"].side == "defender" and members["defender-p0-1000"].phase == 0
    assert members["attacker-p1-1000"].kind == "attacker_sac" and members["attacker-p1-1000"].phase == 1
    assert leagues.next_phase(league) is None
    assert [p.status for p in leagues.status(league).phases] == ["completed", "completed"]


def test_only_the_training_side_changes(two_phase_league):
    league, after_defender, pointer = two_phase_league
    # The frozen defender's files and its learner checkpoint are untouched by the attacker phase.
    for name, files in after_defender.items():
        assert digest(league.path_of(pool.get_member(league, name))) == files
    assert phases.Pointer.read(league, "defender") == pointer
    # The attacker learned: its weights moved away from a fresh module's initialisation.
    from arboids.policies.kinds import module_spec

    trained = torch.load(league.path_of(pool.get_member(league, "attacker-p1-1000")) / "module.pt",
                         weights_only=True)
    torch.manual_seed(0)
    fresh = module_spec("attacker_sac", {"hidden": 16}, 2).build().state_dict()
    shared = [k for k in trained if k in fresh and trained[k].shape == fresh[k].shape and "pi" in k]
    assert shared and any(not torch.equal(trained[k], fresh[k]) for k in shared)


def test_snapshot_reloads_to_identical_actions(two_phase_league):
    league, _, _ = two_phase_league
    member = pool.get_member(league, "defender-p0-1000")
    cfg = EnvConfig(n_defenders=2)
    _, obs = core.reset(cfg, np.random.default_rng(3), 16)
    first = controller_for(member.kind, league.path_of(member))(obs.defender)
    again = controller_for(member.kind, league.path_of(member))(obs.defender)
    np.testing.assert_array_equal(first, again)
    assert first.shape == (16, 2, 2) and np.abs(first).max() <= 1.0
    assert not np.allclose(first, obs.defender[..., 12:14])  # not just the Boids action


def test_every_snapshot_is_evaluated_on_fixed_seeds(two_phase_league, tmp_path):
    league, _, _ = two_phase_league
    rows = curves.read_rows(league.directory / curves.EVALUATIONS_FILE)
    assert list(rows[0]) == curves.EVALUATION_COLUMNS
    # One row per snapshot and opponent: the other side's scripted policy, then its newest
    # frozen member (none yet for the first defender, whose attacker pool is APF alone).
    assert [(r["member"], r["against"], r["opponent"], r["league_steps"]) for r in rows] == [
        ("defender-p0-1000", "scripted", "apf", "1000"),
        ("attacker-p1-1000", "scripted", "boids", "2000"),
        ("attacker-p1-1000", "frozen", "defender-p0-1000", "2000")]
    for row in rows:
        assert int(row["episodes"]) == 16 == sum(int(row[name]) for name in curves.OUTCOMES)
        # The same seeds again, with the snapshot reloaded from its files: the same numbers.
        member = pool.get_member(league, row["member"])
        module = load_module(league.path_of(member), member.side)
        again = curves.evaluate_learner(league, module, member.side,
                                        pool.player(league, pool.get_member(league, row["opponent"])))
        assert again.success_rate == float(row["defender_success"])
        assert [getattr(again, name) for name in curves.OUTCOMES] == \
            [int(row[name]) for name in curves.OUTCOMES]
        # Redoing the step (a resume after a crash) adds no row.
        assert curves.record_snapshot_evaluations(league, module, member.side, member.phase,
                                                  member.env_steps, member.name) == []
    assert curves.plot_progress(league, tmp_path / "phases.png").stat().st_size > 0


def test_the_plot_follows_the_resumed_job_where_work_was_done_twice():
    rows = [{"phase": phase, "phase_steps": steps} for phase, steps in
            [("0", 200), ("0", 400), ("0", 600), ("0", 400), ("0", 600), ("1", 200), ("1", 200)]]
    kept = curves.latest_attempts(rows)
    assert [(r["phase"], r["phase_steps"]) for r in kept] == [("0", 200), ("0", 400), ("0", 600),
                                                              ("1", 200)]
    assert kept[1] is rows[3] and kept[3] is rows[6]


KILLED_JOB = textwrap.dedent("""
    import sys, ray
    sys.path.insert(0, {here!r})
    from tiny_league import tiny_config
    from arboids.league import phases
    from arboids.league.services import leagues
    ray.init(address="local", num_cpus=1, include_dashboard=False, log_to_driver=False)
    league = leagues.create_league(tiny_config({root!r}, "crash", {phases!r}))
    phases.run_league(league)
""")


def test_kill_during_a_phase_then_resume_loses_nothing(ray_local, tmp_path):
    plan = [{"side": "defender", "env_steps": 3000, "snapshot_every": 1000},
            {"side": "attacker", "env_steps": 1000}]
    script = KILLED_JOB.format(here=str(Path(__file__).parent), root=str(tmp_path), phases=plan)
    job = subprocess.Popen([sys.executable, "-c", script], start_new_session=True,
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    league = None
    try:
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline and job.poll() is None:
            time.sleep(1)
            if league is None and (tmp_path / "crash" / "league.yaml").is_file():
                try:
                    league = leagues.open_league(tmp_path, "crash")
                except NotFound:  # the config is written before the league's rows
                    continue
            if league is not None and any(m.name == "defender-p0-1000" for m in pool.pool(league)):
                break
        assert job.poll() is None, "the job ended before it could be killed"
    finally:
        os.killpg(job.pid, signal.SIGKILL)  # the job and everything it started
        job.wait()
    before = {m.name: (m.id, digest(league.path_of(m))) for m in pool.pool(league) if m.path}
    assert "defender-p0-1000" in before and "defender-p0-3000" not in before

    phases.run_league(leagues.open_league(tmp_path, "crash"))

    league = leagues.open_league(tmp_path, "crash")
    after = {m.name: m for m in pool.pool(league)}
    for name, (row_id, files) in before.items():
        assert after[name].id == row_id and digest(league.path_of(after[name])) == files
    assert {"defender-p0-2000", "defender-p0-3000", "attacker-p1-1000"} <= set(after)
    assert all(p.status == "completed" for p in leagues.status(league).phases)
    assert not [p for p in (tmp_path / "crash" / "snapshots").iterdir() if p.name.startswith(".")]
    # Every snapshot evaluated once against each of its opponents, whatever the kill interrupted.
    evaluated = [(r["member"], r["opponent"])
                 for r in curves.read_rows(tmp_path / "crash" / curves.EVALUATIONS_FILE)]
    assert sorted(evaluated) == sorted([
        ("defender-p0-1000", "apf"), ("defender-p0-2000", "apf"), ("defender-p0-3000", "apf"),
        ("attacker-p1-1000", "boids"), ("attacker-p1-1000", "defender-p0-3000")])

    # Resuming a finished league only reports: ratings per role and where the plots are.
    from typer.testing import CliRunner

    from arboids.cli import app

    result = CliRunner().invoke(app, ["league", "resume", "--root", str(tmp_path), "--league", "crash"])
    assert result.exit_code == 0, result.output
    assert "defenders" in result.output and "attackers" in result.output
    assert "defender-p0-3000" in result.output and "Nash value" in result.output
    assert (tmp_path / "crash" / "matrix.png").stat().st_size > 0
    assert (tmp_path / "crash" / "phases.png").stat().st_size > 0


def test_a_moved_or_copied_league_resumes_from_its_own_files(ray_local, tmp_path):
    import shutil

    plan = [{"side": "defender", "env_steps": 400}, {"side": "attacker", "env_steps": 400},
            {"side": "defender", "env_steps": 400}]
    league = leagues.create_league(tiny_config(tmp_path / "here", "roam", plan))
    phases.run_phase(league, leagues.next_phase(league))
    pointer = phases.Pointer.read(league, "defender")
    assert not Path(pointer.checkpoint).is_absolute()
    original_checkpoint = pointer.checkpoint_path(league)

    shutil.copytree(tmp_path / "here", tmp_path / "copy")
    copy = leagues.open_league(tmp_path / "copy", "roam")
    phases.run_league(copy)
    assert original_checkpoint.is_dir()  # the copy neither read nor deleted the original's files
    assert phases.Pointer.read(copy, "defender").checkpoint_path(copy).is_relative_to(tmp_path / "copy")

    shutil.move(tmp_path / "here", tmp_path / "moved")
    moved = leagues.open_league(tmp_path / "moved", "roam")
    phases.run_league(moved)
    for done in (copy, moved):
        assert all(p.status == "completed" for p in leagues.status(done).phases)
        assert "defender-p2-400" in {m.name for m in pool.pool(done)}


def test_a_pointer_outside_the_league_is_refused(ray_local, tmp_path):
    league = leagues.create_league(tiny_config(tmp_path, "fenced", [{"side": "defender", "env_steps": 10}]))
    for outside in ("../elsewhere", str(tmp_path), "/etc"):
        with pytest.raises(LeagueError, match="outside"):
            phases.Pointer(outside, 0, 0, "x", {}).checkpoint_path(league)


def _drawn(league, side, defender_sampling):
    """(sampler mode, {opponent: probability}) of `side`'s learner under `defender_sampling`."""
    config = league.config.model_copy(update={"defender_sampling": league.config.sampling.model_copy(
        update=defender_sampling)})
    handle = dataclasses.replace(league, config=config)
    algo = phases.build_phase_algorithm(handle, side, phases.opponents_of(handle, side),
                                        seed_offset=0)
    try:
        opponents = algo.env_runner.opponents
        return opponents.sampler.mode, {name: row["probability"]
                                        for name, row in opponents.summary().items()}
    finally:
        algo.stop()


def test_a_mixture_defender_plays_the_whole_attacker_pool_and_the_attacker_keeps_pfsp(
        two_phase_league):
    league, _, _ = two_phase_league
    attackers = [m.name for m in pool.pool(league, "attacker")]
    assert attackers[0] == "apf" and len(attackers) == 2  # APF and the attacker phase's snapshot
    mixture = {"mode": "mixture", "scripted_weight": 0.25}
    assert _drawn(league, "defender", mixture) == ("ensemble", {"apf": 0.25, attackers[1]: 0.75})
    # `sampling` still holds for the attacker learner
    assert _drawn(league, "attacker", mixture)[0] == "pfsp"


def test_a_pfsp_share_keeps_its_member_and_pfsp_splits_the_rest(two_phase_league):
    league, _, _ = two_phase_league
    attackers = [m.name for m in pool.pool(league, "attacker")]
    mode, probabilities = _drawn(league, "defender", {"mode": "pfsp", "shares": {"apf": 0.4}})
    # The one member without a share takes all that PFSP has to give.
    assert (mode, probabilities) == ("pfsp", {"apf": 0.4, attackers[1]: 0.6})


def test_the_curriculum_runs_across_a_learners_phases(ray_local, tmp_path):
    plan = [{"side": "defender", "env_steps": 1000}, {"side": "attacker", "env_steps": 500},
            {"side": "defender", "env_steps": 1000}]
    config = tiny_config(tmp_path, "school", plan).model_copy(deep=True)
    training = config.training.model_copy(update={"curriculum": config.training.curriculum.model_copy(
        update={"enabled": True})})
    league = leagues.create_league(config.model_copy(update={"training": training}))
    assert league.config.learner_steps("defender") == 2000
    algo = phases.build_phase_algorithm(league, "defender", phases.opponents_of(league, "defender"),
                                        seed_offset=0)
    try:
        algo.env_steps = 1000  # where the defender's second phase starts
        # Stage 2 of 4 over its 2,000 steps; a per-phase budget (the old bug) gave the last stage.
        assert algo.agility_range() == (2.0, 3.0)
    finally:
        algo.stop()


def test_progress_is_recorded_when_every_iteration_ends_in_a_snapshot(ray_local, tmp_path, monkeypatch):
    # The tiny league's iteration is 200 env steps (8 episodes x 25 steps), as is snapshot_every.
    league = leagues.create_league(tiny_config(tmp_path, "steady", [
        {"side": "defender", "env_steps": 600, "snapshot_every": 200}]))
    recorded = []
    real = leagues.record_phase_progress

    def record(league_, index, env_steps):
        recorded.append(env_steps)
        return real(league_, index, env_steps)

    monkeypatch.setattr(leagues, "record_phase_progress", record)
    phases.run_phase(league, leagues.next_phase(league))
    assert {"defender-p0-200", "defender-p0-400", "defender-p0-600"} <= {m.name for m in pool.pool(league)}
    assert recorded[1:] == [200, 400]  # after each mid-phase snapshot; the last one completes it
    assert leagues.status(league).phases[0].status == "completed"


def test_phases_that_are_not_whole_iterations_are_refused_before_any_work(tmp_path):
    from arboids.league.config import LeagueConfig

    league = leagues.create_league(LeagueConfig(
        name="ragged", root=tmp_path, phases=[{"side": "defender", "env_steps": 600,
                                                "snapshot_every": 300}]))
    with pytest.raises(LeagueError) as refused:
        phases.run_league(league)
    message = str(refused.value)
    assert "phases.0.env_steps=600" in message and "phases.0.snapshot_every=300" in message
    assert "multiple of 1024" in message  # 1000 rounded up to whole samples of 64 episodes
    assert [p.status for p in leagues.status(league).phases] == ["pending"]
    assert not (league.directory / curves.EVALUATIONS_FILE).exists()
