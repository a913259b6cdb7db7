"""Attacker ensembles and the reports that expose a defender's overfitting (SPEC section 7).

An ensemble is a named set of attacker pool members with mixing weights (APF can be one). A
defender evaluated against it gets its success against each member, against the mixture (the
weighted mean: the success it would have if each episode drew its attacker from the weights) and
against the worst member. The overfitting report compares three groups of attackers: those the
defender trained against, APF (the paper's original attacker) and held-out snapshots it never met.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from arboids.stats import wilson_interval
from arboids.training.sampling import mixing_weights

from .cells import read_counts
from .limits import NAME_PATTERN

Z95 = 1.959964


@dataclass(frozen=True)
class Ensemble:
    """Members and mixing weights; the weights are stored normalised to sum to 1."""

    name: str
    members: tuple[str, ...]
    weights: tuple[float, ...]

    def __post_init__(self) -> None:
        # Same rule as league names: ensemble names appear in URLs and on the command line.
        if not isinstance(self.name, str) or not re.fullmatch(NAME_PATTERN, self.name):
            raise ValueError(f"ensemble name {self.name!r} is not valid (lower-case letters, "
                             f"digits, '_' and '-', starting with a letter or digit, at most 64 "
                             f"characters)")
        members, weights = tuple(self.members), tuple(float(w) for w in self.weights)
        if not members:
            raise ValueError(f"ensemble {self.name!r} has no members")
        if len(members) != len(weights):
            raise ValueError(f"ensemble {self.name!r}: {len(members)} members but "
                             f"{len(weights)} weights")
        if len(set(members)) != len(members):
            raise ValueError(f"ensemble {self.name!r} repeats a member: {list(members)}")
        try:
            mixture = mixing_weights(dict(zip(members, weights)))
        except ValueError as error:
            raise ValueError(f"ensemble {self.name!r}: {error}") from None
        object.__setattr__(self, "members", members)
        object.__setattr__(self, "weights", tuple(mixture.values()))

    @classmethod
    def from_weights(cls, name: str, weights: Mapping[str, float]) -> Ensemble:
        return cls(name, tuple(weights), tuple(weights.values()))

    def mixture(self) -> dict[str, float]:
        """{member: normalised weight}, in member order."""
        return dict(zip(self.members, self.weights))


def pool_mixture(scripted: Mapping[str, bool], scripted_weight: float,
                 shares: Mapping[str, float] | None = None) -> dict[str, float]:
    """Mixing weights over a whole frozen pool, `scripted` mapping each member to whether it is
    scripted: the scripted members share `scripted_weight` and the learned ones the rest, each
    group equally. A group that is empty passes its share to the other. `shares` fixes the share
    of named members (e.g. {"apf": 0.25}, so that APF keeps its own among many scripted
    attackers): it comes out of the member's group, whose other members split the rest."""
    if not scripted:
        raise ValueError("the pool is empty")
    if not 0 <= scripted_weight <= 1:
        raise ValueError(f"scripted_weight must lie in [0, 1], got {scripted_weight!r}")
    shares = dict(shares or {})
    unknown = sorted(set(shares) - set(scripted))
    if unknown:
        raise ValueError(f"shares name members that are not in the pool: {', '.join(unknown)}")
    n_scripted = sum(scripted.values())
    if n_scripted == len(scripted):
        scripted_weight = 1.0
    elif n_scripted == 0:
        scripted_weight = 0.0
    weights = {}
    for is_scripted, group_weight in ((True, scripted_weight), (False, 1 - scripted_weight)):
        group = [name for name, kind in scripted.items() if kind == is_scripted]
        fixed = sum(shares.get(name, 0.0) for name in group)
        if fixed > group_weight + 1e-9:
            raise ValueError(f"the shares of {', '.join(n for n in group if n in shares)} "
                             f"({fixed:g}) exceed their group's {group_weight:g}")
        rest = [name for name in group if name not in shares]
        for name in group:
            weights[name] = shares[name] if name in shares else (group_weight - fixed) / len(rest)
    total = sum(weights.values())
    return {name: weights[name] / total for name in scripted}


@dataclass(frozen=True)
class MemberSuccess:
    member_id: str
    weight: float
    episodes: int
    successes: int
    success_rate: float
    ci95: tuple[float, float]


@dataclass(frozen=True)
class EnsembleReport:
    name: str
    members: tuple[MemberSuccess, ...]
    mixture_success: float
    mixture_ci95: tuple[float, float]
    worst_member: MemberSuccess


def ensemble_report(per_member_counts: Mapping[str, Any],
                    weights: Ensemble | Mapping[str, float]) -> EnsembleReport:
    """A defender's success against each ensemble member, the mixture and the worst member.

    `per_member_counts` maps attacker ids to OutcomeCounts-like results (episodes, successes);
    ids outside the ensemble are ignored. The mixture interval is a normal approximation that
    adds the members' variances (Agresti-Coull estimates, so 0 % and 100 % cells still count).
    """
    ensemble = (weights if isinstance(weights, Ensemble)
                else Ensemble.from_weights("ad-hoc", weights))
    missing = [m for m in ensemble.members if m not in per_member_counts]
    if missing:
        raise ValueError(f"ensemble {ensemble.name!r}: no results for members {missing}")
    rows, variance = [], 0.0
    for member_id, weight in zip(ensemble.members, ensemble.weights):
        episodes, successes = read_counts(per_member_counts[member_id])
        if episodes == 0:
            raise ValueError(f"ensemble {ensemble.name!r}: member {member_id!r} has 0 episodes")
        rows.append(MemberSuccess(member_id, weight, episodes, successes, successes / episodes,
                                  wilson_interval(successes, episodes)))
        adjusted_n = episodes + Z95**2
        p_adj = (successes + Z95**2 / 2) / adjusted_n
        variance += weight**2 * p_adj * (1 - p_adj) / adjusted_n
    mixture = sum(r.weight * r.success_rate for r in rows)
    half = Z95 * math.sqrt(variance)
    worst = min(rows, key=lambda r: r.success_rate)  # first in ensemble order on ties
    return EnsembleReport(ensemble.name, tuple(rows), mixture,
                          (max(0.0, mixture - half), min(1.0, mixture + half)), worst)


@dataclass(frozen=True)
class GroupSuccess:
    """Pooled success against a group of attackers (equal episodes per cell = mean of rates)."""

    member_ids: tuple[str, ...]
    episodes: int
    successes: int
    success_rate: float
    ci95: tuple[float, float]


@dataclass(frozen=True)
class OverfittingReport:
    trained: GroupSuccess
    apf: GroupSuccess
    held_out: GroupSuccess | None
    # Positive gaps mean the defender does better against what it trained on: overfitting.
    gap_vs_apf: float
    gap_vs_held_out: float | None


def _group(counts: Mapping[str, Any], ids: tuple[str, ...], label: str) -> GroupSuccess:
    missing = [m for m in ids if m not in counts]
    if missing:
        raise ValueError(f"no results for {label} attackers {missing}")
    pairs = [read_counts(counts[m]) for m in ids]
    episodes, successes = sum(e for e, _ in pairs), sum(s for _, s in pairs)
    if episodes == 0:
        raise ValueError(f"{label} attackers {list(ids)} have 0 episodes")
    return GroupSuccess(ids, episodes, successes, successes / episodes,
                        wilson_interval(successes, episodes))


def overfitting_report(counts: Mapping[str, Any], trained_against: Iterable[str],
                       held_out: Iterable[str] = (), apf_id: str = "apf") -> OverfittingReport:
    """Compare a defender's success against its training opponents, APF and held-out attackers.

    `counts` maps attacker ids to the defender's evaluation results. APF may also be among the
    training opponents (the first defender phase trains against it); held-out attackers may not.
    """
    trained, unseen = tuple(dict.fromkeys(trained_against)), tuple(dict.fromkeys(held_out))
    if not trained:
        raise ValueError("trained_against is empty: name the attackers the defender trained with")
    overlap = sorted(set(trained) & set(unseen))
    if overlap:
        raise ValueError(f"attackers {overlap} are both trained-against and held-out")
    trained_group = _group(counts, trained, "trained-against")
    apf_group = _group(counts, (apf_id,), "APF")
    held_group = _group(counts, unseen, "held-out") if unseen else None
    return OverfittingReport(
        trained_group, apf_group, held_group,
        trained_group.success_rate - apf_group.success_rate,
        None if held_group is None else trained_group.success_rate - held_group.success_rate)


def split_by_age(opponent_ids: Mapping[str, int], member_id: int) -> tuple[list[str], list[str]]:
    """(opponents older than the member, younger ones) by pool id, for `overfitting_report`.

    A training snapshot met the attackers that were in the pool before it (ids are given in
    order of arrival) and never the ones added after it: those are its held-out attackers.
    """
    older = [name for name, index in opponent_ids.items() if index < member_id]
    younger = [name for name, index in opponent_ids.items() if index > member_id]
    return older, younger
