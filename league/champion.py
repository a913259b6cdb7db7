"""The league's champion defender, chosen by robustness rather than by recency.

A league's last snapshot is not its most robust one: a round that fixes one weakness can open
two. The champion is the defender snapshot (or start) with the best worst case over
- its fixed-seed evaluations (evaluations.csv) against APF and every gauntlet attacker, which
  no learner trains against, and
- its cross-play matrix cells against every attacker of the pool (the zoo, learned snapshots,
  imported probes) that every candidate has played, once the matrix holds them,
ties going to the better mean, then to the later snapshot. Every candidate plays the same
seeded episodes in each of these, so the comparison is on equal terms.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

from . import curves
from .services import matrix
from .services.leagues import LeagueHandle

JUDGED = ("scripted", "gauntlet")  # the rows a champion is judged on


@dataclass(frozen=True)
class Champion:
    member: str
    worst: float  # lowest defender success over the judged opponents
    worst_opponent: str
    mean: float
    opponents: int  # how many it was judged on
    candidates: int  # defender snapshots compared

    def as_dict(self) -> dict:
        return asdict(self)


def champion(league: LeagueHandle) -> Champion | None:
    """The most robust defender snapshot, or None before the first one."""
    scores: dict[str, dict[str, float]] = {}
    for row in curves.read_rows(league.directory / curves.EVALUATIONS_FILE):
        if row.get("side") == "defender" and row.get("against") in JUDGED:
            try:
                scores.setdefault(row["member"], {})[row["opponent"]] = float(
                    row["defender_success"])
            except (KeyError, ValueError):
                continue  # a hand-edited row: judged on what can be read
    if not scores:
        return None
    for attacker, rates in _matrix_columns(league, list(scores)).items():
        for member, rate in rates.items():
            # A matrix cell and an evaluation against the same attacker are both evidence:
            # the worse of the two counts.
            scores[member][attacker] = min(rate, scores[member].get(attacker, rate))
    order = {member: index for index, member in enumerate(scores)}

    def merit(member: str) -> tuple[float, float, int]:
        rates = scores[member].values()
        return min(rates), sum(rates) / len(rates), order[member]

    best = max(scores, key=merit)
    worst_opponent = min(scores[best], key=scores[best].get)
    worst, mean, _ = merit(best)
    return Champion(best, worst, worst_opponent, mean, len(scores[best]), len(scores))


def champion_name(league: LeagueHandle) -> str | None:
    """The champion's member name, or None before the first evaluated defender snapshot."""
    best = champion(league)
    return None if best is None else best.member


def _matrix_columns(league: LeagueHandle, candidates: list[str]) -> dict[str, dict[str, float]]:
    """{attacker: {candidate: defender success}} for the attackers every candidate has played."""
    current = matrix.matrix(league)
    defenders = {m.name: m for m in current.defenders if m.name in candidates}
    columns = {}
    for attacker in current.attackers:
        cells = {name: current.cell(member, attacker) for name, member in defenders.items()}
        if len(cells) == len(candidates) and all(cells.values()):
            columns[attacker.name] = {name: cell.counts.success_rate
                                      for name, cell in cells.items()}
    return columns
