"""Evaluation cells as the domain sees them: (defender, attacker, episodes, successes).

Storage rows, evaluation results and plain dicts all qualify; `read_cell` accepts any object or
mapping with those four fields, so the rules below never depend on where a cell came from.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any, NamedTuple

import numpy as np

MemberId = int | str  # storage uses integer keys, RLlib and the CLI use names


class Cell(NamedTuple):
    defender_id: MemberId
    attacker_id: MemberId
    episodes: int
    successes: int


def _field(obj: Any, name: str) -> Any:
    if isinstance(obj, dict):
        if name not in obj:
            raise ValueError(f"{obj!r} has no {name!r}")
        return obj[name]
    if not hasattr(obj, name):
        raise ValueError(f"{obj!r} has no {name!r}")
    return getattr(obj, name)


def read_counts(counts: Any) -> tuple[int, int]:
    """(episodes, successes) of an OutcomeCounts-like object or mapping, validated."""
    episodes, successes = _field(counts, "episodes"), _field(counts, "successes")
    if not isinstance(episodes, int | np.integer) or not isinstance(successes, int | np.integer):
        raise ValueError(f"episodes and successes must be integers in {counts!r}")
    if not 0 <= successes <= episodes:
        raise ValueError(f"need 0 <= successes <= episodes, got {successes} of {episodes} "
                         f"in {counts!r}")
    return int(episodes), int(successes)


def read_cell(cell: Any) -> Cell:
    episodes, successes = read_counts(cell)
    ids = _field(cell, "defender_id"), _field(cell, "attacker_id")
    for member_id in ids:
        if isinstance(member_id, bool) or not isinstance(member_id, int | str):
            raise ValueError(f"member ids must be int or str, got {member_id!r} in {cell!r}")
    return Cell(*ids, episodes, successes)


def merge_cells(cells: Iterable[Any]) -> dict[tuple[MemberId, MemberId], Cell]:
    """Cells keyed by (defender, attacker), in a fixed order (sorted by the ids' text) that does
    not depend on the input order; repeated pairs are summed."""
    merged: dict[tuple[MemberId, MemberId], Cell] = {}
    for cell in map(read_cell, cells):
        key = (cell.defender_id, cell.attacker_id)
        old = merged.get(key)
        merged[key] = cell if old is None else old._replace(
            episodes=old.episodes + cell.episodes, successes=old.successes + cell.successes)
    return {key: merged[key] for key in sorted(merged, key=_text_key)}


def _text_key(ids: tuple[MemberId, ...]) -> tuple[str, ...]:
    return tuple(map(str, ids))


def success_matrix(cells: Iterable[Any], defender_ids: Sequence[MemberId] | None = None,
                   attacker_ids: Sequence[MemberId] | None = None
                   ) -> tuple[np.ndarray, list[MemberId], list[MemberId]]:
    """Defender-success rates as a (defenders x attackers) matrix; NaN where nothing was played.

    Ids default to every id seen in `cells`.
    """
    merged = merge_cells(cells)
    # dict.fromkeys keeps merge_cells' fixed order while dropping repeats.
    d_ids = list(defender_ids if defender_ids is not None else dict.fromkeys(d for d, _ in merged))
    a_ids = list(attacker_ids if attacker_ids is not None else dict.fromkeys(a for _, a in merged))
    matrix = np.full((len(d_ids), len(a_ids)), np.nan)
    for i, d in enumerate(d_ids):
        for j, a in enumerate(a_ids):
            cell = merged.get((d, a))
            if cell is not None and cell.episodes:
                matrix[i, j] = cell.successes / cell.episodes
    return matrix, d_ids, a_ids


def least_played_first(existing_cells: Iterable[Any], defenders: Sequence[MemberId],
                       attackers: Sequence[MemberId]) -> list[tuple[MemberId, MemberId]]:
    """Every (defender, attacker) pair, fewest episodes played first.

    Cells never played count as 0, so members that just arrived are evaluated first. Ties keep
    the order of `defenders` then `attackers`, which makes the schedule deterministic.
    """
    for role, ids in (("defender", defenders), ("attacker", attackers)):
        if len(set(ids)) != len(ids):
            raise ValueError(f"{role} ids repeat: {list(ids)}")
    played = {key: cell.episodes for key, cell in merge_cells(existing_cells).items()}
    pairs = [(d, a) for d in defenders for a in attackers]
    return sorted(pairs, key=lambda pair: played.get(pair, 0))  # sorted() is stable
