"""Per-step rewards (SPEC section 5): per defender main / formation / collision, and the attacker's."""

from __future__ import annotations

import numpy as np

from .outcomes import CAPTURE_RADIUS, Outcome

_EPS = 1e-9
CAPTURE_REWARD = 100.0
ASSIST_REWARD = 50.0
ASSIST_RADIUS = 3 * CAPTURE_RADIUS
BREACH_PENALTY = -100.0
COLLISION_PENALTY = -50.0
ATTACKER_SENSING = 15.0


def defender_rewards(outcome, defender_attacker_dist, collided, to_attacker_x, to_attacker_y,
                     attacker_x, attacker_y):
    """Reward components, each (B, n): main, formation, collision.

    to_attacker_x/y: (B, n) vectors from each defender to the attacker.
    """
    n = defender_attacker_dist.shape[-1]
    lost = np.isin(outcome, (Outcome.BREACH, Outcome.PASSED))[:, None]
    captured = (outcome == Outcome.CAPTURE)[:, None]
    capture_share = np.where(
        defender_attacker_dist <= CAPTURE_RADIUS,
        CAPTURE_REWARD,
        np.where(defender_attacker_dist <= ASSIST_RADIUS, ASSIST_REWARD, 0.0),
    )
    main = np.where(lost, BREACH_PENALTY, np.where(captured, capture_share, 0.0))

    # Formation: defenders should sit between target and attacker, spread around it.
    unit = np.maximum(defender_attacker_dist, _EPS)
    sum_x = (to_attacker_x / unit).sum(-1)
    sum_y = (to_attacker_y / unit).sum(-1)
    sum_norm = np.hypot(sum_x, sum_y)
    attacker_range = np.maximum(np.hypot(attacker_x, attacker_y), _EPS)
    alignment = (attacker_x * sum_x + attacker_y * sum_y) / (attacker_range * np.maximum(sum_norm, _EPS))
    formation = np.broadcast_to((0.5 * alignment - sum_norm / n)[:, None], main.shape)

    collision = np.where(collided, COLLISION_PENALTY, 0.0)
    return {"main": main, "formation": formation, "collision": collision}


def attacker_reward(outcome, nearest_defender, attacker_x, attacker_y, attacker_psi):
    """Release attacker reward (B,): proximity penalty, heading bonus, range penalty, terminal."""
    near = nearest_defender < ATTACKER_SENSING
    proximity = np.where(near, -5.0 / np.maximum(nearest_defender, _EPS), 0.0)
    heading_error = np.arctan2(-attacker_y, -attacker_x) - attacker_psi
    terminal = np.select(
        [outcome == Outcome.BREACH, outcome == Outcome.CAPTURE], [100.0, -100.0], 0.0
    )
    return proximity + 0.5 * np.cos(heading_error) - 0.1 * np.hypot(attacker_x, attacker_y) + terminal
