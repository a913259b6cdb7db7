"""Hand-built simulator states for the tests."""

import numpy as np
from arboids.envs import core


def make_state(defenders, attacker, psi=None, agility=2.0, t=0):
    """One-environment State: defenders [(x, y), ...], attacker (x, y), at rest, no current."""
    pos = np.array([*defenders, attacker], dtype=float)
    boats = len(pos)
    zeros = np.zeros((1, boats))
    return core.State(
        x=pos[None, :, 0].copy(), y=pos[None, :, 1].copy(),
        psi=np.zeros((1, boats)) if psi is None else np.array([psi], dtype=float),
        u=zeros.copy(), v=zeros.copy(), r=zeros.copy(),
        current_x=zeros.copy(), current_y=zeros.copy(), current_r=zeros.copy(),
        agility=np.array([agility]), t=np.array([t], dtype=np.int32),
    )
