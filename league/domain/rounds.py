"""Which evaluation round the cross-play matrix plays next.

A cell is filled in rounds of `episodes_per_round` episodes; round r of every cell plays from
the same seed (base seed + r), so cells that met the same opponents are compared on the same
episodes. The least-played round goes first: an interrupted fill leaves the cells level.
"""

from __future__ import annotations

from collections.abc import Hashable, Mapping
from dataclasses import dataclass


@dataclass(frozen=True)
class Round:
    index: int  # r: the cells play from seed `base + r`
    cells: list[Hashable]  # the cells below the target whose next round is r
    remaining: int  # rounds still to play, over every cell below the target (these included)


def next_round(played: Mapping[Hashable, tuple[int, int]], target: int,
               episodes_per_round: int) -> Round | None:
    """The next round of the cells `played` {cell: (episodes, rounds)} below `target` episodes.

    None when every cell has `target` episodes.
    """
    if target < 1 or episodes_per_round < 1:
        raise ValueError(f"target and episodes_per_round must be >= 1, got {target}, "
                         f"{episodes_per_round}")
    short = {cell: counts for cell, counts in played.items() if counts[0] < target}
    if not short:
        return None
    index = min(rounds for _, rounds in short.values())
    remaining = sum(-(-(target - episodes) // episodes_per_round) for episodes, _ in short.values())
    return Round(index, [cell for cell, (_, rounds) in short.items() if rounds == index], remaining)
