"""Flat numpy replay of the learner's transitions.

RLlib's episode replay buffer builds Python episode objects for every sampled item (~35 ms a
batch on this machine, docs/benchmarks.md); this ring buffer samples index arrays and hands the
learner a ready batch. With parameter sharing every defender's transition lands in the one
buffer of the shared module.
"""

from __future__ import annotations

import numpy as np
from ray.rllib.core.columns import Columns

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
        """`batch_size` transitions drawn uniformly, with replacement."""
        rows = self.rng.integers(0, self.size, batch_size)
        return {key: value[rows] for key, value in self.data.items()}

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


def replay_rows(transitions: dict[str, np.ndarray], bootstrap_truncation: bool) -> dict[str, np.ndarray]:
    """The env runner's transitions as replay rows: the stored terminal flag is a true end, or
    a time-limit end when `bootstrap_truncation` is off (the authors' release stores time-outs
    as terminal)."""
    done = transitions[Columns.TERMINATEDS]
    if not bootstrap_truncation:
        done = done | transitions[Columns.TRUNCATEDS]
    return {**{key: transitions[key] for key in _FIELDS[:-1]},
            Columns.TERMINATEDS: done.astype(np.float32)}
