"""The batched env runner: what it samples, against whom, and that it is the env it claims to be.

B = 1 is exact: the runner's transitions equal the PettingZoo env's for the same seed and the
same actions. B > 1 is the same distribution: every row is its own episode (own reset, own
agility draw, own opponent draw), which is tested here by the per-episode draws and by the
outcome rates against B = 1.
"""

import numpy as np
import pytest
import torch
from arboids.envs import EnvConfig, TargetDefenseEnv, core
from arboids.envs.observations import A_APF, A_BOIDS
from arboids.policies.kinds import module_spec
from arboids.policies.snapshot import save_snapshot
from ray.rllib.core.columns import Columns

from arboids.training.algorithm import build_config
from arboids.training.config import TrainingSettings
from arboids.training.runner import BatchedEnvRunner

APF = [{"name": "apf", "kind": "apf", "path": None}]


def make_runner(rows=4, env=None, side="defender", opponents=APF, sampling=None, seed=0,
                theta_init=0.1, **runner_settings):
    settings = TrainingSettings.model_validate({
        "seed": seed, "model": {"hidden": 16, "theta_init": theta_init},
        "runners": {"envs_per_runner": rows, **runner_settings}})
    config = build_config(settings, env=env or EnvConfig(), side=side, total_steps=1000,
                          opponents=opponents, sampling=sampling)
    return BatchedEnvRunner(config=config)


@pytest.fixture(scope="module")
def random_attacker(tmp_path_factory):
    """An untrained attacker SAC snapshot: a much weaker opponent than APF."""
    module = module_spec("attacker_sac", {"hidden": 16}, 3).build()
    return str(save_snapshot(module, "attacker_sac", {"hidden": 16}, tmp_path_factory.mktemp("random")))


def record_steps(monkeypatch):
    """Every action array the simulator receives from the runner."""
    received = []
    real_step = core.step

    def recording_step(cfg, state, actions, noise):
        received.append(actions.copy())
        return real_step(cfg, state, actions, noise)

    monkeypatch.setattr("arboids.training.runner.core.step", recording_step)
    return received


def test_the_executed_blend_reaches_the_simulator_and_a_drl_theta_is_stored(monkeypatch):
    received = record_steps(monkeypatch)
    runner = make_runner(rows=4)
    sample = runner.sample()
    obs, stored = sample.transitions[Columns.OBS], sample.transitions[Columns.ACTIONS]
    assert sample.env_steps == 4 and obs.shape == (12, 18) and stored.shape == (12, 3)
    assert ((stored[:, 2] >= 0) & (stored[:, 2] <= 1)).all()
    blend = stored[:, 2:] * stored[:, :2] + (1 - stored[:, 2:]) * obs[:, A_BOIDS]
    np.testing.assert_allclose(received[0][:, :3].reshape(12, 2), blend, rtol=1e-5, atol=1e-6)
    # theta's exploration noise is in the stored action, so it reaches the critic (which scores
    # the stored action) and, through the blend above, the executed one.
    with torch.no_grad():
        mean_theta, _ = runner.module["defender"].policy(torch.from_numpy(obs), sample=False, explore=False)
    noise = stored[:, 2] - mean_theta[:, 2].numpy()
    assert np.abs(noise).max() > 1e-3 and np.abs(noise).std() > 1e-3
    assert sample.transitions[Columns.REWARDS].shape == (12,)


def test_batch_of_one_replays_the_pettingzoo_env_exactly(monkeypatch):
    env_cfg = EnvConfig(n_defenders=3, agility=(1.5, 3.0), horizon_s=6.0)
    received = record_steps(monkeypatch)
    runner = make_runner(rows=1, env=env_cfg, seed=11)
    runner.set_agility(*env_cfg.agility_range)
    samples = [runner.sample() for _ in range(70)]  # more than two 30-step episodes
    env = TargetDefenseEnv(cfg=env_cfg)
    obs, _ = env.reset(seed=11)
    ends = 0
    for sample, actions in zip(samples, received):
        t = sample.transitions
        np.testing.assert_array_equal(t[Columns.OBS], np.stack([obs[d] for d in env.defenders]))
        np.testing.assert_array_equal(actions[0, 3], obs["attacker_0"][A_APF])  # APF played in-runner
        obs, rewards, terms, truncs, _ = env.step(
            {agent: actions[0, i] for i, agent in enumerate(env.possible_agents)})
        np.testing.assert_array_equal(t[Columns.NEXT_OBS], np.stack([obs[d] for d in env.defenders]))
        np.testing.assert_array_equal(t[Columns.REWARDS], np.float32([rewards[d] for d in env.defenders]))
        assert t[Columns.TERMINATEDS].tolist() == [terms[d] for d in env.defenders]
        assert t[Columns.TRUNCATEDS].tolist() == [truncs[d] for d in env.defenders]
        if not env.agents:
            ends += 1
            obs, _ = env.reset()  # the same generator continues, as the runner's does
    assert ends >= 2


def test_every_row_draws_its_own_agility_and_the_range_applies_to_new_episodes():
    runner = make_runner(rows=16, env=EnvConfig(horizon_s=2.0))
    runner.set_agility(1.5, 2.5)
    runner.sample()
    first = runner.state.agility.copy()
    assert len(set(first.tolist())) == 16 and ((first >= 1.5) & (first <= 2.5)).all()
    runner.set_agility(3.0, 3.5)
    runner.sample()
    np.testing.assert_array_equal(runner.state.agility, first)  # episodes in flight keep theirs
    for _ in range(10):  # 2-s episodes: all of them end and restart
        runner.sample()
    assert ((runner.state.agility >= 3.0) & (runner.state.agility <= 3.5)).all()


def test_opponents_are_drawn_per_episode_and_play_batched(random_attacker):
    opponents = APF + [{"name": "random", "kind": "attacker_sac", "path": random_attacker}]
    runner = make_runner(rows=16, env=EnvConfig(horizon_s=2.0), opponents=opponents)
    seen = []
    for _ in range(150):  # 15 episodes per row
        runner.sample()
        seen.append(tuple(runner.row_opponent))
    per_row = [{step[row] for step in seen} for row in range(16)]
    assert all(len(names) == 2 for names in per_row)  # every row met both, one episode at a time
    counts = runner.take_outcome_counts()
    assert sum(counts.values()) >= 16 * 3 and runner.take_outcome_counts() == {}
    history = runner.opponents.win_history()
    assert history["apf"] and history["random"]


def test_the_attacker_learner_drives_the_attacker_row(monkeypatch):
    received = record_steps(monkeypatch)
    boids = [{"name": "boids", "kind": "boids", "path": None}]
    runner = make_runner(rows=8, side="attacker", opponents=boids)
    sample = runner.sample()
    obs = sample.transitions[Columns.OBS]
    assert obs.shape == (8, 10) and sample.transitions[Columns.ACTIONS].shape == (8, 2)
    np.testing.assert_allclose(received[0][:, 3], sample.transitions[Columns.ACTIONS], atol=1e-6)
    assert not np.allclose(received[0][:, 3], obs[:, A_APF])  # the learner, not APF


def success_rate(rows, seed, env_steps):
    runner = make_runner(rows=rows, seed=seed, theta_init=0.01)
    runner.set_agility(2.0, 2.0)
    with torch.random.fork_rng():
        torch.manual_seed(seed)
        while runner.num_env_steps_sampled_lifetime < env_steps:
            runner.sample()
    counts = runner.take_outcome_counts()
    return (counts.get("capture", 0) + counts.get("timeout", 0)) / sum(counts.values()), sum(counts.values())


@pytest.mark.slow  # 60,000 env steps, 20,000 one row at a time: the two-proportion test needs them
def test_a_batch_of_episodes_has_the_distribution_of_one_episode_at_a_time():
    batched, n_batched = success_rate(rows=64, seed=1, env_steps=40_000)
    single, n_single = success_rate(rows=1, seed=2, env_steps=20_000)
    assert n_batched >= 150 and n_single >= 70
    # Two-proportion z-test at ~3.5 standard errors: fails if batching changed the game.
    pooled = (batched * n_batched + single * n_single) / (n_batched + n_single)
    se = np.sqrt(pooled * (1 - pooled) * (1 / n_batched + 1 / n_single))
    assert abs(batched - single) < 3.5 * se + 1e-9
