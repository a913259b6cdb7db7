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
The Boids forces are the weighted ones the Boids controller sums.
"""

from __future__ import annotations

import numpy as np

from .controllers import apf_force, boids_forces, force_to_thrust
from .dynamics import action_from_thrust, wrap_angle
from .jit import kernel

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


def defender_obs_dim(n_defenders: int) -> int:
    return S_D_START + 2 * (n_defenders - 1)


def n_teammates(obs_dim: int) -> int:
    """Team size minus one, read back from a defender observation's length."""
    return (obs_dim - S_D_START) // 2


@kernel
def defender_observations(x, y, psi, vel_x, vel_y, s_at_noise, noise_distance, noise_bearing,
                          paper_form):
    """(B, n, 14 + 2(n-1)) float32 observations of the n defenders of every environment.

    x, y, psi, vel_x, vel_y: (B, N) world-frame poses and ground velocities, attacker last;
    s_at_noise: (B, n, 6) standard normals, scaled by noise_distance / noise_bearing.
    """
    batch, n = x.shape[0], x.shape[1] - 1
    obs = np.zeros((batch, n, S_D_START + 2 * (n - 1)), dtype=np.float32)
    forces = np.empty((n, 4, 2))
    for b in range(batch):
        ax, ay = x[b, n], y[b, n]
        boids_forces(x[b, :n], y[b, :n], vel_x[b, :n], vel_y[b, :n], ax, ay, paper_form, forces)
        attacker_speed = np.hypot(vel_x[b, n], vel_y[b, n])
        attacker_course = np.arctan2(vel_y[b, n], vel_x[b, n])
        for i in range(n):
            row, heading = obs[b, i], psi[b, i]
            noise = s_at_noise[b, i]
            row[0] = abs(np.hypot(x[b, i], y[b, i]) + noise_distance * noise[0])
            row[1] = wrap_angle(np.arctan2(-y[b, i], -x[b, i]) - heading + noise_bearing * noise[1])
            row[2] = abs(np.hypot(ax - x[b, i], ay - y[b, i]) + noise_distance * noise[2])
            row[3] = wrap_angle(np.arctan2(ay - y[b, i], ax - x[b, i]) - heading + noise_bearing * noise[3])
            row[4] = attacker_speed
            row[5] = wrap_angle(attacker_course - heading + noise_bearing * noise[5])
            total_x, total_y = 0.0, 0.0
            for f in range(4):
                fx, fy = forces[i, f, 0], forces[i, f, 1]
                total_x += fx
                total_y += fy
                if f < 3:  # separation, alignment, cohesion; attraction is in s_AT already
                    row[6 + 2 * f] = np.hypot(fx, fy)
                    row[7 + 2 * f] = wrap_angle(np.arctan2(fy, fx) - heading)
            left, right = force_to_thrust(total_x, total_y, heading, 1.0)
            row[12], row[13] = action_from_thrust(left, 1.0), action_from_thrust(right, 1.0)
            col = S_D_START
            for j in range(n):
                if j == i:
                    continue
                dx, dy = x[b, j] - x[b, i], y[b, j] - y[b, i]
                row[col] = np.hypot(dx, dy)
                row[col + 1] = wrap_angle(np.arctan2(dy, dx) - heading)
                col += 2
    return obs


@kernel
def attacker_observations(x, y, psi, agility, apf_noise_x, apf_noise_y):
    """(B, 10) float32 attacker observations; x, y, psi: (B, N) with the attacker last."""
    batch, n = x.shape[0], x.shape[1] - 1
    obs = np.zeros((batch, ATTACKER_OBS_DIM), dtype=np.float32)
    dist = np.empty(n)
    taken = np.empty(n, dtype=np.bool_)
    for b in range(batch):
        ax, ay, heading = x[b, n], y[b, n], psi[b, n]
        obs[b, 0] = np.hypot(ax, ay)
        obs[b, 1] = wrap_angle(np.arctan2(-ay, -ax) - heading)
        for j in range(n):
            dist[j] = np.hypot(x[b, j] - ax, y[b, j] - ay)
        taken[:] = False
        for slot in range(min(ATTACKER_SENSED, n)):
            j = -1  # the nearest defender not listed yet; ties go to the lower index
            for k in range(n):
                if not taken[k] and (j < 0 or dist[k] < dist[j]):
                    j = k
            taken[j] = True
            if dist[j] < ATTACKER_SENSING_RANGE:
                obs[b, 2 + 2 * slot] = dist[j]
                obs[b, 3 + 2 * slot] = wrap_angle(np.arctan2(y[b, j] - ay, x[b, j] - ax) - heading)
        fx, fy = apf_force(ax, ay, x[b, :n], y[b, :n], apf_noise_x[b], apf_noise_y[b])
        left, right = force_to_thrust(fx, fy, heading, agility[b])
        obs[b, 8] = action_from_thrust(left, agility[b])
        obs[b, 9] = action_from_thrust(right, agility[b])
    return obs
