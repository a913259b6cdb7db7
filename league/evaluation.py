"""Cross-play evaluation on Ray: one remote task per (defender, attacker) cell.

Tasks go to the cluster at RAY_ADDRESS, else to a local instance (`arboids.ray_connect`), and
are spread over its nodes. Results stream back as they finish, so a caller can store each cell at once and
show progress. A cell's episodes are seeded from (seed, defender id, attacker id) only, so the
same cell gives the same counts on any node, in any order, alongside any other cells.
"""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import ray
from arboids.envs.config import EnvConfig
from arboids.envs.rollout import count_outcomes, play
from arboids.policies.controllers import Member
from tqdm import tqdm

from arboids.ray_connect import connect_ray
from arboids.seeds import derive_seed
from arboids.stats import OutcomeCounts

from .domain.cells import MemberId, least_played_first
from .services.players import controller

__all__ = ["CellResult", "CellSpec", "Member", "cell_seed",
           "cross_play_cells", "evaluate_against", "evaluate_cells", "least_played_first"]


@dataclass(frozen=True)
class CellSpec:
    """One (defender, attacker) cell of the matrix."""

    defender: Member
    attacker: Member

    @property
    def defender_id(self) -> MemberId:
        return self.defender.member_id

    @property
    def attacker_id(self) -> MemberId:
        return self.attacker.member_id


@dataclass(frozen=True)
class CellResult:
    defender_id: MemberId
    attacker_id: MemberId
    counts: OutcomeCounts
    seed: int  # the evaluation seed passed in (one round of the matrix)
    cell_seed: int  # the seed this cell's episodes were played from
    node_id: str  # the Ray node that played it
    wall_s: float

    # A result is itself a cell for the rating functions (defender_id, attacker_id, episodes,
    # successes), so results can be rated without conversion.
    @property
    def episodes(self) -> int:
        return self.counts.episodes

    @property
    def successes(self) -> int:
        return self.counts.successes


def cell_seed(seed: int, defender_id: MemberId, attacker_id: MemberId) -> int:
    return derive_seed(seed, defender_id, attacker_id)


@ray.remote(num_cpus=1, scheduling_strategy="SPREAD")
def _play_cell(spec: CellSpec, episodes: int, seed: int, env_cfg: EnvConfig,
               batch: int) -> CellResult:
    start = time.perf_counter()
    defender, attacker = controller(spec.defender, "defender"), controller(spec.attacker, "attacker")
    seed_of_cell = cell_seed(seed, spec.defender_id, spec.attacker_id)
    codes = play(env_cfg, defender, attacker, episodes, seed_of_cell, batch)
    return CellResult(spec.defender_id, spec.attacker_id, count_outcomes(codes),
                      seed, seed_of_cell, ray.get_runtime_context().get_node_id(),
                      time.perf_counter() - start)


def evaluate_cells(cells: Sequence[CellSpec], episodes: int, seed: int, env_cfg: EnvConfig,
                   on_result: Callable[[CellResult], Any] | None = None, *, batch: int = 1024,
                   progress: bool = False) -> list[CellResult]:
    """Play `episodes` episodes of every cell, one Ray task each; results in the order of `cells`.

    `on_result` is called with each result as soon as its task finishes (completion order), e.g.
    to store it; `progress` shows a tqdm bar. If a task fails, the others are cancelled and the
    error is raised.
    """
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"episodes must be an integer >= 1, got {episodes!r}")
    if isinstance(batch, bool) or not isinstance(batch, int) or batch < 1:
        raise ValueError(f"batch must be an integer >= 1, got {batch!r}")
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise ValueError(f"seed must be an integer, got {seed!r}")
    pair_counts = Counter((c.defender_id, c.attacker_id) for c in cells)
    repeated = sorted((p for p, n in pair_counts.items() if n > 1), key=str)
    if repeated:
        raise ValueError(f"cells repeat (defender, attacker) pairs {repeated}: they would play "
                         f"the same seeded episodes twice")
    if not cells:
        return []
    # RAY_ADDRESS if set, else a local instance. The workers' own output (RLlib's warnings as
    # they build each cell's modules) stays in Ray's worker logs; a cell's failure comes back
    # as its task's exception.
    connect_ray(log_to_driver=False)
    index = {_play_cell.remote(c, episodes, seed, env_cfg, batch): i for i, c in enumerate(cells)}
    results: list[CellResult | None] = [None] * len(cells)
    pending = list(index)
    try:
        with tqdm(total=len(cells), disable=not progress, desc="cross-play", unit="cell") as bar:
            while pending:
                [done], pending = ray.wait(pending, num_returns=1)
                result = ray.get(done)
                results[index[done]] = result
                if on_result is not None:
                    on_result(result)
                bar.update(1)
    finally:
        for ref in pending:
            ray.cancel(ref)
    return results  # type: ignore[return-value]  # every slot is filled once pending is empty


def cross_play_cells(defenders: Sequence[Member], attackers: Sequence[Member],
                     existing_cells: Iterable[Any] = ()) -> list[CellSpec]:
    """Every defender x attacker cell, least-played first given the cells already stored."""
    by_id = {("d", m.member_id): m for m in defenders} | {("a", m.member_id): m for m in attackers}
    order = least_played_first(existing_cells, [m.member_id for m in defenders],
                               [m.member_id for m in attackers])
    return [CellSpec(by_id[("d", d)], by_id[("a", a)]) for d, a in order]


def evaluate_against(defender: Member, attackers: Sequence[Member], episodes: int, seed: int,
                     env_cfg: EnvConfig, on_result: Callable[[CellResult], Any] | None = None,
                     **kwargs: Any) -> dict[MemberId, OutcomeCounts]:
    """One defender against a pool or an ensemble's members: {attacker id: counts}.

    Feed the result to `ensemble_report` or `overfitting_report`.
    """
    results = evaluate_cells([CellSpec(defender, a) for a in attackers], episodes, seed,
                             env_cfg, on_result, **kwargs)
    return {r.attacker_id: r.counts for r in results}
