"""The batched core: agreement with the numpy reference, batch independence, seeding, reset."""

import numpy as np
import pytest
from arboids.envs import EnvConfig, core
from arboids.envs.observations import A_APF, A_BOIDS
from reference_sim import reference_step


def rollout(cfg, seed, steps, batch=4, policy="scripted"):
    """States and results of `steps` steps from reset(seed); random or scripted actions."""
    rng = np.random.default_rng(seed)
    action_rng = np.random.default_rng(seed + 1)
    state, obs = core.reset(cfg, rng, batch)
    history = []
    for _ in range(steps):
        if policy == "scripted":
            actions = np.concatenate([obs.defender[..., A_BOIDS], obs.attacker[:, None, A_APF]], 1)
        else:
            actions = action_rng.uniform(-1, 1, (batch, cfg.n_boats, 2))
        noise = core.sample_noise(cfg, rng, batch)
        result = core.step(cfg, state, actions, noise)
        history.append((state, actions, noise, result))
        state, obs = core.reset_done(cfg, result, rng)
    return history


@pytest.mark.parametrize("cfg", [
    EnvConfig(n_defenders=3),
    EnvConfig(n_defenders=1, agility=(1.5, 3.0)),
    EnvConfig(n_defenders=6, boids_form="paper", protocol="release"),
    EnvConfig(n_defenders=2, obs_noise_distance=0.5, obs_noise_bearing=0.05),
])
@pytest.mark.parametrize("policy", ["scripted", "random"])
def test_compiled_core_matches_the_numpy_reference(cfg, policy):
    for state, actions, noise, result in rollout(cfg, seed=3, steps=120, policy=policy):
        expected = reference_step(cfg, state, actions, noise)
        for name in ("x", "y", "psi", "u", "v", "r"):
            np.testing.assert_allclose(getattr(result.state, name), expected[name], atol=1e-9)
        np.testing.assert_allclose(result.obs.defender, expected["defender_obs"], atol=2e-4, rtol=1e-5)
        np.testing.assert_allclose(result.obs.attacker, expected["attacker_obs"], atol=2e-4, rtol=1e-5)
        np.testing.assert_array_equal(result.outcome, expected["outcome"])
        for part in ("main", "formation", "collision"):
            np.testing.assert_allclose(result.reward_parts[part], expected[part], atol=1e-9)
        np.testing.assert_allclose(result.attacker_reward, expected["attacker_reward"], atol=1e-9)


def test_episodes_end_and_reset_within_a_long_rollout():
    outcomes = [r.outcome for *_, r in rollout(EnvConfig(), seed=0, steps=400, batch=8)]
    ended = np.concatenate(outcomes)
    assert (ended != 0).sum() >= 8  # every env ended at least once within 400 steps (horizon 300)


def test_batch_rows_evolve_exactly_as_they_would_alone():
    cfg = EnvConfig(n_defenders=3, agility=(1.5, 3.0))
    for state, actions, noise, result in rollout(cfg, seed=5, steps=60, batch=5):
        for row in range(5):
            alone = core.step(cfg, state.take([row]), actions[[row]], noise.take([row]))
            np.testing.assert_array_equal(alone.state.x, result.state.x[[row]])
            np.testing.assert_array_equal(alone.obs.defender, result.obs.defender[[row]])
            np.testing.assert_array_equal(alone.defender_reward, result.defender_reward[[row]])


def test_same_seed_same_episode_bit_for_bit_and_other_seeds_differ():
    first = rollout(EnvConfig(), seed=11, steps=50)
    again = rollout(EnvConfig(), seed=11, steps=50)
    other = rollout(EnvConfig(), seed=12, steps=50)
    for (_, _, _, a), (_, _, _, b) in zip(first, again):
        assert a.state.x.tobytes() == b.state.x.tobytes()
        assert a.obs.defender.tobytes() == b.obs.defender.tobytes()
    assert not np.array_equal(first[-1][3].state.x, other[-1][3].state.x)


def test_initial_state_follows_the_spec():
    cfg = EnvConfig(n_defenders=4, agility=(1.5, 2.5))
    state = core.initial_state(cfg, np.random.default_rng(0), 2000)
    attacker_range = np.hypot(state.x[:, 4], state.y[:, 4])
    assert attacker_range.min() >= 60 and attacker_range.max() <= 65
    ring = np.hypot(state.x[:, :4], state.y[:, :4])
    assert ring.min() >= 7 and ring.max() <= 8
    slots = np.sort(np.mod(np.arctan2(state.y[:, :4], state.x[:, :4]), 2 * np.pi), axis=1)
    np.testing.assert_allclose(np.diff(slots, axis=1), np.pi / 2, atol=1e-9)
    bearing = np.arctan2(state.y[:, 4], state.x[:, 4])
    np.testing.assert_allclose(np.cos(state.psi[:, 4]), np.cos(-bearing), atol=1e-9)
    np.testing.assert_allclose(np.sin(state.psi[:, 4]), np.sin(-bearing), atol=1e-9)
    assert 1.5 <= state.agility.min() < 1.6 and 2.4 < state.agility.max() <= 2.5
    assert not state.u.any() and not state.r.any()


def test_observation_layout_on_a_hand_built_state():
    from hand_built import make_state

    state = make_state([(10, 0), (0, 10)], (40, 0), psi=[np.pi / 2, 0.0, np.pi])
    noise = core.sample_noise(EnvConfig(n_defenders=2), np.random.default_rng(0), 1)
    obs = core.observe(EnvConfig(n_defenders=2), state, noise)
    d0 = obs.defender[0, 0]
    assert d0[0] == pytest.approx(10) and d0[1] == pytest.approx(np.pi / 2)  # target to its left
    assert d0[2] == pytest.approx(30) and d0[3] == pytest.approx(-np.pi / 2)  # attacker to its right
    assert d0[14] == pytest.approx(np.hypot(10, 10))  # teammate distance
    a = obs.attacker[0]
    assert a[0] == pytest.approx(40) and a[1] == pytest.approx(0.0, abs=1e-6)  # facing the target
    assert not a[2:8].any()  # no defender within 15 m
