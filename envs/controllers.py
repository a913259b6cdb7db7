"""Scripted controllers: Boids for the defenders, APF for the attacker (SPEC section 3).

Each works on world-frame component arrays with a leading batch axis and returns forces; the
shared `force_to_thrust` turns a force into propeller thrusts for a boat of given limits.
"""

from __future__ import annotations

import numpy as np

from .dynamics import TAU_MAX, TAU_MIN

K_SEP, K_ALI, K_COH, K_ATT = 10.0, 0.1, 0.1, 0.5
NEIGHBOUR_RADIUS = 15.0
SEPARATION_OFFSET = 3.5  # release form: distance at which separation diverges (m)

APF_ATTRACTION = 0.1
APF_OBSTACLE_RADIUS = 8.0
APF_INFLUENCE = 50.0
APF_GAIN = 3000.0
APF_MIN_DISTANCE = 0.1

TURN_GAIN = 0.75
_EPS = 1e-9


def force_to_thrust(fx, fy, psi, agility=1.0):
    """Steer along force (fx, fy): returns (left, right) thrust (N) within the boat's limits."""
    norm = np.maximum(np.hypot(fx, fy), _EPS)
    cos, sin = np.cos(psi), np.sin(psi)
    body_x = (cos * fx + sin * fy) / norm
    body_y = (-sin * fx + cos * fy) / norm
    turn = np.arctan2(body_y, body_x)
    tau_max, tau_min = TAU_MAX * agility, TAU_MIN * agility
    left = np.clip((body_x + TURN_GAIN * turn) * tau_max, tau_min, tau_max)
    right = np.clip((body_x - TURN_GAIN * turn) * tau_max, tau_min, tau_max)
    return left, right


def boids_forces(x, y, vel_x, vel_y, attacker_x, attacker_y, form="release"):
    """Weighted Boids forces on each defender.

    x, y, vel_x, vel_y: (B, n) defender positions and ground velocities; attacker_x/y: (B,).
    Returns a dict of (B, n) component pairs: separation, alignment, cohesion, attraction
    (each already multiplied by its weight) and their sum, total.
    """
    n = x.shape[-1]
    dx = x[:, :, None] - x[:, None, :]  # [b, i, j] = x_i - x_j
    dy = y[:, :, None] - y[:, None, :]
    dist = np.hypot(dx, dy)
    neighbour = (dist < NEIGHBOUR_RADIUS) & ~np.eye(n, dtype=bool)
    if form == "release":
        scale = neighbour / np.maximum(dist - SEPARATION_OFFSET, 0.01) ** 2
        sep_x, sep_y = (scale * dx).sum(-1), (scale * dy).sum(-1)
        ali_x = np.broadcast_to(vel_x.mean(-1, keepdims=True), x.shape)
        ali_y = np.broadcast_to(vel_y.mean(-1, keepdims=True), x.shape)
        coh_x = x.mean(-1, keepdims=True) - x
        coh_y = y.mean(-1, keepdims=True) - y
    else:  # paper eqs. 9-12: unit-vector separation, neighbour means
        scale = neighbour / np.maximum(dist, _EPS)
        sep_x, sep_y = (scale * dx).sum(-1), (scale * dy).sum(-1)
        count = neighbour.sum(-1)
        has = count > 0
        inv = np.where(has, 1.0 / np.maximum(count, 1), 0.0)
        ali_x = np.where(has, (neighbour * vel_x[:, None, :]).sum(-1) * inv - vel_x, 0.0)
        ali_y = np.where(has, (neighbour * vel_y[:, None, :]).sum(-1) * inv - vel_y, 0.0)
        coh_x = np.where(has, (neighbour * x[:, None, :]).sum(-1) * inv - x, 0.0)
        coh_y = np.where(has, (neighbour * y[:, None, :]).sum(-1) * inv - y, 0.0)
    forces = {
        "separation": (K_SEP * sep_x, K_SEP * sep_y),
        "alignment": (K_ALI * ali_x, K_ALI * ali_y),
        "cohesion": (K_COH * coh_x, K_COH * coh_y),
        "attraction": (K_ATT * (attacker_x[:, None] - x), K_ATT * (attacker_y[:, None] - y)),
    }
    forces["total"] = (
        sum(f[0] for f in forces.values()),
        sum(f[1] for f in forces.values()),
    )
    return forces


def apf_force(attacker_x, attacker_y, defender_x, defender_y, noise_x, noise_y):
    """Artificial-potential-field force on the attacker, (B,) components.

    Defenders are obstacles taken in index order; the influence radius shrinks to each
    obstacle that adds, so obstacle j adds only if it is closer than every earlier one (and
    than 50 m): rho_j = min(50, d_0 .. d_{j-1}), computed with a running minimum.
    """
    away_x = attacker_x[:, None] - defender_x
    away_y = attacker_y[:, None] - defender_y
    centre_dist = np.hypot(away_x, away_y)
    d = np.maximum(centre_dist - APF_OBSTACLE_RADIUS, APF_MIN_DISTANCE)
    earlier = np.concatenate([np.full_like(d[:, :1], APF_INFLUENCE), d[:, :-1]], axis=1)
    rho = np.minimum.accumulate(earlier, axis=1)
    magnitude = np.where(d < rho, APF_GAIN * (1.0 / d - 1.0 / rho) / d**2, 0.0)
    magnitude = magnitude / np.maximum(centre_dist, _EPS)
    fx = -APF_ATTRACTION * attacker_x + (magnitude * away_x).sum(-1) + noise_x
    fy = -APF_ATTRACTION * attacker_y + (magnitude * away_y).sum(-1) + noise_y
    return fx, fy
