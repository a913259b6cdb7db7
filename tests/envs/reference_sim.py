"""An independent reference simulator for the tests: plain numpy, vectorised over the batch.

It is the first formulation of the model (before the hot loops were compiled with numba):
array expressions over [batch, boats] instead of loops, so that agreement between the two is
evidence that both implement SPEC, not that one was copied from the other.
"""

import numpy as np
from arboids.envs.controllers import (
    APF_ATTRACTION,
    APF_GAIN,
    APF_INFLUENCE,
    APF_MIN_DISTANCE,
    APF_OBSTACLE_RADIUS,
    K_ALI,
    K_ATT,
    K_COH,
    K_SEP,
    NEIGHBOUR_RADIUS,
    SEPARATION_OFFSET,
    TURN_GAIN,
)
from arboids.envs.dynamics import (
    DT,
    HALF_BEAM,
    M_R,
    M_U,
    M_V,
    MASS,
    N_R,
    N_RR,
    SUBSTEPS,
    TAU_MAX,
    TAU_MIN,
    X_U,
    X_UDOT,
    X_UU,
    Y_V,
    Y_VDOT,
    Y_VV,
)
from arboids.envs.observations import ATTACKER_SENSED, ATTACKER_SENSING_RANGE
from arboids.envs.outcomes import CAPTURE_RADIUS, COLLISION_DISTANCE, TARGET_RADIUS, Outcome
from arboids.envs.rewards import (
    ASSIST_RADIUS,
    ASSIST_REWARD,
    ATTACKER_SENSING,
    BREACH_PENALTY,
    CAPTURE_REWARD,
    COLLISION_PENALTY,
)

_EPS = 1e-9
_S_AT_DISTANCES = np.array([1.0, 0.0, 1.0, 0.0, 0.0, 0.0])
_S_AT_BEARINGS = np.array([0.0, 1.0, 0.0, 1.0, 0.0, 1.0])


def wrap_angle(angle: np.ndarray) -> np.ndarray:
    """Wrap to [-pi, pi)."""
    return (angle + np.pi) % (2.0 * np.pi) - np.pi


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


def reference_step(cfg, state, actions, noise):
    """Everything `core.step` computes, as a dict of arrays."""
    n = cfg.n_defenders
    agility = np.ones((state.batch, cfg.n_boats))
    agility[:, n] = state.agility
    thrust = np.clip(agility[..., None] * (750.0 * actions + 250.0),
                     agility[..., None] * TAU_MIN, agility[..., None] * TAU_MAX)
    x, y, psi, u, v, r = integrate(state.x, state.y, state.psi, state.u, state.v, state.r,
                                   noise.current_x, noise.current_y, noise.current_r,
                                   thrust[..., 0], thrust[..., 1])
    cos, sin = np.cos(psi), np.sin(psi)
    vel_x = cos * u - sin * v + noise.current_x
    vel_y = sin * u + cos * v + noise.current_y
    ax, ay = x[:, n], y[:, n]
    to_x, to_y = ax[:, None] - x[:, :n], ay[:, None] - y[:, :n]
    d_att = np.hypot(to_x, to_y)
    collided = colliding(pair_distances(x[:, :n], y[:, :n]))
    outcome = classify(np.hypot(ax, ay), d_att, np.hypot(x[:, :n], y[:, :n]), collided,
                       state.t + 1, cfg.horizon_steps, cfg.protocol == "release")
    parts = defender_rewards(outcome, d_att, collided, to_x, to_y, ax, ay)

    boids = boids_forces(x[:, :n], y[:, :n], vel_x[:, :n], vel_y[:, :n], ax, ay, cfg.boids_form)
    left, right = force_to_thrust(*boids["total"], psi[:, :n])
    a_boids = (np.stack([left, right], -1) - 250.0) / 750.0
    fx, fy = apf_force(ax, ay, x[:, :n], y[:, :n], noise.apf_x, noise.apf_y)
    left, right = force_to_thrust(fx, fy, psi[:, n], state.agility)
    a_apf = (np.stack([left, right], -1) / state.agility[:, None] - 250.0) / 750.0
    return {
        "x": x, "y": y, "psi": psi, "u": u, "v": v, "r": r,
        "defender_obs": defender_observation(
            x[:, :n], y[:, :n], psi[:, :n], vel_x[:, :n], vel_y[:, :n], ax, ay, vel_x[:, n],
            vel_y[:, n], boids, a_boids, noise.s_at, cfg.obs_noise_distance, cfg.obs_noise_bearing),
        "attacker_obs": attacker_observation(ax, ay, psi[:, n], x[:, :n], y[:, :n], a_apf),
        "outcome": outcome,
        "attacker_reward": attacker_reward(outcome, d_att.min(-1), ax, ay, psi[:, n]),
        **parts,
    }
