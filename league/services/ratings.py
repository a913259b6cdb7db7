"""Ratings: OpenSkill leaderboards from the stored matches, and the Nash view of the matrix."""

from __future__ import annotations

from dataclasses import dataclass

from ..domain.ratings import NashResult, complete_subset, leaderboards, nash_averaging
from ..storage import repository
from ..storage.models import PoolMember, Rating
from .leagues import LeagueHandle
from .matrix import matrix, named_cells


def update_ratings(league: LeagueHandle) -> dict[str, list[tuple[Rating, PoolMember]]]:
    """Re-rate every member from the stored evaluation matches (never training episodes)."""
    current = matrix(league)
    boards = leaderboards(named_cells(current))
    by_name = {m.name: m for m in current.defenders + current.attackers}
    with league.sessions.begin() as session:
        for role, rows in boards.items():
            repository.replace_ratings(
                session=session, league_id=league.league_id, role=role,
                ratings={by_name[row.member_id].id: (row.mu, row.sigma) for row in rows})
    return ratings(league)


def ratings(league: LeagueHandle) -> dict[str, list[tuple[Rating, PoolMember]]]:
    """Stored leaderboards per role, best (highest mu - 3 sigma) first."""
    with league.sessions() as session:
        rows = repository.list_ratings(session=session, league_id=league.league_id)
    return {role: [(r, m) for r, m in rows if r.role == role] for role in ("defender", "attacker")}


@dataclass(frozen=True)
class NashView:
    result: NashResult | None
    left_out: list[str]  # members whose cells are not all played yet


def nash(league: LeagueHandle) -> NashView:
    """Nash averaging over the members whose cells are all played (the others are listed)."""
    current = matrix(league)
    by_name = {m.name: m for m in current.defenders + current.attackers}
    defenders, attackers, left_out = complete_subset(
        [d.name for d in current.defenders], [a.name for a in current.attackers],
        lambda d, a: current.cell(by_name[d], by_name[a]) is not None)
    if not defenders:
        return NashView(None, left_out)
    success = [[current.cell(by_name[d], by_name[a]).counts.success_rate for a in attackers]
               for d in defenders]
    return NashView(nash_averaging(success, defenders, attackers), left_out)
