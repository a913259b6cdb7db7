"""Exploitability probes: fresh attackers trained to beat one frozen defender.

    report = run_exploit(league, "defender-p4-100000", steps=100_000, seeds=3, every=50_000)
    report.best               # the probe checkpoint that beat the defender most often
    report.exploitability     # its attacker success rate

A probe is an exploiter that never joins the pool: an attacker SAC trained from scratch, with
the league's attacker settings (`attacker_sac`), against the defender alone. A probe's last
weights are not its strongest, and one seed is an anecdote (docs/robustness.md, "Probes on
three seeds": the same probe won 0.48 at 50k env steps and 0.445 at 100k; seeds of one budget
won 0 to 0.715). So each seed's probe is evaluated every `every` env steps as well as at the
end, and the report keeps every checkpoint and names the best: exploitability is the attacker
success of the strongest probe found, not of the last.

A probe may start from a learned attacker of the pool (`start`) instead of from scratch: the
league's strongest attacker has found a way through once, and a probe from it looks for the
next one where it left off. Such a probe fine-tunes its start (`phases.FINE_TUNING`), and the start
itself is its first checkpoint (env steps 0), so the report is never below what it began as.

Each checkpoint's snapshot is kept in `probes/<defender>-<steps>[-from-<start>]/s<seed>-<env
steps>/`, ready for `arboids league import`, with `report.json` beside them; a rerun replaces
the folder.
Evaluations use the league's snapshot settings (`evaluation.snapshot_episodes` on the
evaluation seeds), as the league's own snapshot curves do.
"""

from __future__ import annotations

import json
import shutil
from dataclasses import dataclass

from arboids.policies.controllers import Member
from tqdm import tqdm

from arboids.ray_connect import connect_ray
from arboids.stats import OutcomeCounts

from . import curves
from .errors import LeagueError
from .phases import build_phase_algorithm, opponents_of
from .services import Progress, pool
from .services.leagues import LeagueHandle
from .warm_start import start_learner_from

PROBES_DIR = "probes"
REPORT_FILE = "report.json"
# Added to the league's training seed, so that a probe's draws are not those of the league's
# own attacker learner; probe seed k adds k more.
SEED_OFFSET = 7919


@dataclass(frozen=True)
class ProbeCheckpoint:
    """One probe's weights after `env_steps`, and the defender's episodes against them."""

    seed: int
    env_steps: int
    snapshot: str  # relative to the league directory
    counts: OutcomeCounts

    @property
    def attacker_success(self) -> float:
        return self.counts.attacker_success_rate

    def as_dict(self) -> dict:
        return {"seed": self.seed, "env_steps": self.env_steps, "snapshot": self.snapshot,
                "attacker_success": self.attacker_success, "defender": self.counts.as_dict()}


@dataclass(frozen=True)
class ExploitReport:
    """Every checkpoint of every probe of one defender, and the defender against APF."""

    defender: str
    steps: int
    seeds: int
    start: str | None  # the attacker every probe started from (None: from scratch)
    against_apf: OutcomeCounts
    checkpoints: tuple[ProbeCheckpoint, ...]

    @property
    def best(self) -> ProbeCheckpoint:
        """The checkpoint with the highest attacker success (the earliest of a tie)."""
        return max(self.checkpoints, key=lambda checkpoint: checkpoint.attacker_success)

    @property
    def exploitability(self) -> float:
        return self.best.attacker_success

    @property
    def drop(self) -> float:
        """Defender success against APF minus against the best probe."""
        return self.against_apf.success_rate - self.best.counts.success_rate

    def summary(self) -> str:
        best = self.best
        origin = "" if self.start is None else f" from {self.start}"
        return (f"{self.defender}: the best of {self.seeds} probe(s){origin} of {self.steps:,} steps "
                f"(seed {best.seed} at {best.env_steps:,}) wins {best.attacker_success:.1%} "
                f"({best.counts.breach} breaches of {best.counts.episodes}); the defender holds "
                f"APF at {self.against_apf.success_rate:.1%} (drop {self.drop:+.1%})")

    def as_dict(self) -> dict:
        return {"defender": self.defender, "steps": self.steps, "seeds": self.seeds,
                "start": self.start,
                "exploitability": self.exploitability, "best": self.best.as_dict(),
                "success_vs_apf": self.against_apf.as_dict(), "drop": self.drop,
                "checkpoints": [checkpoint.as_dict() for checkpoint in self.checkpoints]}


def run_exploit(league: LeagueHandle, defender: str, steps: int, seeds: int = 1,
                every: int | None = None, start: str | None = None,
                progress: Progress | None = None) -> ExploitReport:
    """Train `seeds` attacker SACs for `steps` env steps each against frozen `defender`, from
    scratch or from the pool's learned attacker `start` (its weights, and its critics where it
    has them), evaluating each every `every` env steps and at its end; then the defender
    against APF."""
    from arboids.policies.snapshot import save_snapshot

    from .evaluation import CellSpec, evaluate_cells

    member = pool.get_member(league, defender)
    if member.side != "defender":
        raise LeagueError(f"{defender!r} is an attacker; the exploit probe needs a defender")
    if steps < 1 or seeds < 1 or (every is not None and not 0 < every <= steps):
        raise LeagueError(f"need steps >= 1, seeds >= 1 and 0 < every <= steps; got "
                          f"steps={steps}, seeds={seeds}, every={every}")
    origin = None if start is None else pool.learned_member(league, start, "attacker")
    every = every or steps
    # Before RLlib's first learner would start Ray with its defaults (as `run_league`).
    connect_ray(log_to_driver=False)
    player = pool.player(league, member)
    folder = league.directory / PROBES_DIR / f"{defender}-{steps}{f'-from-{start}' if start else ''}"
    shutil.rmtree(folder, ignore_errors=True)
    model = league.config.training.model.model_dump()
    checkpoints = []

    def checkpoint(seed: int, algo) -> None:
        snapshot = folder / f"s{seed}-{algo.env_steps}"
        save_snapshot(algo.policy_module(), "attacker_sac", model, snapshot,
                      probe_of=defender, env_steps=algo.env_steps)
        counts = curves.evaluate_learner(league, algo.policy_module(), "attacker", player)
        checkpoints.append(ProbeCheckpoint(
            seed, algo.env_steps, str(snapshot.relative_to(league.directory)), counts))

    with tqdm(total=seeds * steps, unit="step", leave=False, desc=f"exploit {defender}") as bar:
        for seed in range(seeds):
            algo = build_phase_algorithm(
                league, "attacker", opponents_of(league, "attacker", [defender]),
                seed_offset=SEED_OFFSET + seed, mode="latest", total_steps=steps,
                fine_tunes=origin is not None)
            try:
                if origin is not None:
                    start_learner_from(league, algo, origin, "start")
                    checkpoint(seed, algo)  # the start itself: a probe is at least what it began as
                mark = min(every, steps)
                while algo.env_steps < steps:
                    algo.train()
                    done = min(algo.env_steps, steps)
                    bar.update(seed * steps + done - bar.n)
                    if progress is not None:
                        progress((seed * steps + done) / (seeds * steps) * 0.95,
                                 f"probe {seed + 1}/{seeds}: {done:,}/{steps:,} steps")
                    if algo.env_steps < mark:
                        continue
                    mark = min(mark + every, steps)
                    checkpoint(seed, algo)
            finally:
                algo.stop()
    evaluation = league.config.evaluation
    [apf] = evaluate_cells([CellSpec(player, Member("apf", "apf"))],
                           evaluation.snapshot_episodes, evaluation.seed, league.config.env)
    report = ExploitReport(defender, steps, seeds, start, apf.counts, tuple(checkpoints))
    (folder / REPORT_FILE).write_text(json.dumps(report.as_dict(), indent=2))
    if progress is not None:
        progress(1.0, report.summary())
    return report
