"""The batched target-defense simulator: pure functions over arrays shaped [batch, boats].

    state, obs = reset(cfg, rng, batch)
    result = step(cfg, state, actions, sample_noise(cfg, rng, batch))

Boats are ordered defenders 0..n-1, then the attacker. `step` is deterministic given its
noise, so the same seed gives the same episode bit for bit, and a batch row evolves exactly as
it would alone. Randomness comes only from the explicit `np.random.Generator`.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import NamedTuple

import numpy as np

from . import dynamics, observations, outcomes, rewards
from .config import EnvConfig
from .outcomes import Outcome


@dataclass(frozen=True)
class State:
    """World-frame pose, body-frame velocity relative to water, current of the last action."""

    x: np.ndarray  # (B, N)
    y: np.ndarray
    psi: np.ndarray
    u: np.ndarray
    v: np.ndarray
    r: np.ndarray
    current_x: np.ndarray  # (B, N) ground-velocity offsets applied during the last action
    current_y: np.ndarray
    current_r: np.ndarray
    agility: np.ndarray  # (B,) attacker thrust limits / defender's
    t: np.ndarray  # (B,) actions taken

    @property
    def batch(self) -> int:
        return self.x.shape[0]

    def ground_velocity(self) -> tuple[np.ndarray, np.ndarray]:
        cos, sin = np.cos(self.psi), np.sin(self.psi)
        return (cos * self.u - sin * self.v + self.current_x,
                sin * self.u + cos * self.v + self.current_y)

    def take(self, rows) -> State:
        return State(**{f.name: getattr(self, f.name)[rows] for f in fields(self)})


@dataclass(frozen=True)
class Noise:
    """Every random draw of one step, so that `step` itself is a pure function."""

    current_x: np.ndarray  # (B, N)
    current_y: np.ndarray
    current_r: np.ndarray
    apf_x: np.ndarray  # (B,)
    apf_y: np.ndarray
    s_at: np.ndarray  # (B, n, 6) standard normals, scaled by the configured noise

    def take(self, rows) -> Noise:
        return Noise(**{f.name: getattr(self, f.name)[rows] for f in fields(self)})


class Observation(NamedTuple):
    defender: np.ndarray  # (B, n, 14 + 2(n-1)) float32
    attacker: np.ndarray  # (B, 10) float32


class StepResult(NamedTuple):
    state: State
    obs: Observation
    defender_reward: np.ndarray  # (B, n) sum of the enabled components
    reward_parts: dict[str, np.ndarray]  # main / formation / collision, each (B, n)
    attacker_reward: np.ndarray  # (B,)
    outcome: np.ndarray  # (B,) Outcome codes, RUNNING while the episode goes on
    terminated: np.ndarray  # (B,) ended by breach / collision / capture / passed
    truncated: np.ndarray  # (B,) ended by the time limit


def sample_noise(cfg: EnvConfig, rng: np.random.Generator, batch: int) -> Noise:
    shape = (batch, cfg.n_boats)
    return Noise(
        current_x=rng.normal(0.0, cfg.current_std_xy, shape),
        current_y=rng.normal(0.0, cfg.current_std_xy, shape),
        current_r=rng.normal(0.0, cfg.current_std_yaw, shape),
        apf_x=rng.normal(0.0, cfg.apf_noise, batch),
        apf_y=rng.normal(0.0, cfg.apf_noise, batch),
        # Drawn only when configured, so that noise-free runs skip ~60% of the draws.
        s_at=(rng.standard_normal((batch, cfg.n_defenders, 6))
              if cfg.obs_noise_distance or cfg.obs_noise_bearing
              else np.zeros((batch, cfg.n_defenders, 6))),
    )


def initial_state(cfg: EnvConfig, rng: np.random.Generator, batch: int) -> State:
    """SPEC initial state: attacker 60-65 m out, defenders on a 7-8 m ring, at rest."""
    n = cfg.n_defenders
    bearing = rng.uniform(0.0, 2 * np.pi, batch)
    attacker_range = rng.uniform(60.0, 65.0, batch)
    ring = rng.uniform(7.0, 8.0, (batch, n))
    slot = rng.uniform(0.0, 2 * np.pi, (batch, 1)) + 2 * np.pi * np.arange(n) / n
    heading = rng.uniform(-np.pi, np.pi, (batch, 1)) + rng.uniform(-np.pi / 3, np.pi / 3, (batch, n))
    low, high = cfg.agility_range
    agility = rng.uniform(low, high, batch) if high > low else np.full(batch, low)
    zeros = np.zeros((batch, cfg.n_boats))
    return State(
        x=np.concatenate([ring * np.cos(slot), (attacker_range * np.cos(bearing))[:, None]], 1),
        y=np.concatenate([ring * np.sin(slot), (attacker_range * np.sin(bearing))[:, None]], 1),
        # SPEC: the attacker's heading is minus its bearing (as in the authors' release).
        psi=dynamics.wrap_angle(np.concatenate([heading, -bearing[:, None]], 1)),
        u=zeros, v=zeros.copy(), r=zeros.copy(),
        current_x=zeros.copy(), current_y=zeros.copy(), current_r=zeros.copy(),
        agility=agility,
        t=np.zeros(batch, dtype=np.int32),
    )


def observe(cfg: EnvConfig, state: State, noise: Noise) -> Observation:
    """Both sides' observations, including the Boids and APF actions they carry."""
    vel_x, vel_y = state.ground_velocity()
    defender = observations.defender_observations(
        state.x, state.y, state.psi, vel_x, vel_y, noise.s_at,
        cfg.obs_noise_distance, cfg.obs_noise_bearing, cfg.boids_form == "paper",
    )
    attacker = observations.attacker_observations(
        state.x, state.y, state.psi, state.agility, noise.apf_x, noise.apf_y
    )
    return Observation(defender, attacker)


def reset(cfg: EnvConfig, rng: np.random.Generator, batch: int) -> tuple[State, Observation]:
    state = initial_state(cfg, rng, batch)
    return state, observe(cfg, state, sample_noise(cfg, rng, batch))


def step(cfg: EnvConfig, state: State, actions: np.ndarray, noise: Noise) -> StepResult:
    """Advance every boat of every environment by one 0.2-s action.

    actions: (B, N, 2) in [-1, 1] action units, defenders then the attacker.
    """
    boat_agility = np.ones((state.batch, cfg.n_boats, 1))
    boat_agility[:, -1, 0] = state.agility
    thrust = dynamics.thrust_from_action(actions, boat_agility)
    x, y, psi, u, v, r = dynamics.integrate(
        state.x, state.y, state.psi, state.u, state.v, state.r,
        noise.current_x, noise.current_y, noise.current_r, thrust[..., 0], thrust[..., 1],
    )
    new = State(x, y, psi, u, v, r, noise.current_x, noise.current_y, noise.current_r,
                state.agility, state.t + 1)

    outcome, collided = outcomes.judge(x, y, new.t, cfg.horizon_steps, cfg.protocol == "release")
    main, formation, collision = rewards.defender_rewards(outcome, collided, x, y)
    total = main + collision + formation if cfg.formation_reward else main + collision
    return StepResult(
        state=new,
        obs=observe(cfg, new, noise),
        defender_reward=total,
        reward_parts={"main": main, "formation": formation, "collision": collision},
        attacker_reward=rewards.attacker_reward(outcome, x, y, psi, cfg.attacker_range_weight),
        outcome=outcome,
        terminated=(outcome != Outcome.RUNNING) & (outcome != Outcome.TIMEOUT),
        truncated=outcome == Outcome.TIMEOUT,
    )


def reset_done(cfg: EnvConfig, result: StepResult, rng: np.random.Generator) -> tuple[State, Observation]:
    """Auto-reset: replace the rows whose episode ended with fresh episodes."""
    done = np.flatnonzero(result.outcome != Outcome.RUNNING)
    if done.size == 0:
        return result.state, result.obs
    fresh, fresh_obs = reset(cfg, rng, done.size)
    merged = {}
    for f in fields(State):
        column = getattr(result.state, f.name).copy()
        column[done] = getattr(fresh, f.name)
        merged[f.name] = column
    defender, attacker = result.obs.defender.copy(), result.obs.attacker.copy()
    defender[done], attacker[done] = fresh_obs.defender, fresh_obs.attacker
    return State(**merged), Observation(defender, attacker)
