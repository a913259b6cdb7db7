"""Result tables and figures for docs/results.md, from finished runs and studies.

    python -m arboids.training.report --run ARBoids=runs/results/arboids --run RP=runs/results/rp \
        --sweep ARBoids=runs/results/arboids/best --figure docs/img/training_curves.png
    python -m arboids.training.report --study runs/quick-study

prints, per run, the evaluation curve (env steps, success rate, mean theta, wall seconds) and
draws it against wall-clock minutes and env steps, with Boids' success on the same evaluation
episodes as a line. For each --sweep NAME (the run's latest checkpoint) or NAME=DIR (a snapshot,
checkpoint or run directory) it prints the success rate against APF for L_agi = 1.5 ... 3.0
(n = 3) and for n = 2 ... 6 defenders (L_agi = 2.0), beside Boids (deterministic, fixed seed,
200 episodes per point by default): the paper's two robustness figures.

--study OUT regenerates the report of a multi-seed study (`arboids study`, whose runs lie in
OUT/runs/) without Ray: per defender kind, the median success curve over seeds with its min-max
band (OUT/curves.png) and a table of median [min, max] over seeds (printed, OUT/summary.md,
and the "summary" of OUT/study.json). Given several times, --study A --study B ... prints one
table over every study's defenders, named STUDY/defender (and with --figure, one plot), for
studies evaluated on the same episodes; it writes nothing into them.
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from arboids.envs.config import EnvConfig  # noqa: E402
from arboids.envs.rollout import count_outcomes, play  # noqa: E402
from arboids.envs.scripted import ScriptedController  # noqa: E402
from arboids.policies.controllers import Member  # noqa: E402
from arboids.stats import OutcomeCounts  # noqa: E402

from .config import TrainConfig  # noqa: E402

AGILITIES = (1.5, 1.75, 2.0, 2.25, 2.5, 2.75, 3.0)
TEAM_SIZES = (2, 3, 4, 5, 6)
THRESHOLD = 0.8
STUDY_FILE = "study.json"


def read_curve(run_dir: Path) -> list[dict]:
    with open(Path(run_dir) / "metrics.csv") as f:
        return [{k: float(v) if v not in ("", "nan") else float("nan") for k, v in row.items()}
                for row in csv.DictReader(f)]


def outcomes_against_apf(controller, env: EnvConfig, episodes: int, seed: int) -> OutcomeCounts:
    return count_outcomes(play(env, controller, ScriptedController("apf"), episodes,
                                            seed, batch=episodes))


def agility_sweep(controller, episodes: int, seed: int, n_defenders: int = 3) -> dict[float, OutcomeCounts]:
    """Success against APF for L_agi = 1.5 ... 3.0 (the paper's agility figure)."""
    return {agility: outcomes_against_apf(controller, EnvConfig(n_defenders=n_defenders, agility=agility),
                                          episodes, seed) for agility in AGILITIES}


def team_sweep(controller, episodes: int, seed: int, agility: float = 2.0) -> dict[int, OutcomeCounts]:
    """Success against APF for n = 2 ... 6 defenders at one agility (the paper's team-size
    figure; every learned policy here is trained with n = 3 and acts for any n)."""
    return {n: outcomes_against_apf(controller, EnvConfig(n_defenders=n, agility=agility),
                                    episodes, seed) for n in TEAM_SIZES}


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


def save_panels(fig, axes, boids: float, ylabel: str, path: Path) -> None:
    """The success panels' common finish: Boids as a line, axes, legend, the file."""
    for ax in axes:
        ax.axhline(boids, color="black", linestyle="--", linewidth=1, label="Boids")
        ax.set(ylim=(0, 1))
        ax.grid(alpha=0.3)
    axes[0].set_ylabel(ylabel)
    axes[1].legend(loc="lower right")
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)


def plot_curves(curves: dict[str, list[dict]], boids: float, path: Path) -> None:
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8), sharey=True)
    for ax, (key, scale, label) in zip(axes, (("wall_s", 60.0, "wall-clock minutes"),
                                              ("env_steps", 1000.0, "env steps (thousands)"))):
        for name, rows in curves.items():
            ax.plot([r[key] / scale for r in rows], [r["success_rate"] for r in rows], label=name)
        ax.set(xlabel=label)
    save_panels(fig, axes, boids, "success rate vs APF (L = 2.0)", path)


def boids_success(env: EnvConfig, episodes: int, seed: int) -> float:
    """Success rate of the Boids prior against APF: the reference line of the curve figures."""
    return count_outcomes(play(env, ScriptedController("boids"), ScriptedController("apf"),
                                            episodes, seed, batch=episodes)).success_rate


def join_resumes(rows: list[dict]) -> list[dict]:
    """A run's curve with one row per evaluated step and wall_s counted across resumes.

    train() restarts its clock at every resume, and a run killed between an evaluation and the
    next checkpoint evaluates that step again when it resumes. So a restart shows as wall_s
    falling or env_steps not rising: the earlier segments' time is added to the later rows, and
    a repeated step keeps its latest row (the one training went on from). The time between a
    segment's last evaluation and the kill is not recorded, so it is not counted.
    """
    joined: dict[float, dict] = {}
    offset, previous = 0.0, None
    for row in rows:
        if previous is not None and (row["wall_s"] < previous["wall_s"]
                                     or row["env_steps"] <= previous["env_steps"]):
            offset += previous["wall_s"]
        joined[row["env_steps"]] = {**row, "wall_s": row["wall_s"] + offset}
        previous = row
    return sorted(joined.values(), key=lambda r: r["env_steps"])


def seed_summary(rows: list[dict], threshold: float = THRESHOLD) -> dict:
    """One run's entries of the study table (rows from `join_resumes`).

    Besides `summarize`'s peak and first crossing: the lowest evaluation (how far below its
    prior a run falls), the mean success over the last third of the run's env steps and the
    largest change between consecutive evaluations there (stability), the mean over the whole
    run (the area under the curve against env steps, divided by its length), and how the final
    evaluation's wins split into captures and time-outs (None when it won nothing).
    """
    base = summarize(rows, threshold)
    steps = np.array([r["env_steps"] for r in rows])
    success = np.array([r["success_rate"] for r in rows])
    span = steps[-1] - steps[0]
    final = rows[-1]
    wins = final["capture"] + final["timeout"]
    last_third = success[steps >= steps[0] + 2 * span / 3]
    return {"peak": base["peak"], "first_steps": base["first_steps"], "first_min": base["first_min"],
            "lowest": float(success.min()),
            "last_third": float(last_third.mean()),
            "last_third_jump": float(np.abs(np.diff(last_third)).max()) if len(last_third) > 1 else 0.0,
            "mean": float(np.trapezoid(success, steps) / span) if span else float(success[0]),
            "capture_share": final["capture"] / wins if wins else None,
            "timeout_share": final["timeout"] / wins if wins else None,
            "end_steps": base["end_steps"], "end_min": base["end_min"]}


def spread(values: list[float | None]) -> dict:
    """Median, min and max over seeds of the values a seed has (None: it has none), and their count."""
    present = [v for v in values if v is not None]
    if not present:
        return {"median": None, "min": None, "max": None, "n": 0}
    return {"median": float(np.median(present)), "min": min(present), "max": max(present),
            "n": len(present)}


# The study table: (key of seed_summary, column title, number format, what a missing value means).
STUDY_COLUMNS = (
    ("peak", "peak success", "{:.3f}", ""),
    ("first_steps", "first env steps >= {threshold}", "{:,.0f}", "never"),
    ("first_min", "first minutes >= {threshold}", "{:.1f}", "never"),
    ("lowest", "lowest success", "{:.3f}", ""),
    ("last_third", "mean success, last third", "{:.3f}", ""),
    ("last_third_jump", "largest jump, last third", "{:.3f}", ""),
    ("mean", "mean success over the run", "{:.3f}", ""),
    ("capture_share", "capture share of final wins", "{:.2f}", "no wins"),
    ("timeout_share", "timeout share of final wins", "{:.2f}", "no wins"),
)


def study_summary(curves: dict[str, list[list[dict]]], threshold: float = THRESHOLD) -> dict:
    """Per defender kind, each table entry's spread over the kind's seeds (curves per seed)."""
    summary = {}
    for kind, runs in curves.items():
        per_seed = [seed_summary(rows, threshold) for rows in runs]
        summary[kind] = {"seeds": len(runs),
                         **{key: spread([s[key] for s in per_seed]) for key, *_ in STUDY_COLUMNS}}
    return summary


def study_table(summary: dict, threshold: float = THRESHOLD) -> str:
    """The study table in markdown: one row per kind, each cell median [min, max] over seeds."""
    titles = [title.format(threshold=threshold) for _, title, _, _ in STUDY_COLUMNS]
    lines = ["| defender | seeds | " + " | ".join(titles) + " |",
             "|---" * (len(titles) + 2) + "|"]
    for kind, entry in summary.items():
        cells = []
        for key, _, fmt, missing in STUDY_COLUMNS:
            values, parts = entry[key], []
            if values["n"]:
                parts.append(f"{fmt.format(values['median'])} "
                             f"[{fmt.format(values['min'])}, {fmt.format(values['max'])}]")
            if values["n"] < entry["seeds"]:
                parts.append(f"{missing}: {entry['seeds'] - values['n']}")
            cells.append("; ".join(parts))
        lines.append(f"| {kind} | {entry['seeds']} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _band_over_steps(runs: list[list[dict]]) -> tuple[np.ndarray, np.ndarray]:
    """Success per seed (rows) at the env steps every seed evaluated (columns)."""
    by_step = [{r["env_steps"]: r["success_rate"] for r in rows} for rows in runs]
    steps = sorted(set.intersection(*(set(seed) for seed in by_step)))
    return np.array(steps), np.array([[seed[step] for step in steps] for seed in by_step])


def _band_over_minutes(runs: list[list[dict]], points: int = 200) -> tuple[np.ndarray, np.ndarray]:
    """Success per seed interpolated onto a grid of minutes that every seed's run covers."""
    minutes = [np.array([r["wall_s"] for r in rows]) / 60 for rows in runs]
    grid = np.linspace(max(m[0] for m in minutes), min(m[-1] for m in minutes), points)
    return grid, np.array([np.interp(grid, m, [r["success_rate"] for r in rows])
                           for m, rows in zip(minutes, runs)])


def plot_study(curves: dict[str, list[list[dict]]], boids: float, path: Path) -> None:
    """Median success over seeds with its min-max band, per kind: against env steps and minutes."""
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8), sharey=True)
    for ax, band, scale, label in ((axes[0], _band_over_steps, 1000.0, "env steps (thousands)"),
                                   (axes[1], _band_over_minutes, 1.0, "wall-clock minutes")):
        for kind, runs in curves.items():
            x, success = band(runs)
            line, = ax.plot(x / scale, np.median(success, axis=0), label=f"{kind} (median of {len(runs)})")
            ax.fill_between(x / scale, success.min(axis=0), success.max(axis=0),
                            color=line.get_color(), alpha=0.2, linewidth=0)
        ax.set(xlabel=label)
    save_panels(fig, axes, boids, "success rate vs APF", path)
    plt.close(fig)


def load_study(out: Path) -> tuple[TrainConfig, dict, dict[str, list[list[dict]]]]:
    """(config, study.json, curves per defender) of an `arboids study` OUT; each run's
    `summary` is filled in. A run that has not evaluated yet (not started, or failed early) is
    left out of the curves."""
    out = Path(out)
    study = json.loads((out / STUDY_FILE).read_text())
    cfg = TrainConfig.model_validate(study["config"])
    curves: dict[str, list[list[dict]]] = {}
    for run in study["runs"].values():
        run_dir = out / run["dir"]
        rows = join_resumes(read_curve(run_dir)) if (run_dir / "metrics.csv").is_file() else []
        run["summary"] = seed_summary(rows) if rows else None
        if rows:
            curves.setdefault(run["defender"], []).append(rows)
    return cfg, study, curves


def _table(cfg: TrainConfig, title: str, curves: dict[str, list[list[dict]]]) -> tuple[str, dict, float]:
    # Boids on the runs' own evaluation episodes: their env at the evaluation agility and seed.
    boids = boids_success(cfg.env.model_copy(update={"agility": cfg.evaluation.agility}),
                          cfg.evaluation.episodes, cfg.evaluation.seed)
    summary = study_summary(curves)
    table = (f"{title}: success vs APF at L = {cfg.evaluation.agility} "
             f"({cfg.evaluation.episodes} episodes), Boids {boids:.3f}; "
             f"each cell is the median [min, max] over seeds.\n\n" + study_table(summary))
    return table, summary, boids


def report_study(out: Path) -> str:
    """Write OUT/curves.png, OUT/summary.md and OUT/study.json's summary; returns the table."""
    out = Path(out)
    cfg, study, curves = load_study(out)
    table, summary, boids = _table(cfg, f"Study {out.name}", curves)
    (out / "summary.md").write_text(table + "\n")
    if curves:
        plot_study(curves, boids, out / "curves.png")
    study.update(threshold=THRESHOLD, boids=boids, summary=summary)
    (out / STUDY_FILE).write_text(json.dumps(study, indent=2) + "\n")
    return table


# Env fields that shape only the training rewards (and `agility`, which the evaluation sets):
# studies that differ in them still evaluate on the same episodes.
_REWARD_ONLY = {"formation_reward", "attacker_range_weight", "agility"}


def _evaluated_on(cfg: TrainConfig) -> tuple:
    return cfg.evaluation, cfg.env.model_dump(exclude=_REWARD_ONLY)


def compare_studies(outs: list[Path], figure: Path | None = None) -> str:
    """One table (and, with `figure`, one plot) over several studies' defenders, each named
    `STUDY/defender`. The studies must share their evaluation (env, agility, episodes, seed),
    or their curves would not be on the same episodes. Writes nothing into the studies."""
    loaded = [(Path(out).name, *load_study(out)) for out in outs]
    names = [name for name, *_ in loaded]
    if len(set(names)) != len(names):
        raise ValueError(f"--study folders must have different names, got {names}")
    first = loaded[0][1]
    for name, cfg, _, _ in loaded[1:]:
        if _evaluated_on(cfg) != _evaluated_on(first):
            raise ValueError(f"study {name} evaluates on other episodes than {loaded[0][0]} "
                             "(its env or evaluation settings differ)")
    curves = {f"{name}/{kind}": runs for name, _, _, by_kind in loaded for kind, runs in by_kind.items()}
    table, _, boids = _table(first, "Studies " + ", ".join(names), curves)
    if figure is not None and curves:
        plot_study(curves, boids, figure)
    return table


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--run", action="append", default=[], help="NAME=RUN_DIR")
    parser.add_argument("--sweep", action="append", default=[],
                        help="NAME of a run (its latest checkpoint) or NAME=DIR, swept over L and n")
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--seed", type=int, default=12345)
    parser.add_argument("--figure", type=Path)
    parser.add_argument("--study", type=Path, action="append", default=[],
                        help="OUT of `arboids study`: regenerate its report; given several "
                        "times, one table over all of them (and --figure: one plot)")
    args = parser.parse_args()
    if args.study:
        for out in args.study:
            if not (out / STUDY_FILE).is_file():
                raise SystemExit(f"--study {out}: no {STUDY_FILE} there")
        if len(args.study) == 1:
            print(report_study(args.study[0]))
            return
        try:
            print(compare_studies(args.study, args.figure))
        except ValueError as error:
            raise SystemExit(str(error)) from None
        return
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
        boids = boids_success(EnvConfig(n_defenders=3, agility=2.0), args.episodes, args.seed)
        plot_curves(curves, boids, args.figure)
    swept = {}
    for item in args.sweep:
        name, directory = _named(item, "--sweep") if "=" in item else (item, runs.get(item))
        if directory is None:
            raise SystemExit(f"--sweep {item}: no --run named {item!r}; give NAME=DIR")
        swept[name] = Member.named(str(directory), "defender").controller("defender")
    if swept:
        controllers = {"Boids": ScriptedController("boids"), **swept}
        for title, sweep in (("L_agi (n = 3)", agility_sweep), ("n (L_agi = 2.0)", team_sweep)):
            results = {name: sweep(c, args.episodes, args.seed) for name, c in controllers.items()}
            print(f"| {title} | " + " | ".join(results) + " |")
            for point in next(iter(results.values())):
                cells = [f"{results[n][point].success_rate:.3f}" for n in results]
                print(f"| {point} | " + " | ".join(cells) + " |")


def _named(item: str, flag: str) -> tuple[str, str]:
    name, sep, value = item.partition("=")
    if not sep or not name or not value:
        raise SystemExit(f"{flag} {item!r}: expected NAME=DIR")
    return name, value


if __name__ == "__main__":
    main()
