"""Did a league make its defender more robust? Defenders against attacker groups, same episodes.

    python benchmarks/league_robustness.py --league leagues/day --league leagues/day-mixture

For each league named: its start (`defender-init`) and its final defender (the newest defender
snapshot), beside Boids, against
- APF;
- "met": that league's own learned attackers, which its defenders trained against;
- "held out": every other named league's learned attackers, which it never met (an attacker
  with the same weights as one it met is left out: two leagues from the same start and seed
  are identical until their configs first make a difference);
- "mixture": APF at half weight and the held-out attackers sharing the other half;
- "probe": the strongest checkpoint of each exploit probe run under each league's `probes/`
  (`arboids league exploit`, as its report.json names it).
Every cell plays the same episodes (one seed for all), so two defenders are compared on the
same initial states. A group's success pools its attackers' episodes (equal episodes per
attacker, so it is their mean), with a Wilson 95% interval.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from arboids.envs import EnvConfig
from arboids.envs.outcomes import Outcome
from arboids.envs.rollout import play
from arboids.league.probe import PROBES_DIR, REPORT_FILE
from arboids.league.services import leagues, pool
from arboids.policies.controllers import controller_for
from arboids.policies.snapshot import MODULE_FILE, read_meta, resolve_snapshot

from arboids.stats import wilson_interval

SUCCESS = (Outcome.CAPTURE, Outcome.TIMEOUT)


@dataclass(frozen=True)
class Player:
    label: str
    kind: str
    path: str | None


def league_players(directory: Path) -> tuple[list[Player], list[Player], list[Player]]:
    """(the start and the final defender, the learned attackers, the exploit probes)."""
    league = leagues.open_league(directory.parent, directory.name)
    name = league.name

    def player(member) -> Player:
        return Player(f"{name}/{member.name}", member.kind, str(league.path_of(member).resolve()))

    defenders = [m for m in pool.pool(league, "defender") if m.path is not None]
    start = [m for m in defenders if m.phase is None]
    final = [m for m in defenders if m.phase is not None][-1:]
    attackers = [player(m) for m in pool.pool(league, "attacker") if m.path is not None
                 and m.phase is not None]
    # Each probe run's strongest checkpoint, as its report names it.
    bests = [json.loads(report.read_text())["best"]["snapshot"]
             for report in sorted((league.directory / PROBES_DIR).glob(f"*/{REPORT_FILE}"))]
    probes = [Player(f"{name}/probe:{best}", read_meta(resolve_snapshot(path, "attacker"))["kind"],
                     str(path.resolve()))
              for best in bests for path in [league.directory / best]]
    return [player(m) for m in start + final], attackers, probes


def digest(player: Player) -> str:
    return hashlib.sha256((Path(player.path) / MODULE_FILE).read_bytes()).hexdigest()


def successes(env: EnvConfig, defender: Player, attacker: Player, episodes: int,
              seed: int) -> np.ndarray:
    """Per episode, whether the defender won (capture or time-out)."""
    codes = play(env, controller_for(defender.kind, defender.path, side="defender"),
                 controller_for(attacker.kind, attacker.path, side="attacker"), episodes, seed,
                 batch=episodes)
    return np.isin(codes, SUCCESS)


def group(won: dict[str, np.ndarray], members: list[str]) -> dict | None:
    if not members:
        return None
    wins = np.concatenate([won[m] for m in members])
    low, high = wilson_interval(int(wins.sum()), wins.size)
    return {"success": float(wins.mean()), "ci95": [low, high], "episodes": int(wins.size),
            "worst": min(members, key=lambda m: won[m].mean()),
            "worst_success": float(min(won[m].mean() for m in members))}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--league", type=Path, action="append", required=True,
                        help="A league directory (ROOT/NAME); give it once per league.")
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--seed", type=int, default=12345)
    parser.add_argument("--agility", type=float, default=2.0)
    parser.add_argument("--json", type=Path, help="Also write every cell and group here.")
    args = parser.parse_args(argv)

    found = {directory.name: league_players(directory) for directory in args.league}
    first = leagues.open_league(args.league[0].parent, args.league[0].name).config
    env = first.env.model_copy(update={"agility": args.agility})
    apf = Player("apf", "apf", None)
    defenders = [Player("boids", "boids", None)]
    for own, _, _ in found.values():
        defenders += own
    attackers = [apf] + [a for _, learned, probes in found.values() for a in learned + probes]

    # Leagues from the same start share a `defender-init` with the same weights: it plays once.
    played: dict[tuple[str, str], np.ndarray] = {}
    won = {}
    for defender in defenders:
        weights = digest(defender) if defender.path else defender.label
        for attacker in attackers:
            key = (weights, attacker.label)
            if key not in played:
                played[key] = successes(env, defender, attacker, args.episodes, args.seed)
            won[(defender.label, attacker.label)] = played[key]
            print(f"  {defender.label:34s} vs {attacker.label:40s} "
                  f"{won[(defender.label, attacker.label)].mean():6.1%}", file=sys.stderr)

    digests = {a.label: digest(a) for _, learned, _ in found.values() for a in learned}
    report = {}
    for defender in defenders:
        row = {a.label: won[(defender.label, a.label)] for a in attackers}
        league = defender.label.split("/")[0] if "/" in defender.label else None
        met = [a.label for a in found.get(league, ([], [], []))[1]]
        # Leagues that share a start and a seed can be identical up to their first difference:
        # another league's attacker with the very weights of one met is not held out.
        seen = {digests[label] for label in met}
        held = [a.label for name, (_, learned, _) in found.items() if name != league
                for a in learned if digests[a.label] not in seen]
        probes = [p.label for _, _, ps in found.values() for p in ps]
        mixture = group(row, held)
        report[defender.label] = {
            "apf": group(row, ["apf"]), "met": group(row, met), "held_out": mixture,
            "mixture": None if mixture is None else {
                "success": 0.5 * row["apf"].mean() + 0.5 * mixture["success"]},
            "probes": {p: float(row[p].mean()) for p in probes},
        }

    def cell(entry) -> str:
        if entry is None:
            return "—"
        if "ci95" not in entry:
            return f"{entry['success']:.3f}"
        low, high = entry["ci95"]
        return f"{entry['success']:.3f} [{low:.2f}, {high:.2f}]"

    print(f"\ndefender success at L = {args.agility}, {args.episodes} episodes per attacker, "
          f"seed {args.seed} (the same episodes in every cell)\n")
    print("| defender | APF | met (own league's attackers) | held out (other leagues') | "
          "worst held out | mixture (APF ½ + held out ½) | probes |")
    print("|---|---|---|---|---|---|---|")
    for label, entry in report.items():
        held = entry["held_out"]
        worst = "—" if held is None else f"{held['worst_success']:.3f} ({held['worst']})"
        probes = ", ".join(f"{p.replace('/probe:', ' probe of ')} {v:.3f}"
                           for p, v in entry["probes"].items())
        print(f"| {label} | {cell(entry['apf'])} | {cell(entry['met'])} | {cell(held)} | "
              f"{worst} | {cell(entry['mixture'])} | {probes or '—'} |")
    if args.json:
        cells = {f"{d} vs {a}": float(w.mean()) for (d, a), w in won.items()}
        args.json.write_text(json.dumps({"groups": report, "cells": cells}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
