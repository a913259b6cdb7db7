"""The env of a league phase: learner-only agents, per-episode opponents, PFSP win rates."""

import numpy as np
import pytest
from arboids.envs.observations import A_BOIDS
from arboids.league.phase_env import PhaseEnv
from arboids.policies.kinds import module_spec
from arboids.policies.snapshot import save_snapshot


@pytest.fixture(scope="module")
def random_attacker(tmp_path_factory):
    """An untrained attacker SAC snapshot: a much weaker opponent than APF."""
    directory = tmp_path_factory.mktemp("random_attacker")
    module = module_spec("attacker_sac", {"hidden": 16}, 2).build()
    return str(save_snapshot(module, "attacker_sac", {"hidden": 16}, directory))


def make_env(random_attacker, mode="pfsp"):
    return PhaseEnv({"n_defenders": 2, "agility": 2.5, "league": {
        "learner": "defender", "mode": mode, "window": 50,
        "opponents": [{"name": "apf", "kind": "apf", "path": None},
                      {"name": "random", "kind": "attacker_sac", "path": random_attacker}]}})


def play_episode(env, seed=None):
    obs, _ = env.reset(seed=seed)
    assert set(obs) == {"defender_0", "defender_1"}  # the attacker is not an RLlib agent here
    while True:
        actions = {aid: o[A_BOIDS] for aid, o in obs.items()}
        obs, rewards, terms, truncs, infos = env.step(actions)
        assert set(rewards) == {"defender_0", "defender_1"}
        if terms["__all__"] or truncs["__all__"]:
            return infos["defender_0"]


def test_learner_only_spaces(random_attacker):
    env = make_env(random_attacker)
    assert env.possible_agents == ["defender_0", "defender_1"]
    assert set(env.observation_spaces) == set(env.action_spaces) == {"defender_0", "defender_1"}


def test_pfsp_moves_towards_the_opponent_the_learner_loses_to(random_attacker):
    env = make_env(random_attacker)
    before = env.opponents.summary()
    assert before["apf"]["probability"] == pytest.approx(0.5)
    seen = {play_episode(env, seed=0)["opponent"]}
    for _ in range(40):
        seen.add(play_episode(env)["opponent"])
    after = env.opponents.summary()
    assert seen == {"apf", "random"}
    # Boids beats the untrained attacker more often than APF, so PFSP (hard) favours APF.
    assert after["apf"]["win_rate"] < after["random"]["win_rate"]
    assert after["apf"]["probability"] > 0.5 > after["random"]["probability"]
    counts = env.take_outcome_counts()
    assert sum(counts.values()) == 41 and env.take_outcome_counts() == {}


def test_same_seed_same_opponent_sequence(random_attacker):
    picks = []
    for _ in range(2):
        env = make_env(random_attacker, mode="uniform")
        picks.append([play_episode(env, seed=s)["opponent"] for s in range(6)])
    assert picks[0] == picks[1]


def test_training_against_an_ensemble_draws_by_its_weights(random_attacker):
    env = PhaseEnv({"n_defenders": 2, "league": {
        "learner": "defender", "mode": "ensemble", "ensemble": {"apf": 3.0, "random": 1.0},
        "opponents": [{"name": "apf", "kind": "apf", "path": None},
                      {"name": "random", "kind": "attacker_sac", "path": random_attacker}]}})
    assert env.opponents.summary()["apf"]["probability"] == pytest.approx(0.75)
    picks = [env.opponents.pick(np.random.default_rng(seed)) for seed in range(400)]
    assert 0.65 < picks.count("apf") / len(picks) < 0.85


def test_an_ensemble_member_outside_the_pool_is_refused(random_attacker):
    with pytest.raises(ValueError, match="ghost"):
        PhaseEnv({"n_defenders": 2, "league": {
            "learner": "defender", "mode": "ensemble", "ensemble": {"apf": 1.0, "ghost": 1.0},
            "opponents": [{"name": "apf", "kind": "apf", "path": None}]}})
