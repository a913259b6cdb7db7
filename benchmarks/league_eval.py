"""Wall time of a cross-play matrix (default 8 x 8, 100 episodes per cell), one Ray task per cell.

Members (--members):
  learned   Boids + freshly initialised ARBoids / RP / SAC snapshots against APF + attacker-SAC
            snapshots, at the SPEC network size (H = 512): real inference cost, untrained play.
  scripted  Boids and APF under `size` ids each: the simulator's cost alone.
Ray starts locally with --cpus CPUs (default: all); its start-up is timed apart from the matrix.
Worker start-up (imports, and torch for learned members) is inside the matrix time.

    python benchmarks/league_eval.py [--members learned|scripted] [--size 8] [--episodes 100]
                                     [--cpus N] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time
from pathlib import Path

import ray
from arboids.envs.config import EnvConfig
from arboids.league.domain.cells import success_matrix
from arboids.league.domain.ratings import leaderboards, nash_averaging
from arboids.league.evaluation import Member, cross_play_cells, evaluate_cells

LEARNED_DEFENDER_KINDS = ("arboids", "rp", "sac")


def make_members(kind: str, size: int, root: Path) -> tuple[list[Member], list[Member]]:
    if kind == "scripted":
        return ([Member(f"boids-{i}", "boids") for i in range(size)],
                [Member(f"apf-{i}", "apf") for i in range(size)])
    import torch
    from arboids.policies.kinds import module_spec
    from arboids.policies.snapshot import save_snapshot

    def snapshot(member_id: str, policy_kind: str, seed: int) -> Member:
        torch.manual_seed(seed)
        path = save_snapshot(module_spec(policy_kind).build(), policy_kind, {}, root / member_id)
        return Member(member_id, policy_kind, str(path))

    defenders = [Member("boids", "boids")] + [
        snapshot(f"{LEARNED_DEFENDER_KINDS[i % 3]}-{i}", LEARNED_DEFENDER_KINDS[i % 3], i)
        for i in range(1, size)]
    attackers = [Member("apf", "apf")] + [
        snapshot(f"attacker_sac-{i}", "attacker_sac", 100 + i) for i in range(1, size)]
    return defenders, attackers


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--members", choices=("learned", "scripted"), default="learned")
    parser.add_argument("--size", type=int, default=8, help="members per side")
    parser.add_argument("--episodes", type=int, default=100, help="episodes per cell")
    parser.add_argument("--cpus", type=int, default=os.cpu_count(), help="local Ray CPUs")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()

    start = time.perf_counter()
    ray.init(num_cpus=args.cpus, include_dashboard=False, log_to_driver=False)
    ray_init_s = time.perf_counter() - start
    with tempfile.TemporaryDirectory() as root:
        start = time.perf_counter()
        defenders, attackers = make_members(args.members, args.size, Path(root))
        members_s = time.perf_counter() - start

        start = time.perf_counter()
        results = evaluate_cells(cross_play_cells(defenders, attackers), args.episodes, seed=0,
                                 env_cfg=EnvConfig(), progress=not args.json)
        matrix_s = time.perf_counter() - start
    start = time.perf_counter()
    boards = leaderboards(results)
    matrix, d_ids, a_ids = success_matrix(results)
    nash = nash_averaging(matrix, d_ids, a_ids)
    ratings_s = time.perf_counter() - start
    task_s = [r.wall_s for r in results]
    figures = {
        "members": args.members, "size": args.size, "episodes_per_cell": args.episodes,
        "cpus": args.cpus, "ray_init_s": ray_init_s, "members_s": members_s,
        "matrix_wall_s": matrix_s,
        "episodes_per_s": args.size**2 * args.episodes / matrix_s,
        "task_s_mean": statistics.mean(task_s), "task_s_max": max(task_s),
        "task_s_sum": sum(task_s),
        # Busy task time over available CPU time: 1.0 = both cores always playing episodes.
        "parallel_efficiency": sum(task_s) / (matrix_s * args.cpus),
        "ratings_s": ratings_s,
        "mean_success": float(matrix.mean()), "nash_value": nash.value,
        "top_defender": boards["defender"][0].member_id,
        "top_attacker": boards["attacker"][0].member_id,
    }
    ray.shutdown()
    if args.json:
        print(json.dumps(figures))
    else:
        for key, value in figures.items():
            print(f"{key:>20}: {value:.3f}" if isinstance(value, float) else f"{key:>20}: {value}")
    os._exit(0)  # avoids the Ray/GOMP hang at interpreter exit seen after RLlib runs


if __name__ == "__main__":
    main()
