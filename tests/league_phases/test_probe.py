"""Exploitability probes: several seeds, checkpoints along the way, the strongest one reported."""

import json

import pytest
import torch
from arboids.league import phases, probe
from arboids.league.errors import LeagueError
from arboids.league.services import leagues, pool
from arboids.policies.snapshot import load_module, read_meta
from tiny_league import tiny_config

from arboids.stats import OutcomeCounts


def counts(breach: int, capture: int, episodes: int = 10) -> OutcomeCounts:
    return OutcomeCounts(episodes=episodes, breach=breach, collision=0, capture=capture, passed=0,
                         timeout=episodes - breach - capture)


def checkpoint(seed: int, steps: int, breach: int) -> probe.ProbeCheckpoint:
    return probe.ProbeCheckpoint(seed, steps, f"probes/d-100/s{seed}-{steps}", counts(breach, 2))


@pytest.mark.unit
def test_the_report_names_the_strongest_checkpoint_not_the_last():
    report = probe.ExploitReport("d", 100, 2, None, counts(0, 9), (
        checkpoint(0, 50, 6), checkpoint(0, 100, 1), checkpoint(1, 50, 3), checkpoint(1, 100, 6)))
    assert (report.best.seed, report.best.env_steps) == (0, 50)  # the earliest of a tie
    assert report.exploitability == 0.6
    assert report.drop == pytest.approx(1.0 - 0.4)
    assert "seed 0 at 50" in report.summary() and "60.0%" in report.summary()
    assert [c["attacker_success"] for c in report.as_dict()["checkpoints"]] == [0.6, 0.1, 0.3, 0.6]


@pytest.fixture(scope="module")
def probed(ray_local, tmp_path_factory):
    root = tmp_path_factory.mktemp("leagues")
    league = leagues.create_league(tiny_config(root, "probed", [
        {"side": "attacker", "env_steps": 200}], attacker_sac={"initial_alpha": 0.5}))
    phases.run_phase(league, leagues.next_phase(league))  # a learned attacker to start from
    members = [m.name for m in pool.pool(league)]
    return league, members, probe.run_exploit(league, "boids", steps=400, seeds=2, every=200)


def test_each_seed_is_evaluated_at_every_checkpoint(probed):
    league, _, report = probed
    assert [(c.seed, c.env_steps) for c in report.checkpoints] == [(0, 200), (0, 400),
                                                                   (1, 200), (1, 400)]
    episodes = league.config.evaluation.snapshot_episodes
    assert all(c.counts.episodes == episodes for c in report.checkpoints)
    assert report.against_apf.episodes == episodes


def test_every_checkpoint_is_a_loadable_snapshot_inside_the_league(probed):
    league, _, report = probed
    for c in report.checkpoints:
        assert not c.snapshot.startswith("/")  # no server path in the report
        meta = read_meta(league.directory / c.snapshot)
        assert (meta["probe_of"], meta["env_steps"]) == ("boids", c.env_steps)
    last = [load_module(league.directory / c.snapshot, "attacker").state_dict()
            for c in report.checkpoints if c.env_steps == 400]
    assert any(not torch.equal(a, b) for a, b in zip(last[0].values(), last[1].values()))


def test_the_report_is_kept_and_the_probes_stay_out_of_the_pool(probed):
    league, members, report = probed
    saved = json.loads((league.directory / probe.PROBES_DIR / "boids-400" / probe.REPORT_FILE)
                       .read_text())
    assert saved == json.loads(json.dumps(report.as_dict()))
    assert saved["exploitability"] == max(c.attacker_success for c in report.checkpoints)
    assert [m.name for m in pool.pool(league)] == members


def test_a_probe_can_start_from_a_learned_attacker_of_the_pool(probed):
    league, _, scratch = probed
    report = probe.run_exploit(league, "boids", steps=200, start="attacker-p0-200")
    # The start itself is checkpoint 0, then the fine-tuned probe.
    start, checkpoint = report.checkpoints
    assert (start.env_steps, checkpoint.env_steps) == (0, 200)
    assert report.start == "attacker-p0-200" and "-from-attacker-p0-200/" in checkpoint.snapshot
    origin = load_module(league.path_of(pool.get_member(league, "attacker-p0-200")),
                         "attacker").state_dict()

    def distance(snapshot: str) -> float:  # the largest weight change from the start
        state = load_module(league.directory / snapshot, "attacker").state_dict()
        return max(float((state[key] - origin[key]).abs().max()) for key in origin)

    # After the same 200 env steps (a few updates), the started probe is its start moved by a
    # few learning rates; a probe from scratch is another network altogether.
    from_scratch = next(c for c in scratch.checkpoints if (c.seed, c.env_steps) == (0, 200))
    assert distance(start.snapshot) == 0.0
    assert distance(checkpoint.snapshot) < 0.01 < 0.1 < distance(from_scratch.snapshot)
    for scripted_or_defender in ("apf", "boids"):
        with pytest.raises(LeagueError, match="not a learned attacker"):
            probe.run_exploit(league, "boids", steps=200, start=scripted_or_defender)


def test_a_started_probe_fine_tunes_with_the_fine_tuning_learners_settings(probed, monkeypatch):
    # From scratch a probe learns as `attacker_sac` says (a fresh learner); from a start it takes
    # `training.sac`'s temperature and warm-up, which keep the route it starts with.
    league, _, _ = probed
    alphas = []

    def spy(*args, **kwargs):
        algo = phases.build_phase_algorithm(*args, **kwargs)
        sac = algo.config.arboids_train_config["training"]["sac"]
        alphas.append((sac["initial_alpha"], sac["warmup_actions"]))
        return algo

    monkeypatch.setattr(probe, "build_phase_algorithm", spy)
    probe.run_exploit(league, "boids", steps=200)
    probe.run_exploit(league, "boids", steps=200, start="attacker-p0-200")
    tuning = league.config.training.sac
    assert tuning.initial_alpha != 0.5
    assert alphas == [(0.5, league.config.training_for("attacker").sac.warmup_actions),
                      (tuning.initial_alpha, tuning.warmup_actions)]
