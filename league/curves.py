"""The curves of a league's alternating training: what they are drawn from, and the plot.

    phases.csv       every RLlib iteration: the outcome counts of the training episodes
    evaluations.csv  every snapshot: the learner on fixed seeds, deterministically, against
                     the other side's scripted policy (APF or Boids) and against its latest
                     frozen member (left out while that is the scripted one)
    phases.png       the alternating-training panels drawn from both

Training episodes follow the learner's exploration, its curriculum and the sampler's choice of
opponents, so they drift with all three; the snapshot evaluations play the same seeded
episodes every time, so two snapshots compare on equal terms.

Both files are append-only. Each append is one write of whole lines (header included when the
file is new), so a killed job leaves whole rows, and a snapshot's evaluation rows land all
together or not at all. They are written before its pool member (`phases._publish`); when a
resumed job redoes that step, a member already in the file is skipped, so no row is duplicated.
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from typing import TYPE_CHECKING

from .services import leagues, pool
from .services.leagues import LeagueHandle

if TYPE_CHECKING:  # torch and RLlib load only where a snapshot is evaluated
    from arboids.policies.controllers import Member
    from ray.rllib.core.rl_module.rl_module import RLModule

    from arboids.stats import OutcomeCounts

    from .config import ScriptedAttackerConfig

PROGRESS_FILE = "phases.csv"
PROGRESS_COLUMNS = ["phase", "side", "phase_steps", "episodes", "defender_success", "capture",
                    "breach", "collision", "timeout", "passed"]
OUTCOMES = ["capture", "timeout", "breach", "collision", "passed"]
EVALUATIONS_FILE = "evaluations.csv"
EVALUATION_COLUMNS = ["phase", "side", "member", "phase_steps", "league_steps", "against",
                      "opponent", "episodes", "defender_success", "attacker_success", *OUTCOMES]


def read_rows(path: Path) -> list[dict]:
    """The rows of a progress CSV ([] before its first append)."""
    if not path.is_file():
        return []
    with path.open(newline="") as handle:
        return list(csv.DictReader(handle))


def append_rows(path: Path, columns: list[str], rows: list[dict]) -> None:
    """Append `rows` to the CSV at `path` in one write, with the header if the file is new."""
    text = io.StringIO()
    writer = csv.DictWriter(text, columns)
    if not path.is_file() or path.stat().st_size == 0:
        writer.writeheader()
    writer.writerows(rows)
    with path.open("a", newline="") as handle:
        handle.write(text.getvalue())


def record_training(league: LeagueHandle, phase_index: int, side: str, phase_steps: int,
                    counts: dict[str, int]) -> float:
    """Append one iteration's training-episode outcomes to phases.csv; returns the defender
    success rate. `counts` maps outcome names to episodes and must hold at least one."""
    episodes = sum(counts.values())
    success = (counts.get("capture", 0) + counts.get("timeout", 0)) / episodes
    append_rows(league.directory / PROGRESS_FILE, PROGRESS_COLUMNS, [{
        "phase": phase_index, "side": side, "phase_steps": phase_steps, "episodes": episodes,
        "defender_success": success, **{name: counts.get(name, 0) for name in OUTCOMES}}])
    return success


def snapshot_opponents(league: LeagueHandle, side: str) -> list[tuple[str, Member]]:
    """What a snapshot of `side` is evaluated against, as (against, player) pairs.

    "scripted": the other side's scripted policy (APF or Boids); "frozen": the newest learned
    member of the other side's pool, once there is one; "gauntlet": for a defender, each of
    the config's evaluation-only attackers.
    """
    other = "attacker" if side == "defender" else "defender"
    scripted = next(name for name, member_side, _ in leagues.SCRIPTED_MEMBERS
                    if member_side == other)
    opponents = [("scripted", pool.player(league, pool.get_member(league, scripted)))]
    learned = [member for member in pool.pool(league, other) if member.path is not None]
    if learned:
        opponents.append(("frozen", pool.player(league, learned[-1])))
    if side == "defender":
        opponents += [("gauntlet", gauntlet_player(attacker)) for attacker in league.config.gauntlet]
    return opponents


def gauntlet_player(attacker: ScriptedAttackerConfig) -> Member:
    from arboids.policies.controllers import Member

    return Member(attacker.member_name, attacker.kind, None, attacker.params)


def evaluate_learner(league: LeagueHandle, module: RLModule, side: str,
                     opponent: Member) -> OutcomeCounts:
    """`evaluation.snapshot_episodes` episodes of the learner's `module` (deterministic) against
    `opponent`, from `evaluation.seed` on the league's env: their OutcomeCounts."""
    from arboids.envs.rollout import count_outcomes, play
    from arboids.policies.snapshot import ModuleController

    other = opponent.controller("attacker" if side == "defender" else "defender")
    learner = ModuleController(module)
    defender, attacker = (learner, other) if side == "defender" else (other, learner)
    settings = league.config.evaluation
    codes = play(league.config.env, defender, attacker, settings.snapshot_episodes, settings.seed,
                 settings.batch)
    return count_outcomes(codes)


def evaluated(league: LeagueHandle, member: str) -> bool:
    """Whether evaluations.csv holds `member`'s rows already."""
    return any(row["member"] == member
               for row in read_rows(league.directory / EVALUATIONS_FILE))


def record_snapshot_evaluations(league: LeagueHandle, module: RLModule, side: str,
                                phase_index: int, phase_steps: int, member: str) -> list[dict]:
    """Evaluate snapshot `member` (the learner's `module`) against its snapshot opponents and
    append their rows to evaluations.csv, unless it holds the member already; returns the rows
    appended."""
    if evaluated(league, member):
        return []  # evaluated before a crash
    rows = []
    for against, opponent in snapshot_opponents(league, side):
        counts = evaluate_learner(league, module, side, opponent)
        rows.append({
            "phase": phase_index, "side": side, "member": member, "phase_steps": phase_steps,
            "league_steps": league.config.steps_before(phase_index) + phase_steps,
            "against": against, "opponent": opponent.member_id, "episodes": counts.episodes,
            "defender_success": counts.success_rate,
            "attacker_success": counts.attacker_success_rate,
            **{name: getattr(counts, name) for name in OUTCOMES}})
    append_rows(league.directory / EVALUATIONS_FILE, EVALUATION_COLUMNS, rows)
    return rows


# The panels, each read the same way from a training row and an evaluation row.
PANELS = (
    ("defender success", lambda row: float(row["defender_success"])),
    ("defender collision rate", lambda row: int(row["collision"]) / int(row["episodes"])),
    ("attacker success", lambda row: (int(row["breach"]) + int(row["passed"])) / int(row["episodes"])),
)
SERIES = (  # label, style, which rows
    ("training episodes", {"color": "grey", "lw": 0.8, "alpha": 0.7}, "training"),
    ("learner vs scripted (APF / Boids)", {"color": "tab:green", "marker": "o", "ms": 3}, "scripted"),
    ("learner vs latest frozen member", {"color": "tab:purple", "marker": "s", "ms": 3}, "frozen"),
    ("defender vs gauntlet, mean", {"color": "tab:orange", "marker": "o", "ms": 3},
     "gauntlet-mean"),
    ("defender vs gauntlet, worst", {"color": "tab:red", "marker": "s", "ms": 3},
     "gauntlet-worst"),
)


def latest_attempts(rows: list[dict]) -> list[dict]:
    """Training rows without the work a killed job did after its last snapshot: the resumed
    job does that work again, and its rows (later in the file) replace the killed job's."""
    kept: list[dict] = []
    for row in rows:
        while (kept and kept[-1]["phase"] == row["phase"]
               and int(kept[-1]["phase_steps"]) >= int(row["phase_steps"])):
            kept.pop()
        kept.append(row)
    return kept


def _readable(row: dict, integers: tuple[str, ...]) -> bool:
    """Whether every number the curves read from `row` parses and is finite: a line edited by
    hand (or cut short) is left out of the curves rather than failing the page or the plot."""
    try:
        numbers = [int(row[key]) for key in integers] + [value_of(row) for _, value_of in PANELS]
    except (KeyError, TypeError, ValueError, ZeroDivisionError):
        return False
    return all(math.isfinite(number) for number in numbers)


def curve_rows(league: LeagueHandle) -> dict[str, list[dict]]:
    """The rows each series of SERIES draws, by its key, each with its "league_steps"."""
    config = league.config
    training = latest_attempts([row for row in read_rows(league.directory / PROGRESS_FILE)
                                if _readable(row, ("phase", "phase_steps"))])
    for row in training:
        row["league_steps"] = config.steps_before(int(row["phase"])) + int(row["phase_steps"])
    rows = {"training": training}
    for row in read_rows(league.directory / EVALUATIONS_FILE):
        if _readable(row, ("phase", "league_steps")):
            rows.setdefault(row["against"], []).append(row)
    by_member: dict[str, list[dict]] = {}
    for row in rows.pop("gauntlet", []):
        by_member.setdefault(row["member"], []).append(row)
    for member_rows in by_member.values():
        # The worst cell as it is, and the mean as the sum of the cells' episodes.
        rows.setdefault("gauntlet-worst", []).append(
            min(member_rows, key=lambda row: float(row["defender_success"])))
        total = {name: sum(int(row[name]) for row in member_rows)
                 for name in ("episodes", *OUTCOMES)}
        rows.setdefault("gauntlet-mean", []).append({
            **member_rows[0], **total,
            "defender_success": (total["capture"] + total["timeout"]) / total["episodes"]})
    return rows


def plot_progress(league: LeagueHandle, path: Path) -> Path:
    """Draw the alternating-training panels to `path`: defender success, defender collision
    rate and attacker success against league env steps, each phase shaded by its learning
    side. Each phase's points are joined only within it: the scripted opponent changes sides
    with the learner (APF in a defender phase, Boids in an attacker phase)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    config = league.config
    rows = curve_rows(league)
    figure, axes = plt.subplots(len(PANELS), 1, sharex=True, figsize=(7, 7.5), dpi=110)
    for axis, (title, value_of) in zip(axes, PANELS):
        for index, phase in enumerate(config.phases):
            start = config.steps_before(index)
            if phase.side == "attacker":
                axis.axvspan(start, start + phase.env_steps, color="tab:red", alpha=0.06, lw=0)
            axis.axvline(start, color="grey", lw=0.6)
            if axis is axes[0]:
                axis.text(start, 1.02, phase.side, fontsize=8,
                          color="tab:red" if phase.side == "attacker" else "tab:blue")
        for label, style, key in SERIES:
            for index in range(len(config.phases)):
                points = sorted((int(row["league_steps"]), value_of(row))
                                for row in rows.get(key, []) if int(row["phase"]) == index)
                if points:
                    axis.plot(*zip(*points), label=label, **style)
                    label = None  # one legend entry per series
        axis.set_ylabel(title, fontsize=9)
        axis.set_ylim(-0.02, 1.08)
        axis.grid(alpha=0.3)
    figure.legend(*axes[0].get_legend_handles_labels(), loc="upper center", ncol=3,
                  fontsize=7, frameon=False)
    axes[-1].set_xlabel("league env steps")
    figure.tight_layout(rect=(0, 0, 1, 0.94))
    figure.savefig(path)
    plt.close(figure)
    return Path(path)
