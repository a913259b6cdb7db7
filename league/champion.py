"""The league's champion defender, chosen by robustness rather than by recency.

A league's last snapshot is not its most robust one: a round that fixes one weakness can open
two. The champion is the defender snapshot with the best worst case over its fixed-seed
evaluations (evaluations.csv) against APF and every gauntlet attacker, ties going to the better
mean, then to the later snapshot. Every snapshot plays the same seeded episodes, so the
comparison is on equal terms; none of these attackers was trained against by a learner except
APF, which is in every defender's pool.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

from . import curves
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
    order = {member: index for index, member in enumerate(scores)}

    def merit(member: str) -> tuple[float, float, int]:
        rates = scores[member].values()
        return min(rates), sum(rates) / len(rates), order[member]

    best = max(scores, key=merit)
    worst_opponent = min(scores[best], key=scores[best].get)
    worst, mean, _ = merit(best)
    return Champion(best, worst, worst_opponent, mean, len(scores[best]), len(scores))
