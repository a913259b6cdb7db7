"""Scripted controllers: Boids for the defenders, APF for the attacker (SPEC section 3).

Each function works on one environment (1-D arrays over its boats, world frame) and is
compiled with numba; the observation kernels call them for every environment of a batch.
The shared `force_to_thrust` turns a force into propeller thrusts for a boat of given limits.
"""

from __future__ import annotations

import numpy as np

from .dynamics import TAU_MAX, TAU_MIN
from .jit import kernel

K_SEP, K_ALI, K_COH, K_ATT = 10.0, 0.1, 0.1, 0.5
NEIGHBOUR_RADIUS = 15.0
SEPARATION_OFFSET = 3.5  # release form: distance at which separation diverges (m)
SEPARATION_FLOOR = 0.01
BOIDS_FORMS = ("release", "paper")  # index 0 / 1 in the compiled code

APF_ATTRACTION = 0.1
APF_OBSTACLE_RADIUS = 8.0
APF_INFLUENCE = 50.0
APF_GAIN = 3000.0
APF_MIN_DISTANCE = 0.1

TURN_GAIN = 0.75
EPS = 1e-9


@kernel
def force_to_thrust(fx, fy, psi, agility):
    """Steer along force (fx, fy): (left, right) thrust (N) within the boat's limits."""
    norm = max(np.hypot(fx, fy), EPS)
    cos, sin = np.cos(psi), np.sin(psi)
    body_x = (cos * fx + sin * fy) / norm
    body_y = (-sin * fx + cos * fy) / norm
    turn = np.arctan2(body_y, body_x)
    tau_max, tau_min = TAU_MAX * agility, TAU_MIN * agility
    left = min(max((body_x + TURN_GAIN * turn) * tau_max, tau_min), tau_max)
    right = min(max((body_x - TURN_GAIN * turn) * tau_max, tau_min), tau_max)
    return left, right


@kernel
def boids_forces(x, y, vel_x, vel_y, attacker_x, attacker_y, paper_form, forces):
    """Weighted Boids forces on each defender of one environment, written into `forces`.

    x, y, vel_x, vel_y: (n,) positions and ground velocities. forces: an (n, 4, 2) array that
    receives separation, alignment, cohesion, attraction (each times its weight) as world
    vectors; passed in so that a batch reuses one buffer.
    Release form: separation sum_j (x_i - x_j) / max(d_ij - 3.5, 0.01)^2 over neighbours,
    alignment = mean velocity, cohesion = mean position - x_i. Paper form (eqs. 9-12):
    unit-vector separation, neighbour-mean velocity - own, neighbour centroid - x_i.
    """
    n = x.shape[0]
    mean_vx, mean_vy, mean_x, mean_y = vel_x.mean(), vel_y.mean(), x.mean(), y.mean()
    for i in range(n):
        sep_x = sep_y = sum_vx = sum_vy = sum_x = sum_y = 0.0
        count = 0
        for j in range(n):
            if j == i:
                continue
            dx, dy = x[i] - x[j], y[i] - y[j]
            dist = np.hypot(dx, dy)
            if dist >= NEIGHBOUR_RADIUS:
                continue
            count += 1
            if paper_form:
                scale = 1.0 / max(dist, EPS)
            else:
                scale = 1.0 / max(dist - SEPARATION_OFFSET, SEPARATION_FLOOR) ** 2
            sep_x += scale * dx
            sep_y += scale * dy
            sum_vx += vel_x[j]
            sum_vy += vel_y[j]
            sum_x += x[j]
            sum_y += y[j]
        if paper_form:
            if count > 0:
                ali_x, ali_y = sum_vx / count - vel_x[i], sum_vy / count - vel_y[i]
                coh_x, coh_y = sum_x / count - x[i], sum_y / count - y[i]
            else:
                ali_x = ali_y = coh_x = coh_y = 0.0
        else:
            ali_x, ali_y = mean_vx, mean_vy
            coh_x, coh_y = mean_x - x[i], mean_y - y[i]
        forces[i, 0, 0], forces[i, 0, 1] = K_SEP * sep_x, K_SEP * sep_y
        forces[i, 1, 0], forces[i, 1, 1] = K_ALI * ali_x, K_ALI * ali_y
        forces[i, 2, 0], forces[i, 2, 1] = K_COH * coh_x, K_COH * coh_y
        forces[i, 3, 0], forces[i, 3, 1] = K_ATT * (attacker_x - x[i]), K_ATT * (attacker_y - y[i])


@kernel
def apf_force(attacker_x, attacker_y, defender_x, defender_y, noise_x, noise_y):
    """Artificial-potential-field force on the attacker of one environment.

    Defenders are obstacles of radius 8 m taken in index order; the influence radius rho
    starts at 50 m and shrinks to each obstacle that adds, so only successively closer
    obstacles push.
    """
    fx = -APF_ATTRACTION * attacker_x + noise_x
    fy = -APF_ATTRACTION * attacker_y + noise_y
    rho = APF_INFLUENCE
    for j in range(defender_x.shape[0]):
        away_x, away_y = attacker_x - defender_x[j], attacker_y - defender_y[j]
        centre = np.hypot(away_x, away_y)
        d = max(centre - APF_OBSTACLE_RADIUS, APF_MIN_DISTANCE)
        if d < rho:
            push = APF_GAIN * (1.0 / d - 1.0 / rho) / d**2 / max(centre, EPS)
            fx += push * away_x
            fy += push * away_y
            rho = d
    return fx, fy
