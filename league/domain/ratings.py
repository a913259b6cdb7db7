"""Ratings from evaluation matches: OpenSkill leaderboards per role and Nash averaging.

The game is asymmetric (a defender team against one attacker), so every snapshot is one player
rated only in its own role: a defender's mu is comparable with other defenders' mu, never with an
attacker's. Keeping the roles apart absorbs the role advantage (defenders win most episodes at
low agility, few at high) instead of letting it inflate one side's numbers.

(a) `leaderboards`: OpenSkill's Plackett-Luce model, one two-player match per evaluation episode.
(b) `nash_averaging`: the maximum-entropy Nash equilibrium of the zero-sum game "defender success"
    and each member's score against the opponent's equilibrium mixture; it says which defenders
    hold up against the attackers that matter, and ignores redundant copies of a member.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from openskill.models import PlackettLuce
from scipy.optimize import linprog, minimize

from .cells import Cell, MemberId, merge_cells

ROLES = ("defender", "attacker")


@dataclass(frozen=True)
class RatingRow:
    member_id: MemberId
    role: str
    mu: float
    sigma: float
    ordinal: float  # conservative score mu - 3 sigma: the leaderboard's sort key
    matches: int  # evaluation episodes played in this role
    wins: int


def _episode_results(cells: Sequence[Cell]) -> Iterator[tuple[Cell, bool]]:
    """Each cell's episodes as (cell, defender_won), interleaved round-robin across cells.

    Online rating updates depend on order. Cells only keep counts, so the s wins of a cell are
    spread evenly over its n episodes (episode e is a win iff floor((e+1)s/n) > floor(es/n)) and
    cells take turns, so no cell or streak dominates the last updates.
    """
    for e in range(max((c.episodes for c in cells), default=0)):
        for cell in cells:
            if e < cell.episodes:
                s, n = cell.successes, cell.episodes
                yield cell, (e + 1) * s // n > e * s // n


def leaderboards(cells: Iterable[Any]) -> dict[str, list[RatingRow]]:
    """{"defender": rows, "attacker": rows}, best first, from evaluation cells.

    `cells` are objects or mappings with defender_id, attacker_id, episodes, successes (one pair
    may appear several times; its counts are summed). The result depends only on the counts.
    """
    ordered = list(merge_cells(cells).values())
    model = PlackettLuce()
    ratings = {(role, member): model.rating()
               for role, member in [("defender", c.defender_id) for c in ordered]
               + [("attacker", c.attacker_id) for c in ordered]}
    for cell, defender_won in _episode_results(ordered):
        d_key, a_key = ("defender", cell.defender_id), ("attacker", cell.attacker_id)
        [[ratings[d_key]], [ratings[a_key]]] = model.rate(
            [[ratings[d_key]], [ratings[a_key]]], ranks=[0, 1] if defender_won else [1, 0])
    played = {key: [0, 0] for key in ratings}  # [matches, wins]
    for c in ordered:
        for key, wins in ((("defender", c.defender_id), c.successes),
                          (("attacker", c.attacker_id), c.episodes - c.successes)):
            played[key][0] += c.episodes
            played[key][1] += wins
    boards: dict[str, list[RatingRow]] = {role: [] for role in ROLES}
    for (role, member), rating in ratings.items():
        boards[role].append(RatingRow(member, role, float(rating.mu), float(rating.sigma),
                                      float(rating.ordinal()), *played[(role, member)]))
    for rows in boards.values():
        rows.sort(key=lambda r: (-r.ordinal, -r.mu, str(r.member_id)))
    return boards


@dataclass(frozen=True)
class NashResult:
    value: float  # defender success when both sides play their equilibrium mixtures
    defender_mixture: dict[MemberId, float]
    attacker_mixture: dict[MemberId, float]
    defender_scores: dict[MemberId, float]  # success against the attacker mixture
    attacker_scores: dict[MemberId, float]  # 1 - success of the defender mixture against it

    def ranked(self, role: str) -> list[tuple[MemberId, float]]:
        """(member, score) of one role, best first; ties by id."""
        if role not in ROLES:
            raise ValueError(f"role must be one of {ROLES}, got {role!r}")
        scores = self.defender_scores if role == "defender" else self.attacker_scores
        return sorted(scores.items(), key=lambda item: (-item[1], str(item[0])))


# Strategies within this of the game value count as equilibria for the entropy tie-break.
_VALUE_TOL = 1e-12


def _maxent_maximin(payoff: np.ndarray) -> tuple[np.ndarray, float]:
    """The row player's maximum-entropy maximin mixture of `payoff` and the game value.

    First a linear program finds the value v = max_x min_j (x^T P)_j; the maximin mixtures form
    the polytope {x >= 0, sum x = 1, x^T P >= v}, and among them the entropy maximiser is unique.
    """
    m, n = payoff.shape
    lp = linprog(c=np.r_[np.zeros(m), -1.0],
                 A_ub=np.c_[-payoff.T, np.ones(n)], b_ub=np.zeros(n),
                 A_eq=np.r_[np.ones(m), 0.0][None], b_eq=[1.0],
                 bounds=[(0, None)] * m + [(None, None)], method="highs")
    if not lp.success:
        raise RuntimeError(f"Nash linear program failed: {lp.message}")
    value, x_lp = -lp.fun, lp.x[:m]

    def neg_entropy(x):
        x = np.clip(x, 1e-12, None)
        return float(x @ np.log(x)), np.log(x) + 1.0

    res = minimize(neg_entropy, x_lp, jac=True, method="SLSQP", bounds=[(0, 1)] * m,
                   constraints=[{"type": "eq", "fun": lambda x: x.sum() - 1,
                                 "jac": lambda x: np.ones(m)},
                                {"type": "ineq", "fun": lambda x: x @ payoff - value + _VALUE_TOL,
                                 "jac": lambda x: payoff.T}],
                   options={"ftol": 1e-12, "maxiter": 500})
    x = np.clip(res.x, 0, None)
    x /= x.sum()
    # SLSQP can stop short; the LP vertex is always an equilibrium, so keep it over a bad answer.
    if not res.success or (x @ payoff).min() < value - 1e-6:
        x = x_lp
    return x, value


def nash_averaging(success_matrix: Any, defender_ids: Sequence[MemberId],
                   attacker_ids: Sequence[MemberId]) -> NashResult:
    """Maximum-entropy Nash equilibrium of the defender-success game and Nash-averaged scores.

    `success_matrix[i, j]` is defender i's success rate against attacker j; the defender
    maximises it, the attacker minimises it. Every cell must have been played.
    """
    matrix = np.asarray(success_matrix, dtype=float)
    d_ids, a_ids = list(defender_ids), list(attacker_ids)
    if matrix.ndim != 2 or matrix.shape != (len(d_ids), len(a_ids)) or matrix.size == 0:
        raise ValueError(f"success_matrix has shape {matrix.shape}; expected a non-empty "
                         f"({len(d_ids)}, {len(a_ids)}) matrix for the given ids")
    for role, ids in (("defender", d_ids), ("attacker", a_ids)):
        if len(set(ids)) != len(ids):
            raise ValueError(f"{role} ids repeat: {ids}")
    missing = [(d_ids[i], a_ids[j]) for i, j in zip(*np.nonzero(np.isnan(matrix)))]
    if missing:
        raise ValueError(f"cells not played yet (defender, attacker): {missing}")
    if not np.all((matrix >= 0) & (matrix <= 1)):
        raise ValueError(f"success rates must lie in [0, 1], got {matrix.tolist()}")
    x, value = _maxent_maximin(matrix)
    y, _ = _maxent_maximin(-matrix.T)  # the attacker maximises failure
    return NashResult(
        value=float(value),
        defender_mixture=dict(zip(d_ids, x.tolist())),
        attacker_mixture=dict(zip(a_ids, y.tolist())),
        defender_scores=dict(zip(d_ids, (matrix @ y).tolist())),
        attacker_scores=dict(zip(a_ids, (1.0 - x @ matrix).tolist())),
    )


def complete_subset(defenders: Sequence[MemberId], attackers: Sequence[MemberId],
                    played: Callable[[MemberId, MemberId], bool],
                    ) -> tuple[list[MemberId], list[MemberId], list[MemberId]]:
    """The largest-first subgame whose cells are all `played`, for `nash_averaging`.

    Drops, one at a time, the member with the most unplayed cells (defenders first on a tie)
    until the rest of the matrix is complete. Returns (defenders, attackers, dropped in order);
    when one side empties, the other side's members are dropped too.
    """
    kept = {"defender": list(defenders), "attacker": list(attackers)}
    dropped: list[MemberId] = []
    while kept["defender"] and kept["attacker"]:
        gaps = {("defender", d): sum(not played(d, a) for a in kept["attacker"])
                for d in kept["defender"]}
        gaps |= {("attacker", a): sum(not played(d, a) for d in kept["defender"])
                 for a in kept["attacker"]}
        (role, worst), missing = max(gaps.items(), key=lambda item: item[1])
        if missing == 0:
            break
        kept[role].remove(worst)
        dropped.append(worst)
    if not kept["defender"] or not kept["attacker"]:
        dropped += kept["defender"] + kept["attacker"]
        return [], [], dropped
    return kept["defender"], kept["attacker"], dropped
