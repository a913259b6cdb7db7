"""WAM-V boat dynamics (planar 3-DoF, Fossen ch. 6), batched over any leading axes.

Body velocity relative to the water is nu_r = (u, v, r). The ground velocity nu adds the current.
    M nu_r' = tau - C_RB(nu) nu - C_A(nu_r) nu_r - D nu_r - D_n(nu_r) nu_r
M is constant and diagonal, so the solve is three divisions. The hot loops are compiled with
numba: a loop over boats there costs what one numpy operation costs, at any batch size.
"""

from __future__ import annotations

import numpy as np

from .jit import kernel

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


def thrust_from_action(action: np.ndarray, agility) -> np.ndarray:
    """Policy action in [-1, 1] per propeller -> thrust (N), clipped to the boat's limits.

    agility broadcasts against action (1 for defenders, L_agi for the attacker).
    """
    thrust = agility * (750.0 * action + 250.0)
    return np.clip(thrust, agility * TAU_MIN, agility * TAU_MAX)


@kernel
def action_from_thrust(thrust, agility):
    """Inverse of `thrust_from_action` on the boat's thrust range (scalars or arrays)."""
    return (thrust / agility - 250.0) / 750.0


@kernel
def accelerations(u, v, r, ug, vg, rg, thrust_l, thrust_r):
    """(u', v', r') for relative velocity (u, v, r) and ground velocity (ug, vg, rg), body axes."""
    tau_x = thrust_l + thrust_r
    tau_n = (thrust_l - thrust_r) * HALF_BEAM
    # Rigid-body Coriolis acts on the ground velocity, added-mass Coriolis on the relative one.
    coriolis_x = -MASS * vg * rg + Y_VDOT * v * r
    coriolis_y = MASS * ug * rg - X_UDOT * u * r
    coriolis_n = (X_UDOT - Y_VDOT) * u * v
    damping_x = -(X_U + X_UU * abs(u)) * u
    damping_y = -(Y_V + Y_VV * abs(v)) * v
    damping_n = -(N_R + N_RR * abs(r)) * r
    return (
        (tau_x - coriolis_x - damping_x) / M_U,
        (-coriolis_y - damping_y) / M_V,
        (tau_n - coriolis_n - damping_n) / M_R,
    )


@kernel
def integrate(x, y, psi, u, v, r, current_x, current_y, current_r, thrust_l, thrust_r):
    """Advance every boat by one action (four explicit-Euler substeps) under constant thrust.

    All arguments are (B, N) arrays. Position (x, y) and heading psi are world-frame; (u, v, r)
    is the velocity relative to the water in body axes; the current offsets the ground velocity
    in world axes. Returns new (x, y, psi, u, v, r).
    """
    x, y, psi, u, v, r = x.copy(), y.copy(), psi.copy(), u.copy(), v.copy(), r.copy()
    for b in range(x.shape[0]):
        for k in range(x.shape[1]):
            for _ in range(SUBSTEPS):
                cos, sin = np.cos(psi[b, k]), np.sin(psi[b, k])
                ground_x = cos * u[b, k] - sin * v[b, k] + current_x[b, k]
                ground_y = sin * u[b, k] + cos * v[b, k] + current_y[b, k]
                ground_r = r[b, k] + current_r[b, k]
                ug = cos * ground_x + sin * ground_y
                vg = -sin * ground_x + cos * ground_y
                du, dv, dr = accelerations(u[b, k], v[b, k], r[b, k], ug, vg, ground_r,
                                           thrust_l[b, k], thrust_r[b, k])
                x[b, k] += DT * ground_x
                y[b, k] += DT * ground_y
                psi[b, k] += DT * ground_r
                u[b, k] += DT * du
                v[b, k] += DT * dv
                r[b, k] += DT * dr
            psi[b, k] = wrap_angle(psi[b, k])
    return x, y, psi, u, v, r


@kernel
def wrap_angle(angle):
    """Wrap to [-pi, pi)."""
    return (angle + np.pi) % (2.0 * np.pi) - np.pi
