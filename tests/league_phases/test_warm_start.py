"""Warm starts (`init` in a league config): checked and copied in at creation, applied once."""

import hashlib
import logging
import math
import os
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch
from arboids.envs import EnvConfig, core
from arboids.league import curves, phases, warm_start
from arboids.league.api.schemas import LeagueCreate
from arboids.league.errors import LeagueError
from arboids.league.services import leagues, pool
from arboids.policies.controllers import controller_for
from arboids.policies.kinds import module_spec
from arboids.policies.snapshot import ModuleController, save_snapshot
from pydantic import ValidationError
from tiny_league import TRAINING, tiny_config

MODEL = {"hidden": 16}
N_DEFENDERS = 2


def digest(directory: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(directory.iterdir())}


def trained_looking_module(kind: str, seed: int):
    """A full learner module (critics and targets) whose weights are far from a fresh one's."""
    torch.manual_seed(seed)
    module = module_spec(kind, MODEL, N_DEFENDERS, inference_only=False).build()
    module.make_target_networks()
    with torch.no_grad():
        for parameter in module.parameters():
            parameter.add_(0.3 * torch.randn_like(parameter))
    return module


@pytest.fixture(scope="module")
def sources(tmp_path_factory) -> dict[str, Path]:
    """Snapshots in every form a source takes: a run, a full and an actor-only defender snapshot,
    and an attacker snapshot."""
    root = tmp_path_factory.mktemp("sources")
    defender = trained_looking_module("arboids", 1)
    full = save_snapshot(defender, "arboids", MODEL, root / "defender")
    actor = {k: v for k, v in defender.state_dict().items() if k.startswith("pi")}
    actor_only = save_snapshot(actor, "arboids", MODEL, root / "actor-only")
    run = root / "run"
    shutil.copytree(full, run / "checkpoints" / "step_000000100" / "defender")
    attacker = save_snapshot(trained_looking_module("attacker_sac", 2), "attacker_sac", MODEL,
                             root / "attacker")
    return {"defender": full, "actor_only": actor_only, "run": run, "attacker": attacker}


def observations() -> np.ndarray:
    _, obs = core.reset(EnvConfig(n_defenders=N_DEFENDERS), np.random.default_rng(3), 16)
    return obs.defender


def test_a_warm_started_learner_starts_from_its_source(ray_local, tmp_path, sources):
    config = tiny_config(tmp_path, "warm", [{"side": "defender", "env_steps": 400}],
                         init={"defender": str(sources["run"]), "attacker": str(sources["attacker"])})
    league = leagues.create_league(config)
    members = {m.name: m for m in pool.pool(league)}
    assert members["defender-init"].kind == "arboids"
    assert members["attacker-init"].kind == "attacker_sac"
    for name, source in (("defender-init", sources["defender"]), ("attacker-init", sources["attacker"])):
        copy = league.path_of(members[name])
        assert copy.resolve().is_relative_to(league.directory.resolve())
        assert digest(copy) == digest(source) and not any(p.is_symlink() for p in copy.iterdir())

    algo, pointer = phases.start_learner(league, "defender", 0)
    try:
        assert pointer is None
        obs = observations()
        expected = controller_for("arboids", sources["defender"])(obs)
        np.testing.assert_array_equal(ModuleController(algo.learner_module())(obs), expected)
        # The env runner acts with the start's weights too: they were synced to it.
        np.testing.assert_array_equal(ModuleController(algo.env_runner.module["defender"])(obs),
                                      expected)
        learned = algo.learner_module().state_dict()
        source = torch.load(sources["defender"] / "module.pt", weights_only=True)
        assert {k for k in source if k.startswith("target_")}  # critics and targets came along
        assert all(torch.equal(learned[key], value) for key, value in source.items())
        # Optimisers, alpha and replay are fresh.
        learner = algo.learner_group._learner
        assert all(not optimizer.state for _, optimizer in learner.get_optimizers_for_module("defender"))
        alpha = math.exp(float(learner.curr_log_alpha["defender"].detach()))
        assert alpha == pytest.approx(league.config.training.sac.initial_alpha)
        assert len(algo.replay) == 0 and algo.env_steps == 0
    finally:
        algo.stop()


def test_a_warm_started_main_attacker_fine_tunes_its_start(ray_local, tmp_path, sources):
    # From scratch the main attacker learns as attacker_sac says (a fresh learner); from a
    # learned start it takes training.sac's temperature and warm-up actions, as a started
    # exploiter does, so that its start's route is not first drowned in noise.
    fresh = {"initial_alpha": 0.5, "warmup_actions": "uniform"}
    seen = {}
    for name, init in (("scratch", {}), ("started", {"attacker": str(sources["attacker"])})):
        league = leagues.create_league(tiny_config(
            tmp_path, name, [{"side": "attacker", "env_steps": 200}], init=init,
            training={**TRAINING, "sac": {**TRAINING["sac"], "initial_alpha": 0.02,
                                          "warmup_actions": "policy"}},
            attacker_sac=fresh))
        algo, _ = phases.start_learner(league, "attacker", 0)
        try:
            sac = algo.config.arboids_train_config["training"]["sac"]
            learner = algo.learner_group._learner
            seen[name] = (sac["initial_alpha"], sac["warmup_actions"],
                          math.exp(float(learner.curr_log_alpha["attacker"].detach())))
        finally:
            algo.stop()
    assert seen["scratch"] == (0.5, "uniform", pytest.approx(0.5))
    assert seen["started"] == (0.02, "policy", pytest.approx(0.02))


def test_a_member_start_without_critics_keeps_fresh_critics(ray_local, tmp_path, sources, caplog):
    config = tiny_config(tmp_path, "member", [{"side": "defender", "env_steps": 400}],
                         init={"defender": "imported"})
    league = leagues.create_league(config)  # the member may come after creation
    with pytest.raises(LeagueError, match="'imported', which is not in the pool"):
        warm_start.start_member(league, "defender")
    pool.import_snapshot(league, sources["actor_only"], name="imported")
    with caplog.at_level(logging.WARNING):
        algo, _ = phases.start_learner(league, "defender", 0)
    try:
        assert "starts from imported, which has no critics" in caplog.text
        obs = observations()
        np.testing.assert_array_equal(ModuleController(algo.learner_module())(obs),
                                      controller_for("arboids", sources["actor_only"])(obs))
        # The critics are the learner's own fresh ones, not those of the module the actor came from.
        source = torch.load(sources["defender"] / "module.pt", weights_only=True)
        critic = next(key for key in source if key.startswith("qf"))
        assert not torch.equal(algo.learner_module().state_dict()[critic], source[critic])
        assert "defender-init" not in {m.name for m in pool.pool(league)}  # no second copy
    finally:
        algo.stop()


def test_a_resumed_learner_does_not_take_the_start_again(ray_local, tmp_path, sources):
    plan = [{"side": "defender", "env_steps": 400}, {"side": "defender", "env_steps": 400}]
    league = leagues.create_league(tiny_config(tmp_path, "again", plan,
                                               init={"defender": str(sources["defender"]),
                                                     "attacker": str(sources["attacker"])}))
    phases.run_phase(league, leagues.next_phase(league))
    first = pool.get_member(league, "defender-p0-400")
    assert first.parent_id == pool.get_member(league, "defender-init").id
    algo, pointer = phases.start_learner(league, "defender", 1)
    try:
        assert pointer is not None
        learned = algo.learner_module().state_dict()
        trained = torch.load(league.path_of(first) / "module.pt", weights_only=True)
        source = torch.load(sources["defender"] / "module.pt", weights_only=True)
        assert all(torch.equal(learned[key], value) for key, value in trained.items())
        assert any(not torch.equal(learned[key], value) for key, value in source.items())
    finally:
        algo.stop()
    # Its evaluations: against APF and against the newest frozen attacker, the start.
    rows = curves.read_rows(league.directory / curves.EVALUATIONS_FILE)
    assert [(r["member"], r["against"], r["opponent"]) for r in rows] == [
        ("defender-p0-400", "scripted", "apf"), ("defender-p0-400", "frozen", "attacker-init")]


def refused(tmp_path: Path, sources: dict[str, Path]) -> list[tuple[dict, dict, str]]:
    """(init, training changes, what the error says) of starts a league refuses at creation."""
    link = tmp_path / "linked"
    os.symlink(sources["defender"], link)
    empty_run = tmp_path / "empty-run"
    (empty_run / "checkpoints").mkdir(parents=True)
    return [
        ({"defender": str(tmp_path / "missing")}, {}, "init.defender: .*missing is not a directory"),
        ({"defender": str(empty_run)}, {}, "init.defender: .*holds no defender snapshot"),
        ({"defender": str(sources["attacker"])}, {},
         "holds a 'attacker_sac' policy; this league's defender learner is 'arboids'"),
        ({"attacker": str(sources["run"])}, {}, "init.attacker: .*holds no attacker snapshot"),
        ({"attacker": str(sources["defender"])}, {},
         "holds a 'arboids' policy; this league's attacker learner is 'attacker_sac'"),
        ({"defender": str(sources["defender"])}, {"defender": "rp"},
         "holds a 'arboids' policy; this league's defender learner is 'rp'"),
        ({"defender": str(link)}, {}, "init.defender: .*linked is a link"),
        ({"defender": str(sources["defender"])}, {"model": {"hidden": 32}},
         "does not fit this league's training.model"),
        ({"attacker": "apf"}, {}, "init.attacker: 'apf' is scripted"),
    ]


def test_a_bad_start_is_refused_at_creation(tmp_path, sources):
    for number, (init, training, message) in enumerate(refused(tmp_path, sources)):
        config = tiny_config(tmp_path, f"bad{number}", [{"side": "defender", "env_steps": 10}],
                             init=init, training={**TRAINING, **training})
        with pytest.raises(LeagueError, match=message):
            leagues.create_league(config)
        assert not (tmp_path / f"bad{number}").exists()  # nothing of the league is left


def test_init_is_validated_as_part_of_the_config(tmp_path):
    phases_ = [{"side": "defender", "env_steps": 10}]
    for init, message in (({"defender": "x" * 4097}, "at most 4096"),
                          ({"defender": "runs/\0"}, "NUL"), ({"defender": ""}, "at least 1"),
                          ({"learner": "runs/x"}, "Extra inputs")):
        with pytest.raises(ValidationError, match=message):
            tiny_config(tmp_path, "v", phases_, init=init)
    with pytest.raises(ValidationError, match="set one of them"):
        tiny_config(tmp_path, "v", phases_, init={"defender": "runs/x"},
                    training={**TRAINING, "prior": {"clone_steps": 10}})
    # A client of the API may not make the server read its files.
    with pytest.raises(ValidationError, match="config.init is the server's choice"):
        LeagueCreate.model_validate({"name": "v", "phases": phases_, "init": {"defender": "/etc"}})


def test_the_starts_are_evaluated_at_step_zero_and_can_be_the_champion(ray_local, tmp_path,
                                                                        sources):
    from arboids.league.champion import champion

    league = leagues.create_league(tiny_config(
        tmp_path, "starts", [{"side": "defender", "env_steps": 400}],
        init={"defender": str(sources["defender"]), "attacker": str(sources["attacker"])},
        gauntlet=[{"name": "g-rush", "kind": "rush", "params": {"throttle": 0.6}}]))
    phases.evaluate_starts(league)
    phases.evaluate_starts(league)  # a resumed league: nothing twice
    rows = curves.read_rows(league.directory / curves.EVALUATIONS_FILE)
    assert [(r["member"], r["against"], r["opponent"], r["league_steps"]) for r in rows] == [
        ("defender-init", "scripted", "apf", "0"), ("defender-init", "frozen", "attacker-init", "0"),
        ("defender-init", "gauntlet", "g-rush", "0"),
        ("attacker-init", "scripted", "boids", "0"),
        ("attacker-init", "frozen", "defender-init", "0")]
    best = champion(league)
    assert best.member == "defender-init" and best.candidates == 1 and best.opponents == 2
