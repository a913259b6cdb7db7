"""Result tables and figures for docs/results.md, from finished runs.

    python -m arboids.training.report --run ARBoids=runs/results/arboids --run RP=runs/results/rp \
        --sweep ARBoids=runs/results/arboids/best --figure docs/img/training_curves.png

prints, per run, the evaluation curve (env steps, success rate, mean theta, wall seconds) and
draws it against wall-clock minutes and env steps, with Boids' success on the same evaluation
episodes as a line. For each --sweep NAME (the run's latest checkpoint) or NAME=DIR (a snapshot,
checkpoint or run directory) it prints the success rate against APF for L_agi = 1.5 ... 3.0
beside Boids (n = 3, deterministic, fixed seed, 200 episodes per point by default).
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


def summarize(rows: list[dict], threshold: float = 0.8, tail_minutes: float = 30.0) -> dict:
    """Peak, first evaluation at or above `threshold`, and the mean over the last minutes."""
    peak = max(rows, key=lambda r: r["success_rate"])
    first = next((r for r in rows if r["success_rate"] >= threshold), None)
    end = rows[-1]["wall_s"]
    tail = [r["success_rate"] for r in rows if r["wall_s"] >= end - 60 * tail_minutes]
    return {"peak": peak["success_rate"], "peak_steps": int(peak["env_steps"]),
            "peak_min": peak["wall_s"] / 60,
            "first_min": first["wall_s"] / 60 if first else None,
            "first_steps": int(first["env_steps"]) if first else None,
            "tail_mean": sum(tail) / len(tail), "end_steps": int(rows[-1]["env_steps"]),
            "end_min": end / 60}


def plot_curves(curves: dict[str, list[dict]], boids: float, path: Path) -> None:
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8), sharey=True)
    for ax, (key, scale, label) in zip(axes, (("wall_s", 60.0, "wall-clock minutes"),
                                              ("env_steps", 1000.0, "env steps (thousands)"))):
        for name, rows in curves.items():
            ax.plot([r[key] / scale for r in rows], [r["success_rate"] for r in rows], label=name)
        ax.axhline(boids, color="black", linestyle="--", linewidth=1, label="Boids")
        ax.set(xlabel=label, ylim=(0, 1))
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("success rate vs APF (L = 2.0)")
    axes[1].legend(loc="lower right")
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--run", action="append", default=[], help="NAME=RUN_DIR")
    parser.add_argument("--sweep", action="append", default=[],
                        help="NAME of a run (its latest checkpoint) or NAME=DIR, swept over L")
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--seed", type=int, default=12345)
    parser.add_argument("--figure", type=Path)
    args = parser.parse_args()
    runs = dict(_named(item, "--run") for item in args.run)
    curves = {name: read_curve(Path(run)) for name, run in runs.items()}
    for name, rows in curves.items():
        print(f"## {name}: env_steps success_rate mean_theta wall_s")
        for r in rows:
            print(f"{int(r['env_steps'])} {r['success_rate']:.3f} {r['mean_theta']:.3f} {r['wall_s']:.0f}")
    print("| run | peak (env steps, min) | first >= 0.8 (env steps, min) | mean, last 30 min | end |")
    for name, rows in curves.items():
        m = summarize(rows)
        first = "never" if m["first_min"] is None else f"{m['first_steps'] // 1000}k, {m['first_min']:.1f}"
        print(f"| {name} | {m['peak']:.3f} ({m['peak_steps'] // 1000}k, {m['peak_min']:.1f}) | {first} | "
              f"{m['tail_mean']:.3f} | {m['end_steps'] // 1000}k, {m['end_min']:.1f} min |")
    if args.figure:
        boids = OutcomeCounts.from_outcomes(play(
            EnvConfig(n_defenders=3, agility=2.0), SCRIPTED_DEFENDERS["boids"], SCRIPTED_ATTACKERS["apf"],
            args.episodes, args.seed, batch=args.episodes)).success_rate
        plot_curves(curves, boids, args.figure)
    swept = {}
    for item in args.sweep:
        name, directory = _named(item, "--sweep") if "=" in item else (item, runs.get(item))
        if directory is None:
            raise SystemExit(f"--sweep {item}: no --run named {item!r}; give NAME=DIR")
        swept[name] = load_controller(Path(directory))
    if swept:
        controllers = {"Boids": SCRIPTED_DEFENDERS["boids"], **swept}
        results = {name: agility_sweep(c, args.episodes, args.seed) for name, c in controllers.items()}
        print("| L_agi | " + " | ".join(results) + " |")
        for agility in AGILITIES:
            cells = [f"{results[n][agility].success_rate:.3f}" for n in results]
            print(f"| {agility} | " + " | ".join(cells) + " |")


def _named(item: str, flag: str) -> tuple[str, str]:
    name, sep, value = item.partition("=")
    if not sep or not name or not value:
        raise SystemExit(f"{flag} {item!r}: expected NAME=DIR")
    return name, value


if __name__ == "__main__":
    main()
