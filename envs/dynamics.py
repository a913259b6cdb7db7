"""WAM-V boat dynamics (planar 3-DoF, Fossen ch. 6), batched over any leading axes.

Body velocity relative to the water is nu_r = (u, v, r). The ground velocity adds the current.
    M nu_r' = tau - C_RB(nu) nu - C_A(nu_r) nu_r - D nu_r - D_n(nu_r) nu_r
M is constant and diagonal, so the solve is three divisions.
"""

from __future__ import annotations

import numpy as np

DT = 0.05  # integration step (s)
SUBSTEPS = 4  # per 0.2-s action

MASS = 400.0
I_ZZ = 450.0
HALF_BEAM = 1.25  # moment arm of each propeller (m)
X_UDOT, Y_VDOT, N_RDOT = 20.0, 0.0, -980.0
X_U, Y_V, N_R = -100.0, -100.0, -980.0
X_UU, Y_VV, N_RR = -150.0, -150.0, -950.0

# M = M_RB + M_A with M_A = -diag(X_udot, Y_vdot, N_rdot).
M_U = MASS - X_UDOT
M_V = MASS - Y_VDOT
M_R = I_ZZ - N_RDOT

# Defender propeller limits (N); an attacker's are these times its agility.
TAU_MIN = -500.0
TAU_MAX = 1000.0


def thrust_from_action(action: np.ndarray, agility: np.ndarray | float) -> np.ndarray:
    """Policy action in [-1, 1] per propeller -> thrust (N), clipped to the boat's limits."""
    agility = np.asarray(agility, dtype=np.float64)[..., None]
    thrust = agility * (750.0 * action + 250.0)
    return np.clip(thrust, agility * TAU_MIN, agility * TAU_MAX)


def action_from_thrust(thrust: np.ndarray, agility: np.ndarray | float) -> np.ndarray:
    """Inverse of `thrust_from_action` on the boat's thrust range."""
    agility = np.asarray(agility, dtype=np.float64)[..., None]
    return (thrust / agility - 250.0) / 750.0


def accelerations(u, v, r, ug, vg, rg, thrust_l, thrust_r):
    """(u', v', r') for relative velocity (u, v, r) and ground velocity (ug, vg, rg), body axes."""
    tau_x = thrust_l + thrust_r
    tau_n = (thrust_l - thrust_r) * HALF_BEAM
    # Rigid-body Coriolis acts on the ground velocity, added-mass Coriolis on the relative one.
    coriolis_x = -MASS * vg * rg + Y_VDOT * v * r
    coriolis_y = MASS * ug * rg - X_UDOT * u * r
    coriolis_n = (X_UDOT - Y_VDOT) * u * v
    damping_x = -(X_U + X_UU * np.abs(u)) * u
    damping_y = -(Y_V + Y_VV * np.abs(v)) * v
    damping_n = -(N_R + N_RR * np.abs(r)) * r
    return (
        (tau_x - coriolis_x - damping_x) / M_U,
        (-coriolis_y - damping_y) / M_V,
        (tau_n - coriolis_n - damping_n) / M_R,
    )


def integrate(x, y, psi, u, v, r, current_x, current_y, current_r, thrust_l, thrust_r):
    """Advance one action (four explicit-Euler substeps) under constant thrust and current.

    Position (x, y) and heading psi are world-frame; (u, v, r) is the velocity relative to the
    water in body axes; the current offsets the ground velocity in world axes. Any shape.
    """
    for _ in range(SUBSTEPS):
        cos, sin = np.cos(psi), np.sin(psi)
        ground_x = cos * u - sin * v + current_x
        ground_y = sin * u + cos * v + current_y
        ground_r = r + current_r
        ug = cos * ground_x + sin * ground_y
        vg = -sin * ground_x + cos * ground_y
        du, dv, dr = accelerations(u, v, r, ug, vg, ground_r, thrust_l, thrust_r)
        x = x + DT * ground_x
        y = y + DT * ground_y
        psi = psi + DT * ground_r
        u, v, r = u + DT * du, v + DT * dv, r + DT * dr
    return x, y, wrap_angle(psi), u, v, r


def wrap_angle(angle: np.ndarray) -> np.ndarray:
    """Wrap to [-pi, pi)."""
    return (angle + np.pi) % (2.0 * np.pi) - np.pi
