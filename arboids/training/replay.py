"""Flat numpy replay per trained module, and the episode -> transition conversion feeding it.

RLlib's episode replay buffer builds Python episode objects for every sampled item (~35 ms a
batch on this machine, RLLIB-NOTES); this ring buffer samples index arrays and hands the
learner a ready batch. With parameter sharing every defender's transition lands in the one
buffer of the shared module.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
from ray.rllib.core.columns import Columns
from ray.rllib.env.multi_agent_episode import MultiAgentEpisode

from .env import is_timeout

_FIELDS = (Columns.OBS, Columns.ACTIONS, Columns.REWARDS, Columns.NEXT_OBS, Columns.TERMINATEDS)


class FlatReplay:
    """Uniform ring buffer of (obs, action, reward, next_obs, terminated) transitions."""

    def __init__(self, capacity: int, seed: int):
        self.capacity = capacity
        self.rng = np.random.default_rng(seed)
        self.data: dict[str, np.ndarray] = {}
        self.size = 0
        self.cursor = 0

    def __len__(self) -> int:
        return self.size

    def add(self, transitions: dict[str, np.ndarray]) -> None:
        count = len(transitions[Columns.REWARDS])
        if count == 0:
            return
        if not self.data:
            self.data = {k: np.zeros((self.capacity, *v.shape[1:]), np.float32)
                         for k, v in transitions.items()}
        rows = (self.cursor + np.arange(count)) % self.capacity
        for key, value in transitions.items():
            self.data[key][rows] = value
        self.cursor = int((self.cursor + count) % self.capacity)
        self.size = min(self.size + count, self.capacity)

    def sample(self, batch_size: int) -> dict[str, np.ndarray]:
        """A batch in the columns RLlib's SAC loss reads (1-step returns, unit weights)."""
        rows = self.rng.integers(0, self.size, batch_size)
        batch = {key: value[rows] for key, value in self.data.items()}
        batch["n_step"] = np.ones(batch_size, np.float32)
        batch["weights"] = np.ones(batch_size, np.float32)
        return batch

    def get_state(self) -> dict:
        return {"capacity": self.capacity, "size": self.size, "cursor": self.cursor,
                "rng": self.rng.bit_generator.state,
                "data": {k: v[:self.size].copy() for k, v in self.data.items()}}

    def set_state(self, state: dict) -> None:
        if state["capacity"] != self.capacity:
            raise ValueError(f"replay capacity {self.capacity} != checkpoint's {state['capacity']}")
        self.size, self.cursor = state["size"], state["cursor"]
        self.rng.bit_generator.state = state["rng"]
        self.data = {}
        if state["data"]:
            self.data = {k: np.zeros((self.capacity, *v.shape[1:]), np.float32)
                         for k, v in state["data"].items()}
            for key, value in state["data"].items():
                self.data[key][:self.size] = value


def transitions(episodes: Iterable[MultiAgentEpisode], module_id: str,
                bootstrap_truncation: bool) -> dict[str, np.ndarray]:
    """Every transition of the agents mapped to `module_id`, stacked.

    The terminal flag is set on the last step of a finished episode unless that end was the
    time limit and `bootstrap_truncation` is on (read from the env's "outcome" info, since
    RLlib's MultiAgentEpisode marks every agent terminated once all are done).
    """
    parts = {key: [] for key in _FIELDS}
    for episode in episodes:
        for agent_id, agent_episode in episode.agent_episodes.items():
            steps = len(agent_episode)
            if steps == 0 or episode.module_for(agent_id) != module_id:
                continue
            obs = np.asarray(agent_episode.get_observations(slice(0, steps + 1)), np.float32)
            terminated = np.zeros(steps, np.float32)
            if agent_episode.is_done:
                timeout = is_timeout(agent_episode.get_infos(-1))
                terminated[-1] = 0.0 if (timeout and bootstrap_truncation) else 1.0
            parts[Columns.OBS].append(obs[:-1])
            parts[Columns.NEXT_OBS].append(obs[1:])
            parts[Columns.ACTIONS].append(np.asarray(agent_episode.get_actions(slice(0, steps)), np.float32))
            parts[Columns.REWARDS].append(np.asarray(agent_episode.get_rewards(slice(0, steps)), np.float32))
            parts[Columns.TERMINATEDS].append(terminated)
    if not parts[Columns.REWARDS]:
        return {key: np.zeros((0,), np.float32) for key in _FIELDS}
    return {key: np.concatenate(value) for key, value in parts.items()}
