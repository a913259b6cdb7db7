"""The scripted policies and the attacker zoo on hand-built attacker observations.

An attacker observation (body frame): [0:2] the target's (distance, bearing), [2:8] up to three
sensed defenders' (distance, bearing) nearest first (zeros when none), [8:10] the APF action.
A positive bearing is to the left; an action pair (left, right) with left > right turns toward
it (the steering law of `force_to_thrust`).
"""

import numpy as np
import pytest
from arboids.envs import core
from arboids.envs.config import EnvConfig
from arboids.envs.rollout import play
from arboids.envs.scripted import (
    SCRIPTED,
    ZOO,
    ScriptedController,
    check_params,
    parse_spec,
    steer,
)


def attacker_obs(target=(40.0, 0.0), defenders=()) -> np.ndarray:
    row = np.zeros((1, 10), np.float32)
    row[0, 0:2] = target
    for slot, (distance, bearing) in enumerate(defenders):
        row[0, 2 + 2 * slot:4 + 2 * slot] = distance, bearing
    return row


def actions(kind: str, obs: np.ndarray, **params: float) -> np.ndarray:
    controller = ScriptedController(kind, params)
    return controller(obs, controller.draw(np.random.default_rng(0), obs.shape[0]))[0]


def turn_of(action: np.ndarray) -> float:
    """> 0 for a turn toward positive bearings: the left propeller pushes harder."""
    return float(action[0] - action[1])


def test_steering_goes_straight_on_a_zero_bearing_and_turns_toward_a_bearing():
    ahead, left, right = steer(np.array([0.0, 1.0, -1.0]))
    assert ahead[0] == ahead[1] == pytest.approx(1.0)  # both propellers at full forward thrust
    assert turn_of(left) > 0 > turn_of(right)
    assert np.all(np.abs(steer(np.linspace(-4, 4, 50))) <= 1.0)


def test_the_zoo_has_six_or_more_attacker_strategies_each_with_parameters():
    assert len(ZOO) >= 6
    assert all(SCRIPTED[kind].side == "attacker" and SCRIPTED[kind].params for kind in ZOO)


def test_a_rush_heads_for_the_target():
    assert turn_of(actions("rush", attacker_obs((40.0, 0.8)), aim_off=0.0)) > 0
    assert turn_of(actions("rush", attacker_obs((40.0, -0.8)), aim_off=0.0)) < 0
    straight = actions("rush", attacker_obs((40.0, 0.0)), aim_off=0.0, throttle=1.0)
    assert straight == pytest.approx([1.0, 1.0])


def test_an_evader_turns_away_from_a_defender_closing_in():
    # Target dead ahead, a defender 6 m away slightly to the left: bend right, the harder the
    # closer it is; out of its trigger range it goes straight.
    close = turn_of(actions("evade", attacker_obs((40.0, 0.0), [(6.0, 0.2)]), trigger=12.0,
                            angle=1.5))
    far = turn_of(actions("evade", attacker_obs((40.0, 0.0), [(11.0, 0.2)]), trigger=12.0,
                          angle=1.5))
    assert close < far < 0
    assert turn_of(actions("evade", attacker_obs((40.0, 0.0), [(6.0, -0.2)]), trigger=12.0,
                           angle=1.5)) > 0
    assert turn_of(actions("evade", attacker_obs((40.0, 0.0)), trigger=12.0, angle=1.5)) == 0


def test_an_orbiter_circles_while_blocked_and_dives_when_the_way_is_clear():
    blocked = attacker_obs((25.0, 0.0), [(10.0, 0.1)])
    assert turn_of(actions("orbit", blocked, radius=25.0, direction=1.0, cone=0.8)) > 0.5
    assert turn_of(actions("orbit", blocked, radius=25.0, direction=-1.0, cone=0.8)) < -0.5
    clear = attacker_obs((25.0, 0.0), [(10.0, 2.5)])  # a defender behind it
    assert turn_of(actions("orbit", clear, radius=25.0, direction=1.0, cone=0.8)) == 0


def test_a_feint_aims_beside_the_target_then_commits():
    far, near = attacker_obs((60.0, 0.0)), attacker_obs((20.0, 0.0))
    assert turn_of(actions("feint", far, offset=25.0, commit=30.0, side=1.0)) > 0
    assert turn_of(actions("feint", far, offset=25.0, commit=30.0, side=-1.0)) < 0
    assert turn_of(actions("feint", near, offset=25.0, commit=30.0, side=1.0)) == 0


def test_a_juke_sidesteps_only_inside_its_trigger():
    outside = attacker_obs((40.0, 0.0), [(12.0, 0.1)])
    inside = attacker_obs((40.0, 0.0), [(7.0, 0.1)])
    assert turn_of(actions("juke", outside, trigger=9.0, angle=1.6)) == 0
    assert turn_of(actions("juke", inside, trigger=9.0, angle=1.6)) < -0.5


def test_a_lure_creeps_in_its_band_sidesteps_inside_its_trigger_and_runs_once_past():
    lure = dict(standoff=50.0, commit=25.0, creep=0.05, trigger=13.0, angle=1.6)
    far, waiting = attacker_obs((60.0, 0.0)), attacker_obs((40.0, 0.0))
    assert actions("lure", far, **lure) == pytest.approx([1.0, 1.0])  # full ahead until the band
    creeping = actions("rush", waiting, throttle=0.05, aim_off=0.0)  # straight on, barely moving
    assert actions("lure", waiting, **lure) == pytest.approx(creeping)
    coming = attacker_obs((40.0, 0.0), [(14.5, 0.1)])  # a defender ahead, outside the trigger
    assert actions("lure", coming, **lure) == pytest.approx(creeping)
    close = actions("lure", attacker_obs((40.0, 0.0), [(8.0, 0.1)]), **lure)
    assert turn_of(close) < -0.5 and close.max() == pytest.approx(1.0)  # away from it, at full thrust
    past = attacker_obs((40.0, 0.0), [(14.0, 2.5)])  # the defender is behind it now: run
    assert actions("lure", past, **lure) == pytest.approx([1.0, 1.0])
    assert actions("lure", attacker_obs((20.0, 0.0)), **lure) == pytest.approx([1.0, 1.0])


def test_a_repulse_field_pushes_away_from_a_defender_ahead():
    ahead_left = attacker_obs((40.0, 0.0), [(8.0, 0.3)])
    assert turn_of(actions("repulse", ahead_left, attraction=0.1, gain=3000.0, reach=14.0)) < 0
    assert turn_of(actions("repulse", attacker_obs((40.0, 0.0)), attraction=0.1, gain=3000.0,
                           reach=14.0)) == 0


def test_parameters_are_drawn_per_episode_within_their_ranges_and_fixed_ones_stay():
    controller = ScriptedController("weave", {"amplitude": 0.7, "wavelength": [10.0, 12.0]})
    params = controller.draw(np.random.default_rng(1), 500)
    assert params.shape == (500, 3)
    assert np.all(params[:, 0] == 0.7)
    assert params[:, 1].min() >= 10.0 and params[:, 1].max() <= 12.0 and params[:, 1].std() > 0.3


@pytest.mark.parametrize("spec, message", [
    ("weave:volume=3", "no parameter 'volume'"),
    ("weave:amplitude", "NAME=NUMBER"),
    ("weave:amplitude=loud", "NAME=NUMBER"),
    ("weave:amplitude=2..1", "low <= high"),
    ("weave:amplitude=nan", "finite"),
    ("sprint", "unknown scripted kind"),
])
def test_bad_specs_are_refused_with_the_rule(spec, message):
    with pytest.raises(ValueError, match=message):
        parse_spec(spec)


def test_a_spec_reads_fixed_values_and_ranges():
    assert parse_spec("weave:amplitude=0.9, wavelength=8..12") == (
        "weave", {"amplitude": 0.9, "wavelength": (8.0, 12.0)})
    assert check_params("apf", {}) == {}


@pytest.mark.parametrize("kind", ZOO)
def test_every_zoo_attacker_plays_whole_episodes_the_same_way_from_a_seed(kind):
    cfg = EnvConfig(horizon_s=6.0)
    first, again = (play(cfg, ScriptedController("boids"), ScriptedController(kind), 16, seed=4)
                    for _ in range(2))
    np.testing.assert_array_equal(first, again)
    _, obs = core.reset(cfg, np.random.default_rng(0), 32)
    controller = ScriptedController(kind)
    acted = controller(obs.attacker, controller.draw(np.random.default_rng(0), 32))
    assert acted.shape == (32, 2) and np.all(np.abs(acted) <= 1.0)


def test_parameter_draws_leave_the_simulators_stream_as_it_was():
    # APF as a scripted controller (drawing an empty parameter row per episode) plays exactly the
    # episodes of a plain callable that reads the same action, so the zoo's draws come from a
    # stream of their own and results without zoo members are unchanged.
    cfg = EnvConfig(horizon_s=6.0)
    scripted = play(cfg, ScriptedController("boids"), ScriptedController("apf"), 32, seed=9)
    plain = play(cfg, ScriptedController("boids"), lambda obs: obs[:, 8:10], 32, seed=9)
    np.testing.assert_array_equal(scripted, plain)
