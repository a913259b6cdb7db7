"""`TargetDefenseEnv`: the multi-USV target defense problem as a PettingZoo ParallelEnv.

A thin adapter over the batched core (`core.py`) at batch size 1: it only turns arrays into
per-agent dicts and back, validates what users pass in and records trails for rendering.

| agents            | `defender_0` .. `defender_{n-1}`, `attacker_0`                      |
| action (all)      | Box(-1, 1, (2,)): left / right propeller command, thrust L(750a + 250) |
| defender obs      | Box((14 + 2(n-1),)): s_AT, s_Boids (incl. a_Boids), s_D (observations.py) |
| attacker obs      | Box((10,)): target, 3 nearest defenders, privileged a_APF              |
| defender reward   | main + formation + collision (SPEC section 5), parts in infos        |
| attacker reward   | release shaping + terminal +-100                                      |
| episode end       | breach / collision / capture / passed end it as terminated,          |
|                   | the time limit as truncated; `infos[agent]["outcome"]` names it       |

Arguments: the fields of `EnvConfig` as keywords (or a ready `cfg=EnvConfig(...)`), plus
`render_mode` (None or "rgb_array").
Version history: v0 — first release.
"""

from __future__ import annotations

import functools
import warnings

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from pettingzoo import ParallelEnv
from pydantic import ValidationError

from . import core
from .config import EnvConfig
from .observations import ATTACKER_OBS_DIM, defender_obs_dim
from .outcomes import OUTCOME_NAMES, Outcome, defenders_win
from .render import Trajectory, render_frame

ATTACKER = "attacker_0"


class InvalidConfigError(ValueError):
    """The env was given a configuration value it cannot use."""


class TargetDefenseEnv(ParallelEnv):
    metadata = {"render_modes": ["rgb_array"], "name": "target_defense_v0", "render_fps": 5}

    def __init__(self, render_mode: str | None = None, cfg: EnvConfig | None = None, **config):
        if cfg is not None and config:
            raise InvalidConfigError(f"pass either cfg or keyword config, not both: {sorted(config)}")
        try:
            self.cfg = cfg if cfg is not None else EnvConfig(**config)
        except ValidationError as err:
            raise InvalidConfigError(f"invalid TargetDefenseEnv config: {err}") from err
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise InvalidConfigError(
                f"render_mode={render_mode!r}; choose one of {self.metadata['render_modes']} or None"
            )
        self.render_mode = render_mode
        n = self.cfg.n_defenders
        self.defenders = [f"defender_{i}" for i in range(n)]
        self.possible_agents = [*self.defenders, ATTACKER]
        self.agent_name_mapping = {name: i for i, name in enumerate(self.possible_agents)}
        self.agents: list[str] = []
        self.np_random, _ = seeding.np_random(None)
        self.state_: core.State | None = None
        self.trajectory: Trajectory | None = None

    @functools.cache
    def observation_space(self, agent: str) -> spaces.Box:
        size = ATTACKER_OBS_DIM if agent == ATTACKER else defender_obs_dim(self.cfg.n_defenders)
        return spaces.Box(-np.inf, np.inf, (size,), np.float32)

    @functools.cache
    def action_space(self, agent: str) -> spaces.Box:
        return spaces.Box(-1.0, 1.0, (2,), np.float32)

    def reset(self, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self.np_random, _ = seeding.np_random(seed)
        self.state_, obs = core.reset(self.cfg, self.np_random, 1)
        self.agents = list(self.possible_agents)
        self.trajectory = Trajectory.start(self.cfg, self.state_)
        info = {"agility": float(self.state_.agility[0])}
        return self._per_agent(obs), {agent: dict(info) for agent in self.agents}

    def step(self, actions: dict[str, np.ndarray]):
        if not self.agents:
            raise RuntimeError("step() called on a finished episode; call reset() first")
        result = core.step(self.cfg, self.state_, self._action_array(actions),
                           core.sample_noise(self.cfg, self.np_random, 1))
        self.state_ = result.state
        self.trajectory.record(result.state)

        outcome = Outcome(int(result.outcome[0]))
        rewards = {name: float(result.defender_reward[0, i]) for i, name in enumerate(self.defenders)}
        rewards[ATTACKER] = float(result.attacker_reward[0])
        terminations = {agent: bool(result.terminated[0]) for agent in self.agents}
        truncations = {agent: bool(result.truncated[0]) for agent in self.agents}
        infos = {agent: {"outcome": OUTCOME_NAMES[outcome]} for agent in self.agents}
        for i, name in enumerate(self.defenders):
            infos[name]["reward_parts"] = {k: float(v[0, i]) for k, v in result.reward_parts.items()}
        if outcome != Outcome.RUNNING:
            for agent in self.agents:
                infos[agent]["defenders_win"] = bool(defenders_win(outcome))
            self.agents = []
        return self._per_agent(result.obs), rewards, terminations, truncations, infos

    def render(self):
        if self.render_mode is None:
            warnings.warn("render() called with render_mode=None; pass render_mode='rgb_array'",
                          stacklevel=2)
            return None
        if self.trajectory is None:
            raise RuntimeError("render() before reset()")
        return render_frame(self.trajectory, len(self.trajectory) - 1)

    def close(self):
        pass

    def _per_agent(self, obs: core.Observation) -> dict[str, np.ndarray]:
        out = {name: obs.defender[0, i] for i, name in enumerate(self.defenders)}
        out[ATTACKER] = obs.attacker[0]
        return out

    def _action_array(self, actions: dict[str, np.ndarray]) -> np.ndarray:
        """(1, N, 2) array of the live agents' actions; every bad entry is named."""
        unknown = sorted(set(actions) - set(self.possible_agents))
        if unknown:
            raise ValueError(f"actions for unknown agents {unknown}; agents are {self.possible_agents}")
        missing = [agent for agent in self.agents if agent not in actions]
        if missing:
            raise ValueError(f"no action given for {missing}")
        array = np.zeros((1, self.cfg.n_boats, 2))
        for agent, action in actions.items():
            try:
                value = np.asarray(action, dtype=np.float64)
            except (TypeError, ValueError):
                raise ValueError(f"action for {agent} must be two numbers, got {action!r}") from None
            if value.shape != (2,):
                raise ValueError(f"action for {agent} must have shape (2,), got {value.shape}: {action!r}")
            array[0, self.agent_name_mapping[agent]] = value
        if not np.isfinite(array).all():
            bad = {a: actions[a] for a in actions if not np.isfinite(np.asarray(actions[a], float)).all()}
            raise ValueError(f"actions must be finite numbers, got {bad}")
        return np.clip(array, -1.0, 1.0, out=array)


def env(**kwargs) -> TargetDefenseEnv:
    """PettingZoo-style factory."""
    return TargetDefenseEnv(**kwargs)
