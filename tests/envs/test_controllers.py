"""Boids, APF and force -> thrust on hand-built states."""

import numpy as np
import pytest
from arboids.envs import controllers as C
from arboids.envs.dynamics import TAU_MAX, TAU_MIN


def test_force_straight_ahead_gives_full_forward_thrust():
    assert C.force_to_thrust(5.0, 0.0, 0.0, 1.0) == pytest.approx((TAU_MAX, TAU_MAX))


def test_force_abeam_turns_with_clipped_thrusts():
    # Heading pi/2, force along world -x: in body axes that is +y (90 degrees off the bow).
    left, right = C.force_to_thrust(-1.0, 0.0, np.pi / 2, 2.0)
    assert left == pytest.approx(2 * TAU_MAX)  # 0.75 * pi/2 * tau_max, clipped
    assert right == pytest.approx(2 * TAU_MIN)


def test_force_at_small_angle_follows_the_formula():
    angle = 0.2
    left, right = C.force_to_thrust(np.cos(angle), np.sin(angle), 0.0, 1.0)
    assert left == pytest.approx(min((np.cos(angle) + 0.75 * angle) * TAU_MAX, TAU_MAX))
    assert right == pytest.approx((np.cos(angle) - 0.75 * angle) * TAU_MAX)


def boids(x, y, vx=None, vy=None, attacker=(50.0, 0.0), paper=False):
    x, y = np.array(x, float), np.array(y, float)
    vx = np.zeros_like(x) if vx is None else np.array(vx, float)
    vy = np.zeros_like(x) if vy is None else np.array(vy, float)
    forces = np.full((len(x), 4, 2), np.nan)
    C.boids_forces(x, y, vx, vy, attacker[0], attacker[1], paper, forces)
    return forces


def test_release_separation_diverges_near_3_5_m_and_stops_at_15_m():
    forces = boids([0.0, 6.0, 40.0], [0.0, 0.0, 0.0])
    # boat 0: pushed away from boat 1 (6 m) by 10 * (-6) / (6 - 3.5)^2; boat 2 is 40 m away.
    assert forces[0, 0] == pytest.approx([10 * -6 / 2.5**2, 0.0])
    assert forces[2, 0] == pytest.approx([0.0, 0.0])


def test_release_alignment_cohesion_attraction():
    forces = boids([0.0, 20.0], [0.0, 0.0], vx=[1.0, 3.0], vy=[0.0, 2.0], attacker=(0.0, 30.0))
    np.testing.assert_allclose(forces[0, 1], [0.1 * 2.0, 0.1 * 1.0])  # mean velocity of all
    np.testing.assert_allclose(forces[0, 2], [0.1 * 10.0, 0.0])  # mean position - own
    np.testing.assert_allclose(forces[1, 3], [0.5 * -20.0, 0.5 * 30.0])  # attacker - own


def test_paper_form_uses_unit_separation_and_neighbour_means():
    forces = boids([0.0, 6.0, 40.0], [0.0, 0.0, 0.0], vx=[1.0, 3.0, 9.0], paper=True)
    np.testing.assert_allclose(forces[0, 0], [-10.0, 0.0])  # unit vector times k_sep
    np.testing.assert_allclose(forces[0, 1], [0.1 * (3.0 - 1.0), 0.0])  # neighbour mean - own
    np.testing.assert_allclose(forces[0, 2], [0.1 * 6.0, 0.0])  # neighbour centroid - own
    np.testing.assert_allclose(forces[2, 1:3], 0.0)  # no neighbours: no alignment / cohesion


def test_apf_far_obstacles_leave_pure_attraction():
    fx, fy = C.apf_force(60.0, 0.0, np.array([0.0]), np.array([0.0]), 0.0, 0.0)
    assert (fx, fy) == pytest.approx((-6.0, 0.0))  # d = 52 m >= rho = 50 m


def test_apf_obstacle_pushes_with_the_potential_gradient():
    fx, fy = C.apf_force(0.0, 30.0, np.array([0.0]), np.array([10.0]), 0.0, 0.0)
    d = 20.0 - 8.0
    assert fx == pytest.approx(0.0)
    assert fy == pytest.approx(-0.1 * 30.0 + 3000 * (1 / d - 1 / 50) / d**2)


def test_apf_only_successively_closer_obstacles_add():
    near, far = (0.0, 20.0), (0.0, 15.0)  # attacker at (0, 30): near d = 2, far d = 7
    alone = C.apf_force(0.0, 30.0, np.array([near[0]]), np.array([near[1]]), 0.0, 0.0)
    near_first = C.apf_force(0.0, 30.0, np.array([near[0], far[0]]), np.array([near[1], far[1]]), 0.0, 0.0)
    far_first = C.apf_force(0.0, 30.0, np.array([far[0], near[0]]), np.array([far[1], near[1]]), 0.0, 0.0)
    assert near_first == pytest.approx(alone)  # the farther one comes later and is skipped

    def push(d, rho):
        return 3000 * (1 / d - 1 / rho) / d**2

    # Taken first, the farther one adds (rho = 50) and shrinks rho to 7 for the nearer one.
    assert far_first[1] == pytest.approx(-0.1 * 30.0 + push(7.0, 50.0) + push(2.0, 7.0))


def test_apf_noise_is_added_to_the_force():
    base = C.apf_force(60.0, 0.0, np.array([0.0]), np.array([0.0]), 0.0, 0.0)
    noisy = C.apf_force(60.0, 0.0, np.array([0.0]), np.array([0.0]), 0.3, -0.2)
    assert noisy == pytest.approx((base[0] + 0.3, base[1] - 0.2))
