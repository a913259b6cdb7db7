"""Every scripted policy in one table: the Boids defender, the APF attacker and the attacker zoo.

A scripted policy is a pure batched function of its side's observation and one row of
parameters per episode:

    act(obs (B, ...), params (B, P)) -> executed actions (B, ..., 2) in [-1, 1]

`SCRIPTED` names each one with its side, its parameters and their default ranges. A pool member
is a policy with a value or a [low, high] range for each parameter (`ScriptedController`);
ranges are drawn uniformly once per episode, so one member is a family of opponents.

The zoo is written from the attacker's side of the game (docs/zoo.md): three defenders start
inside the 15 m target circle and must reach out to within 5 m of an attacker that is faster
than they are (agility L), and that only senses them within 15 m. So every zoo strategy heads
for the target and differs in how it treats the defenders it senses: ignore them (rush), be
hard to predict (weave), bend away (evade), circle the target until the way is clear (orbit),
come in from the side (feint), be pushed by a potential field of other gains (repulse),
sidestep at the last moment (juke), or creep in so that the defenders come out to it, then
sidestep and outrun them (lure). None of them was a training opponent before it joined the zoo.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from .controllers import TURN_GAIN
from .dynamics import TAU_MAX, TAU_MIN, action_from_thrust
from .observations import A_APF, A_BOIDS, ATTACKER_SENSED

Act = Callable[[np.ndarray, np.ndarray], np.ndarray]
TWO_PI = 2.0 * np.pi


@dataclass(frozen=True)
class ScriptedPolicy:
    """One scripted kind: its side, its function and its parameters' default ranges (what each
    does: the functions' docstrings and docs/zoo.md)."""

    kind: str
    side: str
    act: Act
    params: Mapping[str, tuple[float, float]]


# ---- shared pieces of the attacker strategies --------------------------------------------------
def _wrap(angle: np.ndarray) -> np.ndarray:
    return (angle + np.pi) % TWO_PI - np.pi


def steer(turn: np.ndarray, throttle: np.ndarray | float = 1.0) -> np.ndarray:
    """Actions toward body-frame bearing `turn` at `throttle` of full forward thrust.

    The steering law of the APF and Boids controllers (`force_to_thrust`): a forward part
    cos(turn) and a differential part TURN_GAIN * turn, on thrusts relative to the boat's own
    limits, so the same actions suit any agility.
    """
    turn = _wrap(turn)
    forward = throttle * np.cos(turn)
    left = np.clip((forward + TURN_GAIN * turn) * TAU_MAX, TAU_MIN, TAU_MAX)
    right = np.clip((forward - TURN_GAIN * turn) * TAU_MAX, TAU_MIN, TAU_MAX)
    return action_from_thrust(np.stack([left, right], axis=-1), 1.0)


def _target(obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return obs[:, 0].astype(np.float64), obs[:, 1].astype(np.float64)


def _sensed(obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(B, 3) distances and bearings of the sensed defenders; distance inf in empty slots."""
    distance = obs[:, 2:2 + 2 * ATTACKER_SENSED:2].astype(np.float64)
    bearing = obs[:, 3:3 + 2 * ATTACKER_SENSED:2].astype(np.float64)
    return np.where(distance > 0, distance, np.inf), bearing


def _nearest(obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance (inf if none) and bearing of the nearest sensed defender (slot 0 is nearest)."""
    distance, bearing = _sensed(obs)
    return distance[:, 0], bearing[:, 0]


def _side(value: np.ndarray) -> np.ndarray:
    """+1 or -1: the sign of a parameter drawn in [-1, 1] (0 counts as +1)."""
    return np.where(value < 0, -1.0, 1.0)


def _away_from(defender_bearing: np.ndarray, target_bearing: np.ndarray) -> np.ndarray:
    """+1 to turn left of the target line, -1 to turn right: the side the defender is not on."""
    return -_side(_wrap(defender_bearing - target_bearing))


# ---- the scripted policies ---------------------------------------------------------------------
def boids(obs: np.ndarray, _params: np.ndarray) -> np.ndarray:
    """The Boids defender: the action its observation carries."""
    return obs[..., A_BOIDS]


def apf(obs: np.ndarray, _params: np.ndarray) -> np.ndarray:
    """The APF attacker: the action its (privileged) observation carries."""
    return obs[..., A_APF]


def rush(obs: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Straight for the target at a given throttle, aiming off the centre by a fixed angle."""
    _, bearing = _target(obs)
    return steer(bearing + p[:, 1], p[:, 0])


def weave(obs: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Toward the target along a sine: the heading swings with the distance still to go."""
    distance, bearing = _target(obs)
    amplitude, wavelength, phase = p[:, 0], p[:, 1], p[:, 2]
    return steer(bearing + amplitude * np.sin(TWO_PI * distance / wavelength + phase))


def evade(obs: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Toward the target, bending away from the nearest defender the closer it comes."""
    _, bearing = _target(obs)
    trigger, angle = p[:, 0], p[:, 1]
    near, near_bearing = _nearest(obs)
    weight = np.clip((trigger - near) / trigger, 0.0, 1.0)  # 0 when none is sensed
    return steer(bearing + _away_from(near_bearing, bearing) * angle * weight)


def orbit(obs: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Dive at the target while the way is clear; while a defender blocks it, circle the target.

    A defender blocks when it is sensed within `cone` rad of the line to the target. Circling
    keeps to `radius`: along the tangent outside it, and bearing outward inside it.
    """
    distance, bearing = _target(obs)
    radius, direction, cone = p[:, 0], _side(p[:, 1]), p[:, 2]
    near, near_bearing = _sensed(obs)
    blocked = (np.isfinite(near) & (np.abs(_wrap(near_bearing - bearing[:, None])) < cone[:, None])
               ).any(axis=1)
    outward = np.clip((radius - distance) / radius, -0.5, 0.5)  # > 0 inside the circle
    circle = bearing + direction * (np.pi / 2 + outward)
    return steer(np.where(blocked, circle, bearing))


def feint(obs: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Aim at a point beside the target, `offset` m off the line, then commit inside `commit` m."""
    distance, bearing = _target(obs)
    offset, commit, side = p[:, 0], p[:, 1], _side(p[:, 2])
    aim_x = distance * np.cos(bearing) - side * offset * np.sin(bearing)
    aim_y = distance * np.sin(bearing) + side * offset * np.cos(bearing)
    return steer(np.where(distance > commit, np.arctan2(aim_y, aim_x), bearing))


def repulse(obs: np.ndarray, p: np.ndarray) -> np.ndarray:
    """A potential field on what the attacker senses: pulled to the target, pushed by defenders.

    Like APF (docs/zoo.md), but with other gains, a reach inside the 15 m sensing range and the
    push measured from the 5 m capture radius; APF's own field uses every defender within 50 m.
    """
    distance, bearing = _target(obs)
    attraction, gain, reach = p[:, 0], p[:, 1], p[:, 2]
    fx = attraction * distance * np.cos(bearing)
    fy = attraction * distance * np.sin(bearing)
    near, near_bearing = _sensed(obs)
    gap = np.maximum(near - 5.0, 0.1)
    push = np.where(near < reach[:, None],
                    gain[:, None] * (1.0 / gap - 1.0 / reach[:, None]) / gap**2, 0.0)
    fx = fx - (push * np.cos(near_bearing)).sum(axis=1)
    fy = fy - (push * np.sin(near_bearing)).sum(axis=1)
    return steer(np.arctan2(fy, fx))


def juke(obs: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Straight at the target until a defender is within `trigger` m, then a hard sidestep.

    The sidestep heads `angle` rad off the defender's bearing, toward the target's side of it.
    """
    _, bearing = _target(obs)
    trigger, angle = p[:, 0], p[:, 1]
    near, near_bearing = _nearest(obs)
    sidestep = near_bearing + _away_from(near_bearing, bearing) * angle
    return steer(np.where(near < trigger, sidestep, bearing))


def lure(obs: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Draw the defenders out: creep in from `standoff` m, sidestep the first one, then run.

    Between `standoff` and `commit` m from the target the attacker closes at `creep` throttle
    while no defender is sensed, or while the nearest is still ahead of it beyond `trigger` m:
    the defenders come out to meet it, far from the point they guard. A defender within
    `trigger` m gets juke's sidestep at full throttle; one that is beside or behind it, or a
    target within `commit` m, a full-throttle run at the target. It is the route the learned
    exploiters found (docs/zoo.md).
    """
    distance, bearing = _target(obs)
    standoff, commit, creep, trigger, angle = p[:, 0], p[:, 1], p[:, 2], p[:, 3], p[:, 4]
    near, near_bearing = _nearest(obs)
    ahead = np.abs(_wrap(near_bearing - bearing)) < np.pi / 3
    waiting = (distance < standoff) & (distance > commit) & (
        ~np.isfinite(near) | (ahead & (near >= trigger)))
    sidestep = near_bearing + _away_from(near_bearing, bearing) * angle
    return steer(np.where(near < trigger, sidestep, bearing), np.where(waiting, creep, 1.0))


SCRIPTED: dict[str, ScriptedPolicy] = {policy.kind: policy for policy in (
    ScriptedPolicy("boids", "defender", boids, {}),
    ScriptedPolicy("apf", "attacker", apf, {}),
    ScriptedPolicy("rush", "attacker", rush, {"throttle": (0.7, 1.0), "aim_off": (-0.3, 0.3)}),
    ScriptedPolicy("weave", "attacker", weave,
                   {"amplitude": (0.4, 1.1), "wavelength": (8.0, 30.0), "phase": (0.0, TWO_PI)}),
    ScriptedPolicy("evade", "attacker", evade, {"trigger": (8.0, 15.0), "angle": (0.8, 1.8)}),
    ScriptedPolicy("orbit", "attacker", orbit,
                   {"radius": (18.0, 30.0), "direction": (-1.0, 1.0), "cone": (0.5, 1.2)}),
    ScriptedPolicy("feint", "attacker", feint,
                   {"offset": (15.0, 35.0), "commit": (18.0, 35.0), "side": (-1.0, 1.0)}),
    ScriptedPolicy("repulse", "attacker", repulse,
                   {"attraction": (0.05, 0.3), "gain": (300.0, 6000.0), "reach": (10.0, 15.0)}),
    ScriptedPolicy("juke", "attacker", juke, {"trigger": (6.0, 11.0), "angle": (1.2, 2.2)}),
    ScriptedPolicy("lure", "attacker", lure,
                   {"standoff": (42.0, 55.0), "commit": (20.0, 30.0), "creep": (0.0, 0.08),
                    "trigger": (12.0, 15.0), "angle": (1.4, 2.0)}),
)}
ZOO = tuple(kind for kind, policy in SCRIPTED.items() if policy.side == "attacker" and policy.params)
MAX_PARAMS = max(len(policy.params) for policy in SCRIPTED.values())

ParamValue = float | tuple[float, float]


def check_params(kind: str, params: Mapping[str, object] | None) -> dict[str, ParamValue]:
    """`params` of a scripted kind validated: known names, finite numbers, low <= high.

    Each value is a number (fixed) or [low, high] (drawn per episode); a missing one keeps its
    default range. Returns the given values only, normalised (lists become tuples).
    """
    if kind not in SCRIPTED:
        raise ValueError(f"unknown scripted kind {kind!r}; expected one of {sorted(SCRIPTED)}")
    known = SCRIPTED[kind].params
    checked: dict[str, ParamValue] = {}
    for name, value in dict(params or {}).items():
        if name not in known:
            expected = ", ".join(known) or "none"
            raise ValueError(f"{kind} has no parameter {name!r} (its parameters: {expected})")
        pair = value if isinstance(value, list | tuple) else (value, value)
        if len(pair) != 2 or not all(isinstance(v, int | float) and not isinstance(v, bool)
                                     and np.isfinite(v) for v in pair) or pair[0] > pair[1]:
            raise ValueError(f"{kind}.{name} must be a finite number or [low, high] with "
                             f"low <= high, got {value!r}")
        checked[name] = float(pair[0]) if pair[0] == pair[1] else (float(pair[0]), float(pair[1]))
    return checked


class ScriptedController:
    """A scripted kind with its parameters: draws one parameter row per episode and acts."""

    def __init__(self, kind: str, params: Mapping[str, object] | None = None):
        self.policy = SCRIPTED[kind]
        given = check_params(kind, params)
        ranges = [given.get(name, default) for name, default in self.policy.params.items()]
        self.low = np.array([r[0] if isinstance(r, tuple) else r for r in ranges], np.float64)
        self.high = np.array([r[1] if isinstance(r, tuple) else r for r in ranges], np.float64)

    @property
    def side(self) -> str:
        return self.policy.side

    def draw(self, rng: np.random.Generator, episodes: int) -> np.ndarray:
        """(episodes, P) parameters, uniform within each range (fixed values stay fixed)."""
        if not self.low.size:
            return np.zeros((episodes, 0))
        return rng.uniform(self.low, self.high, (episodes, self.low.size))

    def __call__(self, obs: np.ndarray, params: np.ndarray) -> np.ndarray:
        return self.policy.act(obs, params)


def parse_spec(text: str) -> tuple[str, dict[str, ParamValue]]:
    """'weave' or 'weave:amplitude=0.9,wavelength=8..12' -> (kind, checked params).

    A value is a number (fixed) or LOW..HIGH (drawn per episode); unnamed parameters keep their
    default ranges.
    """
    kind, _, rest = text.partition(":")
    params: dict[str, object] = {}
    for item in filter(None, (part.strip() for part in rest.split(","))):
        name, _, value = item.partition("=")
        low, dots, high = value.partition("..")
        try:
            params[name.strip()] = (float(low), float(high)) if dots else float(value)
        except ValueError:
            raise ValueError(f"{text!r}: write each parameter as NAME=NUMBER or NAME=LOW..HIGH, "
                             f"not {item!r}") from None
    return kind, check_params(kind, params)
