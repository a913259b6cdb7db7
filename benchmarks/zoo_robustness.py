"""Defenders against APF and every attacker of the zoo, on the same fixed-seed episodes.

    python benchmarks/zoo_robustness.py --defender shipped=pretrained:arboids-quick \\
        --defender zoo=runs/zoo-s0/best [--gauntlet] [--attacker 'feint:offset=40'] \\
        [--agility 2.0,3.0] [--episodes 400] [--json F]

Boids is always the first defender. `--gauntlet` adds the gauntlet of configs/league-day.yaml
(each strategy with fixed parameters outside its default ranges), `--attacker` any zoo spec.
Every cell of one agility plays the same initial states (one seed for all, the zoo's
parameters from their own stream), so the defenders compare on equal terms. For each
(defender, agility): success against each attacker with how it was won (capture / timeout)
and lost (breach / collision), the mean and worst of the zoo and of the held-out attackers,
and the attackers where the defender is below both 0.85 and Boids - 5 points.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from arboids.envs import EnvConfig
from arboids.envs.rollout import count_outcomes, play
from arboids.envs.scripted import ZOO, ScriptedController
from arboids.league.config import load_league_config
from arboids.policies.controllers import Member

ATTACKERS = ("apf", *ZOO)
GAUNTLET_CONFIG = Path(__file__).parents[1] / "configs" / "league-day.yaml"


def defender_controller(source: str):
    return Member.named(source, "defender").controller("defender")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--defender", action="append", default=[], metavar="LABEL=SOURCE",
                        help="A snapshot, checkpoint or run directory, or pretrained:NAME.")
    parser.add_argument("--gauntlet", action="store_true")
    parser.add_argument("--attacker", action="append", default=[], metavar="SPEC")
    parser.add_argument("--agility", default="2.0,3.0")
    parser.add_argument("--episodes", type=int, default=400)
    parser.add_argument("--seed", type=int, default=20261218)
    parser.add_argument("--json", type=Path, help="Also write every cell here.")
    args = parser.parse_args(argv)

    defenders = {"boids": "boids"} | dict(item.split("=", 1) for item in args.defender)
    attackers = {name: ScriptedController(name) for name in ATTACKERS}
    if args.gauntlet:
        attackers |= {a.member_name: ScriptedController(a.kind, a.params)
                      for a in load_league_config(GAUNTLET_CONFIG).gauntlet}
    attackers |= {spec: Member.named(spec, "attacker").controller("attacker") for spec in args.attacker}
    held_out = [name for name in attackers if name not in ATTACKERS]
    agilities = [float(value) for value in args.agility.split(",")]
    cells: dict[str, dict] = {}
    for label, source in defenders.items():
        defender = defender_controller(source)
        for agility in agilities:
            env = EnvConfig(agility=agility, formation_reward=False)
            for attacker, controller in attackers.items():
                counts = count_outcomes(play(env, defender, controller, args.episodes, args.seed))
                cells[f"{label}|{agility}|{attacker}"] = counts.as_dict()
                print(f"  {label:12s} L={agility} vs {attacker:8s} {counts.success_rate:6.1%}",
                      file=sys.stderr)

    print(f"\ndefender success, {args.episodes} episodes per cell, seed {args.seed}, n = 3; "
          "each cell: success (captures / timeouts / breaches / collisions)\n")
    groups = {"zoo": list(ZOO)} | ({"held out": held_out} if held_out else {})
    print("| defender | L | " + " | ".join(attackers) + "".join(
        f" | {group} mean | {group} worst" for group in groups) + " | below both 0.85 and "
        "Boids - 5 |")
    print("|---|---|" + "---|" * (len(attackers) + 2 * len(groups) + 1))
    for label in defenders:
        for agility in agilities:
            row = {a: cells[f"{label}|{agility}|{a}"] for a in attackers}
            rate = {a: row[a]["success_rate"] for a in attackers}
            boids = {a: cells[f"boids|{agility}|{a}"]["success_rate"] for a in attackers}
            weak = [a for a in attackers if a != "apf" and rate[a] < 0.85
                    and rate[a] < boids[a] - 0.05]
            text = [f"{c['success_rate']:.3f} ({c['capture']}/{c['timeout']}/{c['breach']}/"
                    f"{c['collision']})" for c in row.values()]
            summary = "".join(
                f" | {sum(rate[a] for a in names) / len(names):.3f} | "
                f"{min(rate[a] for a in names):.3f} ({min(names, key=rate.get)})"
                for names in groups.values())
            print(f"| {label} | {agility} | " + " | ".join(text) + summary +
                  f" | {', '.join(weak) or 'none'} |")
    if args.json:
        args.json.write_text(json.dumps(cells, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
