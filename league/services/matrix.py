"""The cross-play matrix: its cells as stored, and filling it with evaluation rounds."""

from __future__ import annotations

from dataclasses import dataclass

from ..domain.rounds import next_round
from ..errors import LeagueError, NotFound
from ..storage import repository
from ..storage.models import PoolMember
from ..storage.repository import CellTotals
from . import Progress, pool
from .leagues import LeagueHandle


@dataclass(frozen=True)
class Matrix:
    defenders: list[PoolMember]
    attackers: list[PoolMember]
    cells: dict[tuple[int, int], CellTotals]  # (defender id, attacker id) -> totals

    def cell(self, defender: PoolMember, attacker: PoolMember) -> CellTotals | None:
        return self.cells.get((defender.id, attacker.id))


def matrix(league: LeagueHandle) -> Matrix:
    with league.sessions() as session:
        members = repository.list_members(session=session, league_id=league.league_id)
        totals = repository.matrix_totals(session=session, league_id=league.league_id)
    return Matrix([m for m in members if m.side == "defender"],
                  [m for m in members if m.side == "attacker"],
                  {(c.defender_id, c.attacker_id): c for c in totals})


def named_cells(current: Matrix) -> list[dict]:
    """The cells keyed by member name, as the domain and the evaluation seeds want them
    (names are stable across databases, ids are not)."""
    names = {m.id: m.name for m in current.defenders + current.attackers}
    return [{"defender_id": names[c.defender_id], "attacker_id": names[c.attacker_id],
             "episodes": c.episodes, "successes": c.successes} for c in current.cells.values()]


def play_matrix(league: LeagueHandle, *, defenders: list[str] | None = None,
                attackers: list[str] | None = None, episodes: int | None = None,
                progress: Progress | None = None) -> int:
    """Fill the cross-play matrix until each cell has `episodes` (default: episodes_per_cell).

    Rounds of `evaluation.episodes_per_cell` episodes go to the least-played cells first, as Ray
    tasks; round r of a cell plays from seed `evaluation.seed + r` and is committed as soon as
    its result arrives, so an interrupted run keeps every finished round. `defenders` /
    `attackers` (names) restrict the cells; returns the number of rounds played.
    """
    target = episodes if episodes is not None else league.config.evaluation.episodes_per_cell
    if target < 1:
        raise LeagueError(f"episodes must be >= 1, got {target}")
    played = 0
    while (count := _play_round(league, defenders, attackers, target, progress, played)):
        played += count
    return played


def _play_round(league: LeagueHandle, defenders: list[str] | None, attackers: list[str] | None,
                target: int, progress: Progress | None, played: int) -> int:
    """Play the next round (`domain.rounds`) of the cells below `target`; returns how many."""
    from ..evaluation import cross_play_cells, evaluate_cells

    settings = league.config.evaluation
    current = matrix(league)
    rows = _select(current.defenders, defenders, "defender")
    columns = _select(current.attackers, attackers, "attacker")
    ids = {m.name: m.id for m in rows + columns}
    names = {m.id: m.name for m in current.defenders + current.attackers}
    done = {(names[d], names[a]): (cell.episodes, cell.matches)
            for (d, a), cell in current.cells.items()}
    specs = {(spec.defender_id, spec.attacker_id): spec for spec in cross_play_cells(
        [pool.player(league, m) for m in rows], [pool.player(league, m) for m in columns],
        named_cells(current))}
    upcoming = next_round({cell: done.get(cell, (0, 0)) for cell in specs}, target,
                          settings.episodes_per_cell)
    if upcoming is None:
        return 0
    goal = played + upcoming.remaining
    seed = settings.seed + upcoming.index
    stored = 0

    def store(result) -> None:
        nonlocal stored
        with league.sessions.begin() as session:
            repository.record_match(
                session=session, defender_id=ids[result.defender_id],
                attacker_id=ids[result.attacker_id], seed=seed, counts=result.counts)
        stored += 1
        if progress is not None:
            progress((played + stored) / goal, f"{result.defender_id} vs {result.attacker_id}: "
                     f"{result.counts.success_rate:.0%} of {result.counts.episodes}")

    evaluate_cells([specs[cell] for cell in upcoming.cells], settings.episodes_per_cell, seed,
                   league.config.env, store, batch=settings.batch)
    return stored


def _select(members: list[PoolMember], names: list[str] | None, side: str) -> list[PoolMember]:
    if names is None:
        return members
    known = {m.name: m for m in members}
    unknown = [n for n in names if n not in known]
    if unknown:
        raise NotFound(f"no {side} members {unknown}")
    return [known[n] for n in names]
