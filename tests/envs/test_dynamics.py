"""Boat dynamics against analytic steady states, and the action <-> thrust mapping."""

import numpy as np
import pytest
from arboids.envs import dynamics as D


def run_to_steady_state(thrust_l, thrust_r, actions=400):
    shape = (1, 1)
    state = [np.zeros(shape) for _ in range(6)]  # x, y, psi, u, v, r
    calm = np.zeros(shape)
    for _ in range(actions):
        state = D.integrate(*state, calm, calm, calm, np.full(shape, thrust_l), np.full(shape, thrust_r))
    return state


def test_full_forward_thrust_reaches_the_analytic_surge_speed():
    # 2 tau_max = -X_u u - X_uu u^2
    a, b, c = -D.X_UU, -D.X_U, -2 * D.TAU_MAX
    expected = (-b + np.sqrt(b * b - 4 * a * c)) / (2 * a)
    _, _, _, u, v, r = run_to_steady_state(D.TAU_MAX, D.TAU_MAX)
    assert expected == pytest.approx(10 / 3)
    assert u[0, 0] == pytest.approx(expected, rel=1e-6)
    assert abs(v[0, 0]) < 1e-12 and abs(r[0, 0]) < 1e-12


@pytest.mark.parametrize("force", [100.0, 400.0, 1000.0])
def test_pure_thrust_difference_reaches_the_analytic_yaw_rate(force):
    # (F_l - F_r) beam/2 = -N_r r - N_rr r|r| with no surge
    a, b, c = -D.N_RR, -D.N_R, -2 * force * D.HALF_BEAM
    expected = (-b + np.sqrt(b * b - 4 * a * c)) / (2 * a)
    _, _, _, u, _, r = run_to_steady_state(force, -force)
    assert r[0, 0] == pytest.approx(expected, rel=1e-6)
    assert abs(u[0, 0]) < 1e-9


def test_turning_while_moving_sways_and_turns_towards_the_weaker_propeller():
    _, _, psi, u, v, r = run_to_steady_state(D.TAU_MAX, 0.0, actions=3)
    assert r[0, 0] > 0 and u[0, 0] > 0
    assert v[0, 0] != 0  # Coriolis couples surge and yaw into sway


@pytest.mark.parametrize("agility", [1.0, 1.5, 2.0, 3.7])
def test_action_thrust_round_trip_at_any_agility(agility):
    action = np.linspace(-1, 1, 41)
    thrust = D.thrust_from_action(action, agility)
    assert thrust.min() == pytest.approx(D.TAU_MIN * agility)
    assert thrust.max() == pytest.approx(D.TAU_MAX * agility)
    np.testing.assert_allclose(D.action_from_thrust(thrust, agility), action, atol=1e-12)


def test_thrust_is_clipped_to_the_boat_limits():
    thrust = D.thrust_from_action(np.array([-3.0, 3.0]), 2.0)
    np.testing.assert_array_equal(thrust, [2 * D.TAU_MIN, 2 * D.TAU_MAX])


def test_current_drifts_a_boat_at_rest():
    zeros = np.zeros((1, 1))
    x, y, psi, u, v, r = D.integrate(zeros, zeros, zeros, zeros, zeros, zeros,
                                     np.full((1, 1), 0.5), np.full((1, 1), -0.25), zeros, zeros, zeros)
    assert (x[0, 0], y[0, 0]) == pytest.approx((0.5 * 0.2, -0.25 * 0.2))
    assert (u[0, 0], v[0, 0], r[0, 0], psi[0, 0]) == (0.0, 0.0, 0.0, 0.0)
    *_, psi, _, _, r = D.integrate(zeros, zeros, zeros, zeros, zeros, zeros, zeros, zeros,
                                   np.full((1, 1), 0.1), zeros, zeros)
    assert psi[0, 0] == pytest.approx(0.1 * 0.2)
