"""Observations (SPEC section 4), all as (distance, bearing) pairs in the observer's body frame.

Defender row, length 14 + 2 (n - 1):
    [0:6]   s_AT    target (d, phi), attacker (d, phi), attacker velocity (speed, direction)
    [6:14]  s_Boids separation, alignment, cohesion as (magnitude, direction), then a_Boids (2)
    [14:]   s_D     (d, phi) of each teammate, in index order
Attacker row, length 10:
    [0:2]   target (d, phi)
    [2:8]   (d, phi) of up to 3 nearest defenders within 15 m, nearest first; zeros otherwise
    [8:10]  privileged: the APF action a_APF, for the scripted attacker (learned ones ignore it)
Distances in m, speeds in m/s, angles in rad wrapped to [-pi, pi), actions in [-1, 1].
"""

from __future__ import annotations

import numpy as np

from .dynamics import wrap_angle

S_AT = slice(0, 6)
S_BOIDS = slice(6, 14)
A_BOIDS = slice(12, 14)
S_D_START = 14
ATTACKER_TARGET = slice(0, 2)
ATTACKER_DEFENDERS = slice(2, 8)
A_APF = slice(8, 10)
ATTACKER_OBS_DIM = 10
ATTACKER_SENSED = 3
ATTACKER_SENSING_RANGE = 15.0
# s_AT entries that get distance / bearing noise (speed gets none).
_S_AT_DISTANCES = np.array([1.0, 0.0, 1.0, 0.0, 0.0, 0.0])
_S_AT_BEARINGS = np.array([0.0, 1.0, 0.0, 1.0, 0.0, 1.0])


def defender_obs_dim(n_defenders: int) -> int:
    return S_D_START + 2 * (n_defenders - 1)


def n_teammates(obs_dim: int) -> int:
    """Team size minus one, read back from a defender observation's length."""
    return (obs_dim - S_D_START) // 2


def teammate_index(n: int) -> np.ndarray:
    """(n, n-1) indices of each defender's teammates."""
    return np.array([[j for j in range(n) if j != i] for i in range(n)], dtype=np.intp).reshape(n, n - 1)


def polar(dx, dy, heading):
    """(distance, bearing relative to heading) of vectors (dx, dy)."""
    return np.hypot(dx, dy), wrap_angle(np.arctan2(dy, dx) - heading)


def defender_observation(x, y, psi, vel_x, vel_y, attacker_x, attacker_y, attacker_vx,
                         attacker_vy, boids, a_boids, s_at_noise, noise_distance, noise_bearing):
    """(B, n, 14 + 2(n-1)) defender observations; world-frame inputs of shape (B, n) / (B,)."""
    n = x.shape[-1]
    target = polar(-x, -y, psi)
    attacker = polar(attacker_x[:, None] - x, attacker_y[:, None] - y, psi)
    speed = np.broadcast_to(np.hypot(attacker_vx, attacker_vy)[:, None], x.shape)
    direction = wrap_angle(np.arctan2(attacker_vy, attacker_vx)[:, None] - psi)
    s_at = np.stack([*target, *attacker, speed, direction], -1)
    s_at = s_at + s_at_noise * (noise_distance * _S_AT_DISTANCES + noise_bearing * _S_AT_BEARINGS)
    s_at[..., 1::2] = wrap_angle(s_at[..., 1::2])
    s_at[..., 0] = np.abs(s_at[..., 0])
    s_at[..., 2] = np.abs(s_at[..., 2])

    parts = [s_at]
    for name in ("separation", "alignment", "cohesion"):
        fx, fy = boids[name]
        parts.append(np.stack(polar(fx, fy, psi), -1))
    parts.append(a_boids)
    if n > 1:
        others = teammate_index(n)
        rows = np.arange(n)[:, None]
        dx = x[:, others] - x[:, rows]
        dy = y[:, others] - y[:, rows]
        dist, bearing = polar(dx, dy, psi[:, :, None])
        parts.append(np.stack([dist, bearing], -1).reshape(*x.shape, 2 * (n - 1)))
    return np.concatenate(parts, -1).astype(np.float32)


def attacker_observation(attacker_x, attacker_y, attacker_psi, defender_x, defender_y, a_apf):
    """(B, 10) attacker observations."""
    batch, n = defender_x.shape
    target = np.stack(polar(-attacker_x, -attacker_y, attacker_psi), -1)
    dist, bearing = polar(defender_x - attacker_x[:, None], defender_y - attacker_y[:, None],
                          attacker_psi[:, None])
    k = min(ATTACKER_SENSED, n)
    nearest = np.argsort(dist, axis=-1, kind="stable")[:, :k]
    dist = np.take_along_axis(dist, nearest, -1)
    bearing = np.take_along_axis(bearing, nearest, -1)
    seen = dist < ATTACKER_SENSING_RANGE
    sensed = np.zeros((batch, ATTACKER_SENSED, 2))
    sensed[:, :k, 0] = np.where(seen, dist, 0.0)
    sensed[:, :k, 1] = np.where(seen, bearing, 0.0)
    return np.concatenate([target, sensed.reshape(batch, -1), a_apf], -1).astype(np.float32)
