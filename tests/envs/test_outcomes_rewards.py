"""Each outcome and each reward component on hand-built states."""

import numpy as np
import pytest
from arboids.envs import EnvConfig, Outcome, outcomes, rewards
from hand_built import make_state


def judge(state, horizon=300, release=False):
    code, collided = outcomes.judge(state.x, state.y, state.t, horizon, release)
    return Outcome(int(code[0])), collided[0]


def test_running_state_has_no_outcome():
    assert judge(make_state([(20, 0), (0, 20), (-20, 0)], (50, 0)))[0] == Outcome.RUNNING


def test_breach_when_attacker_reaches_the_target_circle():
    assert judge(make_state([(30, 0)], (0, 15.0)))[0] == Outcome.BREACH
    assert judge(make_state([(30, 0)], (0, 15.01)))[0] == Outcome.RUNNING


def test_capture_needs_strictly_less_than_5_m():
    assert judge(make_state([(30, 0)], (34.99, 0)))[0] == Outcome.CAPTURE
    assert judge(make_state([(30, 0)], (35.0, 0)))[0] == Outcome.RUNNING


def test_collision_at_5_m_marks_only_the_pair():
    outcome, collided = judge(make_state([(20, 0), (25, 0), (-20, 0)], (50, 0)))
    assert outcome == Outcome.COLLISION
    assert collided.tolist() == [True, True, False]


def test_priority_breach_then_collision_then_capture_then_timeout():
    assert judge(make_state([(0, 16), (0, 20)], (0, 14)))[0] == Outcome.BREACH  # also a collision
    assert judge(make_state([(30, 0), (33, 0)], (31, 0)))[0] == Outcome.COLLISION  # also a capture
    assert judge(make_state([(30, 0)], (32, 0), t=300))[0] == Outcome.CAPTURE  # also a timeout
    assert judge(make_state([(30, 0)], (50, 0), t=300))[0] == Outcome.TIMEOUT
    assert judge(make_state([(30, 0)], (50, 0), t=299))[0] == Outcome.RUNNING


def test_release_rule_ends_when_attacker_is_closer_to_target_than_every_defender():
    state = make_state([(40, 0), (0, -40)], (25, 5))
    assert judge(state, release=False)[0] == Outcome.RUNNING
    assert judge(state, release=True)[0] == Outcome.PASSED


def parts(state):
    code, collided = outcomes.judge(state.x, state.y, state.t, 300, False)
    main, formation, collision = rewards.defender_rewards(code, collided, state.x, state.y)
    return main[0], formation[0], collision[0]


def test_capture_rewards_capturer_and_nearby_teammates():
    main, _, collision = parts(make_state([(30, 0), (30, 12), (-30, 0)], (33, 0)))
    assert main.tolist() == [100.0, 50.0, 0.0]
    assert collision.tolist() == [0.0, 0.0, 0.0]


def test_breach_costs_every_defender_100():
    main, _, _ = parts(make_state([(30, 0), (-30, 0)], (10, 0)))
    assert main.tolist() == [-100.0, -100.0]


def test_collision_penalty_only_for_colliding_defenders():
    main, _, collision = parts(make_state([(20, 0), (24, 0), (-20, 0)], (50, 0)))
    assert collision.tolist() == [-50.0, -50.0, 0.0]
    assert main.tolist() == [0.0, 0.0, 0.0]


def test_formation_reward_between_target_and_attacker():
    # One defender on the target-attacker line: d_DA = d_TA, reward 0.5 - 1.
    _, formation, _ = parts(make_state([(20, 0)], (50, 0)))
    assert formation[0] == pytest.approx(-0.5)
    # Behind the attacker: d_DA = -d_TA, reward -0.5 - 1.
    _, formation, _ = parts(make_state([(70, 0)], (50, 0)))
    assert formation[0] == pytest.approx(-1.5)


def test_formation_reward_prefers_spread_defenders():
    # Two defenders at +-45 degrees around the attacker-to-target direction vs stacked together.
    spread = parts(make_state([(40, 10), (40, -10)], (50, 0)))[1][0]
    stacked = parts(make_state([(40, 0), (40, 0.5)], (50, 0)))[1][0]
    assert spread == pytest.approx(0.5 - np.sqrt(2) / 2)
    assert spread > stacked


def test_attacker_reward_terms():
    state = make_state([(60, 10)], (50, 0), psi=[0.0, np.pi])  # 14.1 m from the defender, facing the target
    code, _ = outcomes.judge(state.x, state.y, state.t, 300, False)
    reward = rewards.attacker_reward(code, state.x, state.y, state.psi, 0.1)[0]
    assert reward == pytest.approx(-5 / np.hypot(10, 10) + 0.5 - 0.1 * 50)


def test_formation_reward_switch_removes_it_from_the_total():
    from arboids.envs import core

    state = make_state([(20, 0), (-20, 5)], (50, 0))
    actions = np.zeros((1, 3, 2))
    rng = np.random.default_rng(0)
    noise = core.sample_noise(EnvConfig(n_defenders=2), rng, 1)
    with_form = core.step(EnvConfig(n_defenders=2), state, actions, noise)
    without = core.step(EnvConfig(n_defenders=2, formation_reward=False), state, actions, noise)
    np.testing.assert_allclose(with_form.defender_reward - without.defender_reward,
                               with_form.reward_parts["formation"])
    assert np.all(with_form.reward_parts["formation"] != 0)


def test_attacker_range_weight_scales_only_the_range_term():
    from arboids.envs import core

    state = make_state([(20, 0), (-20, 5)], (50, 0))
    actions = np.zeros((1, 3, 2))
    noise = core.sample_noise(EnvConfig(n_defenders=2), np.random.default_rng(0), 1)
    release = core.step(EnvConfig(n_defenders=2), state, actions, noise)
    light = core.step(EnvConfig(n_defenders=2, attacker_range_weight=0.01), state, actions, noise)
    x, y = release.state.x[0, -1], release.state.y[0, -1]
    assert release.attacker_reward[0] - light.attacker_reward[0] == pytest.approx(-0.09 * np.hypot(x, y))
    np.testing.assert_array_equal(release.defender_reward, light.defender_reward)
