"""How an episode ends (SPEC section 1): breach, collision, capture, timeout.

Priority on one step: breach, then collision, then capture, then (release rule) passed, then
timeout. Defenders succeed on capture or timeout.
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np

from .jit import kernel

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


OUTCOME_NAMES = [o.name.lower() for o in Outcome]
_BREACH, _COLLISION, _CAPTURE, _PASSED, _TIMEOUT = 1, 2, 3, 4, 5  # compiled-code copies


@kernel
def judge(x, y, t, horizon, release_rule):
    """Outcome code (B,) and which defenders collided (B, n), for the state after a step.

    x, y: (B, N) positions with the attacker last; t: (B,) actions taken so far.
    """
    batch, n = x.shape[0], x.shape[1] - 1
    outcome = np.zeros(batch, dtype=np.int8)
    collided = np.zeros((batch, n), dtype=np.bool_)
    for b in range(batch):
        ax, ay = x[b, n], y[b, n]
        attacker_range = np.hypot(ax, ay)
        captured = False
        closest_defender_range = np.inf
        for i in range(n):
            if np.hypot(ax - x[b, i], ay - y[b, i]) < CAPTURE_RADIUS:
                captured = True
            closest_defender_range = min(closest_defender_range, np.hypot(x[b, i], y[b, i]))
            for j in range(i + 1, n):
                if np.hypot(x[b, i] - x[b, j], y[b, i] - y[b, j]) <= COLLISION_DISTANCE:
                    collided[b, i] = collided[b, j] = True
        if attacker_range <= TARGET_RADIUS:
            outcome[b] = _BREACH
        elif collided[b].any():
            outcome[b] = _COLLISION
        elif captured:
            outcome[b] = _CAPTURE
        elif release_rule and attacker_range < closest_defender_range:
            outcome[b] = _PASSED
        elif t[b] >= horizon:
            outcome[b] = _TIMEOUT
    return outcome, collided


def defenders_win(outcome):
    return np.isin(outcome, (Outcome.CAPTURE, Outcome.TIMEOUT))
