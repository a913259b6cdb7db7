"""Guards against two RLlib 2.60 traps (docs/league.md) in how the league freezes opponents.

1. A module added to a running algorithm reaches the env runners before its weights do, so its
   first rollouts act with fresh random weights. Here frozen members never become RLlib
   modules: the batched env runner loads the member's snapshot from disk when it first plays it.
2. A snapshot that shares tensors with the learner keeps changing while the learner trains.
   Here a snapshot is written to disk from the learner's state at that moment.
"""

import pytest
import torch
from arboids.league import phases
from arboids.league.services import leagues, pool
from arboids.policies.kinds import module_spec
from arboids.policies.snapshot import save_snapshot
from tiny_league import tiny_config


@pytest.fixture
def league(ray_local, tmp_path):
    league = leagues.create_league(tiny_config(tmp_path, "traps", [{"side": "defender", "env_steps": 2000}]))
    attacker = module_spec("attacker_sac", {"hidden": 16}, 2).build()
    pool.register_snapshot(league, name="imported-attacker", side="attacker", kind="attacker_sac",
                              write=lambda d: save_snapshot(attacker, "attacker_sac", {"hidden": 16}, d))
    return league


def test_env_runners_play_a_new_member_with_its_snapshot_weights_from_the_first_episode(league):
    member = pool.get_member(league, "imported-attacker")
    on_disk = torch.load(league.path_of(member) / "module.pt", weights_only=True)
    algo = phases.build_phase_algorithm(league, "defender",
                                        phases.opponents_of(league, "defender", ["imported-attacker"]),
                                        seed_offset=0, mode="latest")
    try:
        algo.train()  # the first rollouts
        module = algo.env_runner.opponents._controllers["imported-attacker"].module
        weights = module.state_dict()
        assert weights.keys() <= on_disk.keys()
        for key, value in weights.items():
            assert torch.equal(value, on_disk[key]), key
        assert "attacker" not in algo.learner_group._learner.module  # no frozen module to update
    finally:
        algo.stop()


def test_a_snapshot_does_not_follow_the_learner_after_it_is_taken(league):
    phase = leagues.next_phase(league)
    algo = phases.build_phase_algorithm(league, "defender", phases.opponents_of(league, "defender"),
                                        seed_offset=0)
    try:
        algo.train()
        name = phases._snapshot(league, algo, "defender", phase.index, 1000, {}, final=False)
        path = league.path_of(pool.get_member(league, name)) / "module.pt"
        taken = torch.load(path, weights_only=True)
        algo.train()  # the learner moves on
        now = algo.learner_module().state_dict()
        assert torch.load(path, weights_only=True).keys() == taken.keys()
        assert all(torch.equal(torch.load(path, weights_only=True)[k], taken[k]) for k in taken)
        assert any(not torch.equal(now[k], taken[k]) for k in taken if k in now)
    finally:
        algo.stop()
