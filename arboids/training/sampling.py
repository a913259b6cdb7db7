"""Per-episode choice of the frozen opponent: latest, uniform, PFSP, or a mixture of the pool.

RLlib's `policy_mapping_fn` calls `OpponentSampler.sample(episode.id_)` for every agent of an
episode; because the pick depends only on the seed (and the sampler's state), all agents of one
episode get the same opponent.

PFSP (prioritised fictitious self-play) weights each opponent by f(p), p being the learner's
recent win rate against it:  f_hard(p) = (1 - p)^k  (play the opponents you lose to) and
f_var(p) = p (1 - p)  (play the opponents you are level with). Fixed `shares` keep named members
in play whatever the learner's win rate against them (e.g. APF, which PFSP stops drawing once the
learner mostly beats it, while the learner forgets it); PFSP weights the rest of the pool.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterable, Mapping, Sequence
from typing import Literal, overload

import numpy as np

from arboids.seeds import derive_seed

Weighting = Literal["hard", "var"]
Mode = Literal["latest", "uniform", "pfsp", "ensemble"]
MODES: tuple[str, ...] = ("latest", "uniform", "pfsp", "ensemble")
WEIGHTINGS: tuple[str, ...] = ("hard", "var")


def mixing_weights(weights: Mapping[str, float]) -> dict[str, float]:
    """`weights` normalised to sum to 1, in the same order; ValueError unless every weight is
    finite and >= 0 and one is above 0."""
    bad = [w for w in weights.values() if not (math.isfinite(w) and w >= 0)]
    if bad:
        raise ValueError(f"weights must be finite and >= 0, got {bad}")
    total = sum(weights.values())
    if total <= 0:
        raise ValueError("weights must not all be zero")
    return {member: w / total for member, w in weights.items()}


@overload
def pfsp_weights(win_rates: Mapping[str, float], weighting: Weighting = ...,
                 k: float = ...) -> dict[str, float]: ...
@overload
def pfsp_weights(win_rates: Sequence[float] | np.ndarray, weighting: Weighting = ...,
                 k: float = ...) -> np.ndarray: ...
def pfsp_weights(win_rates, weighting="hard", k=2.0):
    """Normalised PFSP sampling weights from the learner's win rate against each opponent.

    A mapping {opponent: p} gives a dict in the same order; a sequence gives an array. When every
    raw weight is zero (hard: the learner beats everyone; var: every p is 0 or 1) the weights are
    uniform, so sampling never stalls.
    """
    if weighting not in WEIGHTINGS:
        raise ValueError(f"weighting must be one of {WEIGHTINGS}, got {weighting!r}")
    if not np.isfinite(k) or k < 0:
        raise ValueError(f"k must be a finite number >= 0, got {k!r}")
    keys = list(win_rates) if isinstance(win_rates, Mapping) else None
    p = np.asarray(list(win_rates.values()) if keys is not None else win_rates, dtype=float)
    if p.ndim != 1 or p.size == 0:
        raise ValueError(f"win_rates must be a non-empty 1-D collection, got shape {p.shape}")
    if not np.all((p >= 0) & (p <= 1)):  # also rejects NaN
        raise ValueError(f"win rates must lie in [0, 1], got {p.tolist()}")
    raw = (1.0 - p) ** k if weighting == "hard" else p * (1.0 - p)
    total = raw.sum()
    weights = raw / total if total > 0 else np.full(p.size, 1.0 / p.size)
    return dict(zip(keys, weights.tolist())) if keys is not None else weights


class WinRateTracker:
    """The learner's recent win rate against each opponent, from its training episodes.

    Over the last `window` episodes against an opponent, with a Beta prior worth
    `prior_episodes` episodes of mean `prior`: p = (wins + prior * prior_episodes) /
    (episodes + prior_episodes). An unseen opponent has p = prior, and a single lucky episode
    does not swing PFSP to 0 or 1 (the default is Laplace's rule of succession).
    """

    def __init__(self, window: int = 100, prior: float = 0.5, prior_episodes: float = 2.0) -> None:
        if not isinstance(window, int) or window < 1:
            raise ValueError(f"window must be an integer >= 1, got {window!r}")
        if not 0 <= prior <= 1:
            raise ValueError(f"prior must be in [0, 1], got {prior!r}")
        if not prior_episodes >= 0:
            raise ValueError(f"prior_episodes must be >= 0, got {prior_episodes!r}")
        self.window = window
        self.prior = prior
        self.prior_episodes = prior_episodes
        self._results: dict[str, deque[bool]] = {}

    def clear(self) -> None:
        """Forget every result."""
        self._results.clear()

    def record(self, opponent_id: str, learner_won: bool) -> None:
        """Fold one finished training episode against `opponent_id` into its win rate."""
        results = self._results.setdefault(opponent_id, deque(maxlen=self.window))
        results.append(bool(learner_won))

    def win_rate(self, opponent_id: str) -> float:
        results = self._results.get(opponent_id, ())
        if not results and self.prior_episodes == 0:
            return self.prior
        return ((sum(results) + self.prior * self.prior_episodes)
                / (len(results) + self.prior_episodes))

    def win_rates(self, opponent_ids: Iterable[str]) -> dict[str, float]:
        return {o: self.win_rate(o) for o in opponent_ids}

    def episodes(self, opponent_id: str) -> int:
        """Episodes against `opponent_id` inside the window (at most `window`)."""
        return len(self._results.get(opponent_id, ()))

    def history(self, opponent_id: str) -> list[bool]:
        """The learner's results inside the window, oldest first: replaying them with `record`
        into a new tracker (e.g. for the learner's next phase) restores this win rate."""
        return list(self._results.get(opponent_id, ()))


class OpponentSampler:
    """Chooses the frozen opponent of each training episode.

    Modes: "latest" (the newest pool member), "uniform" (over the pool), "pfsp" (PFSP weights
    from `tracker`; members named in `shares` have those fixed probabilities instead, and PFSP
    splits what they leave), "ensemble" (the weights of `mixture`, normalised; its members are
    the pool).
    """

    def __init__(self, mode: Mode, pool: Iterable[str] = (), *,
                 tracker: WinRateTracker | None = None, weighting: Weighting = "hard",
                 k: float = 2.0, mixture: Mapping[str, float] | None = None,
                 shares: Mapping[str, float] | None = None) -> None:
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
        if weighting not in WEIGHTINGS:
            raise ValueError(f"weighting must be one of {WEIGHTINGS}, got {weighting!r}")
        self.shares = dict(shares or {})
        if self.shares and mode != "pfsp":
            raise ValueError(f"shares are for mode 'pfsp', not {mode!r}")
        if not all(math.isfinite(s) and 0 < s <= 1 for s in self.shares.values()):
            raise ValueError(f"shares must lie in (0, 1], got {list(self.shares.values())}")
        if sum(self.shares.values()) > 1 + 1e-9:
            raise ValueError(f"shares add up to {sum(self.shares.values()):g}, more than 1")
        self.mode = mode
        self.weighting = weighting
        self.k = k
        self.tracker = tracker if tracker is not None else WinRateTracker()
        self.mixture = None if mixture is None else mixing_weights(mixture)
        self._pool: list[str] = []
        if mode == "ensemble":
            if mixture is None:
                raise ValueError("mode 'ensemble' needs a mixture")
            if list(pool):
                raise ValueError("mode 'ensemble' takes its pool from the mixture; pass no pool")
            self._pool = list(self.mixture)
        else:
            if mixture is not None:
                raise ValueError(f"a mixture is only used by mode 'ensemble', not {mode!r}")
            for member_id in pool:
                self.add(member_id)
        absent = sorted(set(self.shares) - set(self._pool))
        if absent:  # members are never removed, so a share found now is found at every draw
            raise ValueError(f"shares name members that are not in the pool: {', '.join(absent)}")

    @property
    def pool(self) -> tuple[str, ...]:
        """Pool members, oldest first."""
        return tuple(self._pool)

    def add(self, member_id: str) -> None:
        """Add a new frozen snapshot; it becomes the latest."""
        if self.mode == "ensemble":
            raise ValueError("an ensemble's members are fixed; build a new sampler instead")
        if not isinstance(member_id, str) or not member_id:
            raise ValueError(f"member ids are non-empty strings, got {member_id!r}")
        if member_id in self._pool:
            raise ValueError(f"member {member_id!r} is already in the pool")
        self._pool.append(member_id)

    def probabilities(self) -> dict[str, float]:
        """Probability of each pool member being picked for the next episode."""
        if not self._pool:
            raise ValueError("the opponent pool is empty: add a member before sampling")
        if self.mode == "latest":
            return {m: float(m == self._pool[-1]) for m in self._pool}
        if self.mode == "uniform":
            return {m: 1.0 / len(self._pool) for m in self._pool}
        if self.mode == "pfsp":
            return self._pfsp_probabilities()
        return dict(self.mixture)

    def _pfsp_probabilities(self) -> dict[str, float]:
        rest = [m for m in self._pool if m not in self.shares]
        if not rest:
            return mixing_weights({m: self.shares[m] for m in self._pool})
        left = max(0.0, 1.0 - sum(self.shares.values()))
        weights = pfsp_weights(self.tracker.win_rates(rest), self.weighting, self.k)
        return {m: self.shares[m] if m in self.shares else left * weights[m] for m in self._pool}

    def sample(self, seed: int | str | np.random.Generator) -> str:
        """One opponent id; the same seed (e.g. an episode id) and state give the same pick."""
        rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(
            derive_seed(seed))
        probs = self.probabilities()
        members = list(probs)
        return members[int(rng.choice(len(members), p=np.fromiter(probs.values(), float)))]
