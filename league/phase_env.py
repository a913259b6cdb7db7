"""The training env of a league phase: only the learner's boats are RLlib agents.

The frozen side is drawn per episode from its pool (`FrozenOpponents`) and acts here, from
the observation it would have had as an agent. At the end of each episode the learner's win
against that opponent is recorded (PFSP) and the outcome counted (the league's progress log).
"""

from __future__ import annotations

import numpy as np
from arboids.envs.outcomes import OUTCOME_NAMES, defenders_win

from arboids.training.env import ATTACKER, DefenseMultiAgentEnv

from .opponents import FrozenOpponents


class PhaseEnv(DefenseMultiAgentEnv):
    """env_config: the EnvConfig fields plus "league": {"learner": side, **FrozenOpponents args}."""

    def __init__(self, config: dict):
        config = dict(config)
        league = dict(config.pop("league"))
        super().__init__(config)
        self.learner_side = league.pop("learner")
        frozen_role = "attacker" if self.learner_side == "defender" else "defender"
        self.opponents = FrozenOpponents(role=frozen_role, **league)
        learners = self.defenders if self.learner_side == "defender" else [ATTACKER]
        self.possible_agents = list(learners)
        self.agents = list(learners)
        self.observation_spaces = {a: self.observation_spaces[a] for a in learners}
        self.action_spaces = {a: self.action_spaces[a] for a in learners}
        self.opponent: str | None = None
        self._last_obs: dict[str, np.ndarray] = {}
        self._outcome_counts: dict[str, int] = {}

    def _learners_only(self, per_agent: dict) -> dict:
        return {k: v for k, v in per_agent.items() if k in self.possible_agents or k == "__all__"}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs, infos = super().reset(seed=seed, options=options)
        self.opponent = self.opponents.pick(self.rng)
        self._last_obs = obs
        return self._learners_only(obs), self._learners_only(infos)

    def step(self, action_dict: dict[str, np.ndarray]):
        actions = dict(action_dict)
        if self.learner_side == "defender":
            actions[ATTACKER] = self.opponents.act(self.opponent, self._last_obs[ATTACKER][None])[0]
        else:
            team = np.stack([self._last_obs[d] for d in self.defenders])[None]
            team_actions = self.opponents.act(self.opponent, team)[0]
            actions.update({d: team_actions[i] for i, d in enumerate(self.defenders)})
        obs, rewards, terminateds, truncateds, infos = super().step(actions)
        self._last_obs = obs
        if terminateds["__all__"] or truncateds["__all__"]:
            outcome = infos[ATTACKER]["outcome"]
            self._outcome_counts[outcome] = self._outcome_counts.get(outcome, 0) + 1
            defenders_won = bool(defenders_win(OUTCOME_NAMES.index(outcome)))
            self.opponents.record(self.opponent, defenders_won == (self.learner_side == "defender"))
        for info in infos.values():
            info["opponent"] = self.opponent
        return tuple(self._learners_only(d) for d in (obs, rewards, terminateds, truncateds, infos))

    def take_outcome_counts(self) -> dict[str, int]:
        """Outcomes of the episodes finished since the last call."""
        counts, self._outcome_counts = self._outcome_counts, {}
        return counts
