"""The PettingZoo adapter: API conformance, seeding, validation, rendering."""

import numpy as np
import pytest
from arboids.envs import EnvConfig, TargetDefenseEnv, core
from arboids.envs.observations import A_APF, A_BOIDS
from arboids.envs.target_defense import InvalidConfigError
from pettingzoo.test import parallel_api_test
from pettingzoo.test.seed_test import parallel_seed_test


def scripted_actions(env, obs):
    actions = {name: obs[name][A_BOIDS] for name in env.defenders}
    actions["attacker_0"] = obs["attacker_0"][A_APF]
    return actions


@pytest.mark.parametrize("n", [1, 3, 6])
def test_parallel_api(n):
    parallel_api_test(TargetDefenseEnv(n_defenders=n), num_cycles=400)


def test_parallel_seed():
    parallel_seed_test(lambda: TargetDefenseEnv(n_defenders=3, agility=(1.5, 3.0)))


def test_env_episode_equals_the_core_at_batch_one_for_the_same_seed():
    env = TargetDefenseEnv(n_defenders=3)
    obs, _ = env.reset(seed=21)
    rng = np.random.default_rng(21)
    state, core_obs = core.reset(env.cfg, rng, 1)
    while env.agents:
        actions = scripted_actions(env, obs)
        np.testing.assert_array_equal(obs["defender_1"], core_obs.defender[0, 1])
        array = np.stack([actions[a] for a in env.possible_agents])[None].astype(np.float64)
        result = core.step(env.cfg, state, array, core.sample_noise(env.cfg, rng, 1))
        obs, rewards, *_ = env.step(actions)
        state, core_obs = result.state, result.obs
        assert rewards["defender_2"] == result.defender_reward[0, 2]


def test_episode_end_reports_outcome_and_components():
    env = TargetDefenseEnv(n_defenders=3, agility=3.0)
    obs, _ = env.reset(seed=2)
    steps = 0
    while env.agents:
        obs, rewards, terms, truncs, infos = env.step(scripted_actions(env, obs))
        steps += 1
    outcome = infos["attacker_0"]["outcome"]
    assert outcome in {"breach", "collision", "capture", "timeout"}
    assert terms["defender_0"] == (outcome != "timeout") and truncs["defender_0"] == (outcome == "timeout")
    parts = infos["defender_0"]["reward_parts"]
    assert rewards["defender_0"] == pytest.approx(sum(parts.values()))
    assert steps <= 300
    with pytest.raises(RuntimeError, match="reset"):
        env.step({})


@pytest.mark.parametrize("kwargs, named", [
    ({"n_defenders": 0}, "n_defenders"),
    ({"agility": -1.0}, "agility"),
    ({"agility": (3.0, 2.0)}, "agility"),
    ({"protocol": "arcade"}, "protocol"),
    ({"boids_form": "flock"}, "boids_form"),
    ({"horizon_s": 0.1}, "horizon_s"),
    ({"obs_noise": 0.1}, "obs_noise"),
])
def test_invalid_config_names_the_bad_value(kwargs, named):
    with pytest.raises(InvalidConfigError, match=named):
        TargetDefenseEnv(**kwargs)


def test_invalid_render_mode():
    with pytest.raises(InvalidConfigError, match="human"):
        TargetDefenseEnv(render_mode="human")


@pytest.mark.parametrize("bad, message", [
    (np.zeros(3), "shape"),
    (np.array([np.nan, 0.0]), "finite"),
    ("fast", "numbers"),
])
def test_invalid_actions_are_named(bad, message):
    env = TargetDefenseEnv(n_defenders=2)
    obs, _ = env.reset(seed=0)
    actions = scripted_actions(env, obs)
    actions["defender_1"] = bad
    with pytest.raises(ValueError, match=message) as err:
        env.step(actions)
    assert "defender_1" in str(err.value)


def test_missing_and_unknown_agents_are_named():
    env = TargetDefenseEnv(n_defenders=2)
    obs, _ = env.reset(seed=0)
    actions = scripted_actions(env, obs)
    del actions["attacker_0"]
    with pytest.raises(ValueError, match="attacker_0"):
        env.step(actions)
    with pytest.raises(ValueError, match="defender_7"):
        env.step({**scripted_actions(env, obs), "defender_7": np.zeros(2)})


def test_horizon_follows_protocol():
    assert EnvConfig(protocol="paper").horizon_steps == 300
    assert EnvConfig(protocol="release").horizon_steps == 400
    assert EnvConfig(horizon_s=10).horizon_steps == 50


def test_rgb_render_and_saved_pictures(tmp_path):
    from arboids.envs.render import save_animation, save_trajectory_plot

    env = TargetDefenseEnv(n_defenders=3, render_mode="rgb_array", horizon_s=4.0)
    obs, _ = env.reset(seed=0)
    first = env.render()
    while env.agents:
        obs, *_ = env.step(scripted_actions(env, obs))
    last = env.render()
    assert first.shape == last.shape and first.shape[2] == 3 and first.dtype == np.uint8
    assert not np.array_equal(first, last)  # the boats moved and left trails
    png = save_trajectory_plot(env.trajectory, tmp_path / "ep.png")
    gif = save_animation(env.trajectory, tmp_path / "ep.gif", every=5)
    assert png.read_bytes()[:4] == b"\x89PNG" and gif.read_bytes()[:3] == b"GIF"


def test_render_without_mode_warns():
    env = TargetDefenseEnv()
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.render() is None
