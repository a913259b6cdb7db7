"""Watching a match (`services.episodes`): one episode of a pairing from a seed, every pose."""

from __future__ import annotations

import math

import numpy as np
import pytest
from arboids.envs import TargetDefenseEnv
from arboids.envs.config import EnvConfig
from arboids.envs.outcomes import OUTCOME_NAMES
from arboids.envs.rollout import PARAMETER_STREAM, act, episode_params, play
from arboids.league.config import LeagueConfig
from arboids.league.errors import LeagueError, NotFound
from arboids.league.services import episodes, leagues, pool
from arboids.policies.controllers import shipped_policy

# Scripted pairings on seeds that end them in a breach, a capture and a timeout (of the league's
# 20 s), and a learned defender against a zoo attacker with parameters of its own.
PAIRINGS = [("boids", "wide-feint", 0), ("boids", "apf", 2), ("boids", "apf", 0),
            ("quick", "wide-feint", 1)]


@pytest.fixture(scope="module")
def league(tmp_path_factory):
    root = tmp_path_factory.mktemp("episodes") / "leagues"
    handle = leagues.create_league(LeagueConfig(
        name="watch", root=root, phases=[{"side": "defender", "env_steps": 10}],
        env={"horizon_s": 20.0}, zoo=[{"name": "wide-feint", "kind": "feint", "params": {"offset": 30}}]))
    pool.import_snapshot(handle, shipped_policy("arboids-quick"), name="quick")
    yield handle
    leagues.close_databases()


@pytest.fixture(scope="module")
def watched(league):
    """Each of `PAIRINGS`' episodes, played once for the module (a learned one takes seconds)."""
    return {pairing: episodes.episode(league, *pairing) for pairing in PAIRINGS}


def _controllers(league, defender: str, attacker: str):
    return (pool.player(league, pool.get_member(league, defender)).controller("defender"),
            pool.player(league, pool.get_member(league, attacker)).controller("attacker"))


def _through_the_env(cfg: EnvConfig, defender, attacker, seed: int):
    """The episode as `arboids episode` plays it: the PettingZoo env, agent by agent."""
    draws = np.random.default_rng([seed, PARAMETER_STREAM])
    defender_params, attacker_params = (episode_params(c, draws, 1) for c in (defender, attacker))
    env = TargetDefenseEnv(cfg=cfg)
    obs, _ = env.reset(seed=seed)
    while env.agents:
        team = act(defender, np.stack([obs[name] for name in env.defenders])[None],
                   defender_params)[0]
        actions = {name: team[i] for i, name in enumerate(env.defenders)}
        actions["attacker_0"] = act(attacker, obs["attacker_0"][None], attacker_params)[0]
        obs, _, _, _, infos = env.step(actions)
    return env.trajectory, infos["attacker_0"]["outcome"]


@pytest.mark.parametrize("pairing", PAIRINGS, ids=str)
def test_an_episode_is_the_simulators_for_its_pairing_and_seed(league, watched, pairing):
    defender, attacker, seed = pairing
    episode = watched[pairing]
    controllers = _controllers(league, defender, attacker)
    [code] = play(league.config.env, *controllers, 1, seed)
    trajectory, outcome = _through_the_env(league.config.env, *controllers, seed)
    assert episode.outcome == OUTCOME_NAMES[code] == outcome
    assert episode.steps == len(trajectory) - 1
    # `play` hands the core the actions as the controllers give them (float32 for a network),
    # the env as float64: the two runs are round-off apart, which grows to millimetres over
    # an episode, beside the answer's own rounding to centimetres.
    np.testing.assert_allclose(episode.x, trajectory.x, rtol=0, atol=0.02)
    np.testing.assert_allclose(episode.y, trajectory.y, rtol=0, atol=0.02)
    wrapped = np.angle(np.exp(1j * np.array(trajectory.psi)))
    np.testing.assert_allclose(episode.heading, wrapped, rtol=0, atol=0.01)


def test_the_seeds_give_every_ending_the_pairings_are_chosen_for(watched):
    assert [episode.outcome for episode in watched.values()] == [
        "breach", "capture", "timeout", "capture"]


@pytest.mark.parametrize("pairing", PAIRINGS, ids=str)
def test_the_last_step_is_where_the_outcome_happens(league, watched, pairing):
    episode = watched[pairing]
    horizon = league.config.env.horizon_steps
    assert 1 <= episode.steps <= horizon
    assert np.shape(episode.x) == np.shape(episode.y) == np.shape(episode.heading) == (
        episode.steps + 1, episode.n_defenders + 1)
    assert np.all(np.abs(episode.heading) <= math.pi)
    x, y = np.array(episode.x), np.array(episode.y)
    attacker_range = np.hypot(x[:, -1], y[:, -1])
    closest = np.hypot(x[:, :-1] - x[:, -1:], y[:, :-1] - y[:, -1:]).min(axis=1)
    # Nothing ends the episode before its last step...
    assert np.all(attacker_range[:-1] > episode.target_radius)
    assert np.all(closest[:-1] >= episode.capture_radius)
    # ...and on it, what the outcome says.
    if episode.outcome == "breach":
        assert attacker_range[-1] <= episode.target_radius and not episode.defenders_win
    elif episode.outcome == "capture":
        assert closest[-1] < episode.capture_radius and episode.defenders_win
    else:
        assert episode.outcome == "timeout" and episode.steps == horizon and episode.defenders_win
    assert (episode.target_radius, episode.capture_radius) == (15.0, 5.0)


def test_an_episode_is_the_same_on_every_call_and_another_seed_gives_another(league):
    first = episodes.episode(league, "boids", "wide-feint", 7)
    assert episodes.episode(league, "boids", "wide-feint", 7) == first
    assert episodes.episode(league, "boids", "wide-feint", 8).x != first.x


def test_an_agility_replaces_the_leagues(league):
    watched = episodes.episode(league, "boids", "apf", 3, agility=3.0)
    assert watched.agility == 3.0 and episodes.episode(league, "boids", "apf", 3).agility == 2.0
    [code] = play(EnvConfig(agility=3.0), *_controllers(league, "boids", "apf"), 1, 3)
    assert watched.outcome == OUTCOME_NAMES[code]


def test_unknown_members_are_not_found_and_sides_are_checked(league):
    with pytest.raises(NotFound, match="no member 'ghost'"):
        episodes.episode(league, "ghost", "apf", 0)
    with pytest.raises(NotFound, match="no member 'ghost'"):
        episodes.pairing(league, "boids", "ghost")
    with pytest.raises(LeagueError, match="apf plays the attacker side, not the defender side"):
        episodes.episode(league, "apf", "boids", 0)
    with pytest.raises(LeagueError, match="quick plays the defender side, not the attacker side"):
        episodes.episode(league, "boids", "quick", 0)


@pytest.mark.parametrize("seed, agility", [(-1, None), (2**31, None), (True, None), (1.0, None),
                                           (0, 0.0), (0, 10.5), (0, math.nan), (0, math.inf)])
def test_seeds_and_agilities_out_of_bounds_are_refused_before_anything_plays(league, seed,
                                                                             agility):
    with pytest.raises(LeagueError, match="seed must be|agility must be"):
        episodes.episode(league, "boids", "apf", seed, agility)
