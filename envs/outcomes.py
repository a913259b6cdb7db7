"""How an episode ends (SPEC section 1): breach, collision, capture, timeout.

Priority on one step: breach, then collision, then capture, then (release rule) passed, then
timeout. Defenders succeed on capture or timeout.
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np

TARGET_RADIUS = 15.0
CAPTURE_RADIUS = 5.0
COLLISION_DISTANCE = 5.0


class Outcome(IntEnum):
    RUNNING = 0
    BREACH = 1
    COLLISION = 2
    CAPTURE = 3
    PASSED = 4  # release rule: attacker closer to the target than every defender
    TIMEOUT = 5


DEFENDER_WINS = (Outcome.CAPTURE, Outcome.TIMEOUT)
OUTCOME_NAMES = [o.name.lower() for o in Outcome]


def pair_distances(x, y):
    """(B, n, n) distances between defenders."""
    return np.hypot(x[:, :, None] - x[:, None, :], y[:, :, None] - y[:, None, :])


def colliding(pair_dist):
    """(B, n) defenders within the collision distance of another defender."""
    n = pair_dist.shape[-1]
    return ((pair_dist <= COLLISION_DISTANCE) & ~np.eye(n, dtype=bool)).any(-1)


def classify(attacker_range, defender_attacker_dist, defender_range, collided, t, horizon,
             release_rule):
    """Outcome code (B,) for the state reached after a step, in SPEC priority order."""
    breach = attacker_range <= TARGET_RADIUS
    collision = collided.any(-1)
    capture = (defender_attacker_dist < CAPTURE_RADIUS).any(-1)
    passed = release_rule & (attacker_range < defender_range.min(-1))
    timeout = t >= horizon
    return np.select(
        [breach, collision, capture, passed, timeout],
        [Outcome.BREACH, Outcome.COLLISION, Outcome.CAPTURE, Outcome.PASSED, Outcome.TIMEOUT],
        Outcome.RUNNING,
    ).astype(np.int8)


def defenders_win(outcome):
    return np.isin(outcome, DEFENDER_WINS)
