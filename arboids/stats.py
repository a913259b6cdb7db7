"""The statistics every layer reports: outcome counts of evaluation episodes and their Wilson
intervals. Only numpy: the league's pure rules and its storage use them without the simulator."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class OutcomeCounts:
    """Outcomes of a set of evaluation episodes (`arboids.envs.rollout.count_outcomes`)."""

    episodes: int
    breach: int
    collision: int
    capture: int
    passed: int
    timeout: int

    @property
    def successes(self) -> int:
        return self.capture + self.timeout

    @property
    def success_rate(self) -> float:
        return self.successes / self.episodes if self.episodes else float("nan")

    @property
    def attacker_success_rate(self) -> float:
        """The attacker wins by reaching the target or, under the release rule, by getting past
        every defender; a collision is the defenders' loss, not the attacker's win."""
        return (self.breach + self.passed) / self.episodes if self.episodes else float("nan")

    def ci95(self) -> tuple[float, float]:
        return wilson_interval(self.successes, self.episodes)

    def as_dict(self) -> dict:
        low, high = self.ci95()
        return {
            "episodes": self.episodes,
            "success_rate": self.success_rate,
            "ci95": [low, high],
            "capture": self.capture,
            "breach": self.breach,
            "collision": self.collision,
            "timeout": self.timeout,
            "passed": self.passed,
        }


def wilson_interval(successes: int, trials: int, z: float = 1.959964) -> tuple[float, float]:
    """95% Wilson score interval for a binomial proportion."""
    if trials == 0:
        return (0.0, 1.0)
    p = successes / trials
    denom = 1 + z**2 / trials
    centre = (p + z**2 / (2 * trials)) / denom
    half = z * np.sqrt(p * (1 - p) / trials + z**2 / (4 * trials**2)) / denom
    return (float(max(0.0, centre - half)), float(min(1.0, centre + half)))


def rate_text(rate: float) -> str:
    """A success rate for a progress line; '–' while no episode has finished (NaN)."""
    return "–" if np.isnan(rate) else f"{rate:.0%}"
