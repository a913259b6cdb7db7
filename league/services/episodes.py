"""Watching a match: one episode of a defender member against an attacker member, played again
on a seed, with the pose of every boat at every step.

It is the episode `arboids.envs.rollout.play` gives for that pairing, one episode from that seed,
in the league's environment (its agility may be set instead). Nothing is stored: the episode is
played on each call, at most one horizon of steps, so a caller serving it to a user runs it off
its event loop.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import LeagueError
from ..storage.models import PoolMember
from .leagues import LeagueHandle
from .pool import get_member, player

MAX_SEED = 2**31 - 1
# Wide around the league configs' 1.5 to 3; a user's number never reaches the simulator unbounded.
MIN_AGILITY, MAX_AGILITY = 0.1, 10.0
# Poses are rounded for the answer: centimetres and milliradians are finer than a drawing shows.
POSITION_DIGITS, HEADING_DIGITS = 2, 3


@dataclass(frozen=True)
class Episode:
    defender: str
    attacker: str
    seed: int
    agility: float  # the episode's L: drawn from the env's range when it is one
    n_defenders: int
    outcome: str  # an `arboids.envs.outcomes.OUTCOME_NAMES` name, never "running"
    defenders_win: bool
    steps: int  # actions taken; the outcome came on the last one
    step_seconds: float
    target_radius: float
    capture_radius: float
    # Per step 0..steps, per boat (the defenders, then the attacker): metres and radians.
    x: list[list[float]]
    y: list[list[float]]
    heading: list[list[float]]


def pairing(league: LeagueHandle, defender: str, attacker: str) -> tuple[PoolMember, PoolMember]:
    """The two members, each checked to play its side; an unknown name is `NotFound`."""
    members = get_member(league, defender), get_member(league, attacker)
    for member, side in zip(members, ("defender", "attacker")):
        if member.side != side:
            raise LeagueError(f"{member.name} plays the {member.side} side, not the {side} side")
    return members


def episode(league: LeagueHandle, defender: str, attacker: str, seed: int,
            agility: float | None = None) -> Episode:
    """Play `defender` against `attacker` from `seed` and return the whole trajectory."""
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= MAX_SEED:
        raise LeagueError(f"seed must be an integer from 0 to {MAX_SEED}, got {seed!r}")
    # Written so that NaN fails it too.
    if agility is not None and not MIN_AGILITY <= agility <= MAX_AGILITY:
        raise LeagueError(f"agility must be from {MIN_AGILITY} to {MAX_AGILITY}, got {agility!r}")
    # The simulator loads with the first episode: a page that only checks a pairing never needs it.
    import numpy as np
    from arboids.envs.config import ACTION_DT, EnvConfig
    from arboids.envs.outcomes import CAPTURE_RADIUS, OUTCOME_NAMES, TARGET_RADIUS, defenders_win
    from arboids.envs.rollout import play

    from .players import controller

    defending, attacking = pairing(league, defender, attacker)
    cfg = league.config.env
    if agility is not None:
        cfg = EnvConfig.model_validate({**cfg.model_dump(), "agility": float(agility)})
    poses = []  # per step: (x, y, psi) of every boat and the episode's agility

    def record(state) -> None:
        poses.append((state.x[0].copy(), state.y[0].copy(), state.psi[0].copy(),
                      state.agility[0]))

    # The matrix's own players: a snapshot that cannot be loaded is refused naming its member,
    # never its path on the server.
    [code] = play(cfg, controller(player(league, defending), "defender"),
                  controller(player(league, attacking), "attacker"), 1, seed, batch=1,
                  on_state=record)
    x, y, psi, agility_seen = (np.array(column) for column in zip(*poses))
    return Episode(
        defender=defending.name, attacker=attacking.name, seed=seed, agility=float(agility_seen[0]),
        n_defenders=cfg.n_defenders, outcome=OUTCOME_NAMES[code],
        defenders_win=bool(defenders_win(code)), steps=len(poses) - 1, step_seconds=ACTION_DT,
        target_radius=TARGET_RADIUS, capture_radius=CAPTURE_RADIUS,
        x=x.round(POSITION_DIGITS).tolist(), y=y.round(POSITION_DIGITS).tolist(),
        # Wrapped to (-pi, pi], which the simulator's integrated heading is not.
        heading=np.angle(np.exp(1j * psi)).round(HEADING_DIGITS).tolist())
