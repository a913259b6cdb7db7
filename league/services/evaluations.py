"""Evaluating one member against the pool or an ensemble, from stored evaluation matches."""

from __future__ import annotations

from dataclasses import dataclass

from ..domain.ensembles import (
    Ensemble,
    EnsembleReport,
    OverfittingReport,
    ensemble_report,
    overfitting_report,
    split_by_age,
)
from ..errors import LeagueError
from ..storage.models import PoolMember
from ..storage.repository import CellTotals
from . import Progress
from .ensembles import get_ensemble
from .leagues import LeagueHandle
from .matrix import matrix, play_matrix
from .pool import get_member, pool


@dataclass(frozen=True)
class Evaluation:
    """A member's results against a set of opponents, from stored evaluation matches."""

    member: str
    side: str
    against: str  # "pool" or an ensemble name
    opponents: dict[str, CellTotals]  # opponent name -> totals (the member's view is counts)
    ensemble: EnsembleReport | None
    overfitting: OverfittingReport | None


def evaluate(league: LeagueHandle, member_name: str, against: str = "pool",
             progress: Progress | None = None) -> Evaluation:
    """Play what is missing of `member` vs the pool (or an ensemble), then report
    (`evaluation_report`)."""
    member, _, opponents = _evaluation_opponents(league, member_name, against)
    if member.side == "defender":
        play_matrix(league, defenders=[member.name], attackers=opponents, progress=progress)
    else:
        play_matrix(league, defenders=opponents, attackers=[member.name], progress=progress)
    return evaluation_report(league, member_name, against)


def evaluation_report(league: LeagueHandle, member_name: str,
                      against: str = "pool") -> Evaluation:
    """`member` vs the pool (or an ensemble) from the stored matches alone; refused while a
    cell is missing.

    Against an ensemble (defenders only): success vs each member, the mixture and the worst
    member. A trained defender against the pool also gets the overfitting report: attackers
    that were in the pool before it (trained against), APF, and those added after (held out).
    """
    member, mix, opponents = _evaluation_opponents(league, member_name, against)
    current = matrix(league)
    by_name = {m.name: m for m in current.defenders + current.attackers}
    results = {name: (current.cell(member, by_name[name]) if member.side == "defender"
                      else current.cell(by_name[name], member)) for name in opponents}
    missing = [name for name, cell in results.items() if cell is None]
    if missing:
        raise LeagueError(f"{member.name} has not played {', '.join(missing)} yet: evaluate it "
                          f"against {against}")
    counts = {name: cell.counts for name, cell in results.items()}
    report = ensemble_report(counts, mix) if mix else None
    overfit = None
    if mix is None and member.side == "defender" and member.phase is not None:
        trained, held_out = split_by_age({n: by_name[n].id for n in opponents}, member.id)
        overfit = overfitting_report(counts, trained, held_out)
    return Evaluation(member.name, member.side, against, results, report, overfit)


def _evaluation_opponents(league: LeagueHandle, member_name: str,
                          against: str) -> tuple[PoolMember, Ensemble | None, list[str]]:
    """(the member, the ensemble or None for the pool, the names of its opponents)."""
    member = get_member(league, member_name)
    mix = None if against == "pool" else get_ensemble(league, against)
    if mix is not None and member.side != "defender":
        raise LeagueError(f"ensembles are attackers: evaluate a defender against {against!r}, "
                          f"not the attacker {member_name!r}")
    opponent_side = "attacker" if member.side == "defender" else "defender"
    opponents = list(mix.members) if mix else [m.name for m in pool(league, opponent_side)]
    return member, mix, opponents
