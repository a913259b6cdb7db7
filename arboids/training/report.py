"""Result tables and figures for docs/results.md, from finished runs.

    python -m arboids.training.report --run ARBoids=runs/results/arboids --run RP=runs/results/rp \
        --sweep ARBoids --figure docs/img/training_curves.png

prints, per run, the evaluation curve (env steps, success rate, mean theta) and, for the runs
named by --sweep, the success rate against APF for L_agi = 1.5 ... 3.0 beside Boids
(n = 3, deterministic, fixed seed, 200 episodes per point by default).
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from arboids.envs.config import EnvConfig  # noqa: E402
from arboids.envs.rollout import SCRIPTED_ATTACKERS, SCRIPTED_DEFENDERS, OutcomeCounts, play  # noqa: E402
from arboids.policies.snapshot import load_controller  # noqa: E402

AGILITIES = (1.5, 1.75, 2.0, 2.25, 2.5, 2.75, 3.0)


def read_curve(run_dir: Path) -> list[dict]:
    with open(Path(run_dir) / "metrics.csv") as f:
        return [{k: float(v) if v not in ("", "nan") else float("nan") for k, v in row.items()}
                for row in csv.DictReader(f)]


def agility_sweep(controller, episodes: int, seed: int, n_defenders: int = 3) -> dict[float, OutcomeCounts]:
    return {agility: OutcomeCounts.from_outcomes(play(
        EnvConfig(n_defenders=n_defenders, agility=agility), controller, SCRIPTED_ATTACKERS["apf"],
        episodes, seed, batch=episodes)) for agility in AGILITIES}


def plot_curves(curves: dict[str, list[dict]], path: Path) -> None:
    fig, ax = plt.subplots(figsize=(6, 3.5))
    for name, rows in curves.items():
        ax.plot([r["env_steps"] for r in rows], [r["success_rate"] for r in rows], label=name)
    ax.set(xlabel="env steps", ylabel="success rate (L=2.0, 200 episodes)", ylim=(0, 1))
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--run", action="append", default=[], help="NAME=RUN_DIR")
    parser.add_argument("--sweep", action="append", default=[], help="NAME of a run to sweep over L")
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--seed", type=int, default=12345)
    parser.add_argument("--figure", type=Path)
    args = parser.parse_args()
    runs = dict(item.split("=", 1) for item in args.run)
    curves = {name: read_curve(Path(run)) for name, run in runs.items()}
    for name, rows in curves.items():
        print(f"## {name}: env_steps success_rate mean_theta wall_s")
        for r in rows:
            print(f"{int(r['env_steps'])} {r['success_rate']:.3f} {r['mean_theta']:.3f} {r['wall_s']:.0f}")
    if args.figure:
        plot_curves(curves, args.figure)
    sweeps = {"Boids": SCRIPTED_DEFENDERS["boids"]} | {name: load_controller(Path(runs[name]))
                                                       for name in args.sweep}
    if args.sweep:
        results = {name: agility_sweep(c, args.episodes, args.seed) for name, c in sweeps.items()}
        print("| L_agi | " + " | ".join(results) + " |")
        for agility in AGILITIES:
            cells = [f"{results[n][agility].success_rate:.3f}" for n in results]
            print(f"| {agility} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
