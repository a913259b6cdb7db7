"""RLlib MultiAgentEnv over the batched simulator core (batch size 1).

Written for RLlib rather than wrapping the PettingZoo adapter with `ParallelPettingZooEnv`,
whose `__all__` handling never resets an episode that ends with mixed flags (RLLIB-NOTES).
Every agent acts every step; an episode ends for all agents at once with `__all__` set:
terminated on breach / collision / capture / passed, truncated on the time limit.
`infos[agent]["outcome"]` names the outcome ("running" until the end) so a learner can tell a
time-out from a terminal state whatever RLlib's episode does with the flags.

The per-episode agility range can be changed between episodes with `set_agility` (the
curriculum calls it on every env runner).

env_config: the fields of `EnvConfig`. RLlib seeds each env through `reset(seed=...)`.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from ray.rllib.env.multi_agent_env import MultiAgentEnv

from arboids.envs import core
from arboids.envs.config import EnvConfig
from arboids.envs.outcomes import OUTCOME_NAMES, Outcome
from arboids.policies.kinds import observation_space

ATTACKER = "attacker_0"


class DefenseMultiAgentEnv(MultiAgentEnv):
    def __init__(self, config: dict | None = None):
        super().__init__()
        self.cfg = EnvConfig(**dict(config or {}))
        n = self.cfg.n_defenders
        self.defenders = [f"defender_{i}" for i in range(n)]
        self.possible_agents = self.defenders + [ATTACKER]
        self.agents = list(self.possible_agents)
        thrust = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.observation_spaces = {aid: observation_space("defender", n) for aid in self.defenders}
        self.observation_spaces[ATTACKER] = observation_space("attacker", n)
        self.action_spaces = {aid: thrust for aid in self.possible_agents}
        self.rng = np.random.default_rng()
        self.state = None

    def set_agility(self, low: float, high: float) -> None:
        """Agility range of the episodes that start from now on."""
        self.cfg = self.cfg.model_copy(update={"agility": (float(low), float(high))})

    def _split(self, obs: core.Observation) -> dict[str, np.ndarray]:
        out = {aid: obs.defender[0, i] for i, aid in enumerate(self.defenders)}
        out[ATTACKER] = obs.attacker[0]
        return out

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        self.state, obs = core.reset(self.cfg, self.rng, 1)
        return self._split(obs), {aid: {} for aid in self.defenders + [ATTACKER]}

    def step(self, action_dict: dict[str, np.ndarray]):
        boats = self.defenders + [ATTACKER]  # every boat acts, whichever are RLlib agents
        actions = np.stack([np.asarray(action_dict[aid], np.float64) for aid in boats])
        result = core.step(self.cfg, self.state, actions[None], core.sample_noise(self.cfg, self.rng, 1))
        self.state = result.state
        outcome = OUTCOME_NAMES[int(result.outcome[0])]
        rewards = {aid: float(result.defender_reward[0, i]) for i, aid in enumerate(self.defenders)}
        rewards[ATTACKER] = float(result.attacker_reward[0])
        terminated, truncated = bool(result.terminated[0]), bool(result.truncated[0])
        terminateds = {aid: terminated for aid in boats} | {"__all__": terminated}
        truncateds = {aid: truncated for aid in boats} | {"__all__": truncated}
        infos = {aid: {"outcome": outcome, **{k: float(v[0, i]) for k, v in result.reward_parts.items()}}
                 for i, aid in enumerate(self.defenders)}
        infos[ATTACKER] = {"outcome": outcome}
        return self._split(result.obs), rewards, terminateds, truncateds, infos


def is_timeout(info: dict) -> bool:
    return info.get("outcome") == OUTCOME_NAMES[Outcome.TIMEOUT]
