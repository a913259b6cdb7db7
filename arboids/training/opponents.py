"""The frozen side a learner plays against, inside the batched env runner.

The learner's env runner never holds the frozen pool as RLlib modules: it draws the opponent
of every episode from the pool (`OpponentSampler`) and plays it with the member's numpy
controller, loaded once from its snapshot (weights_only). This sidesteps two RLlib 2.60 traps
(docs/league.md): a module added with `add_module` acts with fresh random weights until its
weights are pushed, and a frozen module kept on the learner still gets optimizer steps and
target updates. The learner's win rate against each opponent (for PFSP) is tracked from these
training episodes (`arboids.training.runner.BatchedEnvRunner`).
"""

from __future__ import annotations

import numpy as np

from arboids.envs.rollout import act, episode_params
from arboids.envs.scripted import MAX_PARAMS
from arboids.policies.controllers import Member

from .sampling import OpponentSampler, WinRateTracker


class FrozenOpponents:
    """Draws an opponent per episode, plays it, and keeps the learner's win rate against it."""

    def __init__(self, opponents: list[dict], role: str, mode: str = "uniform", weighting: str = "hard",
                 k: float = 2.0, window: int = 100, ensemble: dict[str, float] | None = None,
                 win_history: dict[str, list[bool]] | None = None,
                 shares: dict[str, float] | None = None):
        if not opponents:
            raise ValueError("a league phase needs at least one frozen opponent")
        self.role = role  # the side the opponents play
        self.members = {o["name"]: Member.from_dict(o) for o in opponents}
        self.tracker = WinRateTracker(window=window)
        self.restore_history(win_history or {})
        if mode == "ensemble":
            unknown = sorted(set(ensemble or {}) - set(self.members))
            if unknown:
                raise ValueError(f"ensemble members {unknown} are not in the opponent pool")
            self.sampler = OpponentSampler("ensemble", mixture=ensemble)
        else:
            self.sampler = OpponentSampler(mode, list(self.members), tracker=self.tracker,
                                           weighting=weighting, k=k, shares=shares)
        self._controllers: dict[str, object] = {}

    def pick(self, rng: np.random.Generator) -> str:
        return self.sampler.sample(rng)

    def _controller(self, name: str):
        if name not in self._controllers:
            self._controllers[name] = self.members[name].controller(self.role)
        return self._controllers[name]

    def draw_params(self, name: str, rng: np.random.Generator) -> np.ndarray:
        """The parameters of one new episode against `name`: MAX_PARAMS numbers, of which a
        scripted opponent reads its own first ones and a learned one none."""
        row = np.zeros(MAX_PARAMS)
        params = episode_params(self._controller(name), rng, 1)
        if params is not None:
            row[:params.shape[1]] = params[0]
        return row

    def act(self, name: str, obs: np.ndarray, params: np.ndarray) -> np.ndarray:
        """Executed actions of opponent `name` for a batch of its observations, with each
        episode's parameter row."""
        return act(self._controller(name), obs, params)

    def record(self, name: str, learner_won: bool) -> None:
        self.tracker.record(name, learner_won)

    def restore_history(self, history: dict[str, list[bool]]) -> None:
        """Replace the win history of the pool's members (others are dropped)."""
        self.tracker.clear()
        for name, results in history.items():
            if name in self.members:
                for won in results[-self.tracker.window:]:
                    self.tracker.record(name, won)

    def win_history(self) -> dict[str, list[bool]]:
        """The recent results per opponent, to carry over to the next phase of this learner."""
        return {name: self.tracker.history(name) for name in self.members}

    def summary(self) -> dict[str, dict[str, float]]:
        """Per opponent: sampling probability, learner win rate and episodes in the window."""
        probabilities = self.sampler.probabilities()
        return {name: {"probability": probabilities.get(name, 0.0),
                       "win_rate": self.tracker.win_rate(name),
                       "episodes": self.tracker.episodes(name)} for name in self.members}
