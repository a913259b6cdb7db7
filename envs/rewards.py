"""Per-step rewards (SPEC section 5): per defender main / formation / collision, and the attacker's."""

from __future__ import annotations

import numpy as np

from .jit import kernel
from .outcomes import _BREACH, _CAPTURE, _PASSED, CAPTURE_RADIUS

EPS = 1e-9
CAPTURE_REWARD = 100.0
ASSIST_REWARD = 50.0
ASSIST_RADIUS = 3 * CAPTURE_RADIUS
BREACH_PENALTY = -100.0
COLLISION_PENALTY = -50.0
ATTACKER_SENSING = 15.0


@kernel
def defender_rewards(outcome, collided, x, y):
    """(main, formation, collision), each (B, n), for the state after a step.

    main: -100 on breach (or the release rule's pass); at capture +100 for defenders within
    r_cap, +50 for those within 3 r_cap. formation: 0.5 d_TA . d_DA/|d_DA| - |d_DA|/n with
    d_DA the sum of unit vectors defender -> attacker: be between target and attacker, spread.
    collision: -50 for each defender in a collision.
    """
    batch, n = x.shape[0], x.shape[1] - 1
    main = np.zeros((batch, n))
    formation = np.zeros((batch, n))
    collision = np.zeros((batch, n))
    for b in range(batch):
        ax, ay = x[b, n], y[b, n]
        sum_x = sum_y = 0.0
        for i in range(n):
            dx, dy = ax - x[b, i], ay - y[b, i]
            dist = np.hypot(dx, dy)
            sum_x += dx / max(dist, EPS)
            sum_y += dy / max(dist, EPS)
            if outcome[b] == _BREACH or outcome[b] == _PASSED:
                main[b, i] = BREACH_PENALTY
            elif outcome[b] == _CAPTURE:
                if dist <= CAPTURE_RADIUS:
                    main[b, i] = CAPTURE_REWARD
                elif dist <= ASSIST_RADIUS:
                    main[b, i] = ASSIST_REWARD
            if collided[b, i]:
                collision[b, i] = COLLISION_PENALTY
        sum_norm = np.hypot(sum_x, sum_y)
        attacker_range = max(np.hypot(ax, ay), EPS)
        alignment = (ax * sum_x + ay * sum_y) / (attacker_range * max(sum_norm, EPS))
        formation[b, :] = 0.5 * alignment - sum_norm / n
    return main, formation, collision


@kernel
def attacker_reward(outcome, x, y, psi, range_weight):
    """Release attacker reward (B,): proximity penalty, heading bonus, range penalty
    (-range_weight |x_A|; the release's weight is 0.1), terminal."""
    batch, n = x.shape[0], x.shape[1] - 1
    reward = np.zeros(batch)
    for b in range(batch):
        ax, ay = x[b, n], y[b, n]
        nearest = np.inf
        for i in range(n):
            nearest = min(nearest, np.hypot(ax - x[b, i], ay - y[b, i]))
        if nearest < ATTACKER_SENSING:
            reward[b] -= 5.0 / max(nearest, EPS)
        reward[b] += 0.5 * np.cos(np.arctan2(-ay, -ax) - psi[b, n]) - range_weight * np.hypot(ax, ay)
        if outcome[b] == _BREACH:
            reward[b] += 100.0
        elif outcome[b] == _CAPTURE:
            reward[b] -= 100.0
    return reward
