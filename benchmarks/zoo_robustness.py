"""Defenders against APF and every attacker of the zoo, on the same fixed-seed episodes.

    python benchmarks/zoo_robustness.py --defender shipped=pretrained:arboids-quick \\
        --defender zoo=runs/zoo-s0/best [--agility 2.0,3.0] [--episodes 400] [--json F]

Boids is always the first defender. Every cell of one agility plays the same initial states
(one seed for all, the zoo's parameters from their own stream), so the defenders compare on
equal terms. For each (defender, agility): success against each attacker with how it was won
(capture / timeout) and lost (breach / collision), then the zoo's mean and worst strategy,
and the strategies where the defender is below both 0.85 and Boids - 5 points.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from arboids.envs import EnvConfig
from arboids.envs.rollout import OutcomeCounts, play
from arboids.envs.scripted import ZOO, ScriptedController
from arboids.league.config import InitConfig
from arboids.policies.controllers import controller_for
from arboids.policies.snapshot import read_meta, resolve_snapshot

ATTACKERS = ("apf", *ZOO)


def defender_controller(source: str):
    if source == "boids":
        return ScriptedController("boids")
    directory = resolve_snapshot(InitConfig.path_of(source), "defender")
    return controller_for(read_meta(directory)["kind"], directory, side="defender")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--defender", action="append", default=[], metavar="LABEL=SOURCE",
                        help="A snapshot, checkpoint or run directory, or pretrained:NAME.")
    parser.add_argument("--agility", default="2.0,3.0")
    parser.add_argument("--episodes", type=int, default=400)
    parser.add_argument("--seed", type=int, default=20261218)
    parser.add_argument("--json", type=Path, help="Also write every cell here.")
    args = parser.parse_args(argv)

    defenders = {"boids": "boids"} | dict(item.split("=", 1) for item in args.defender)
    agilities = [float(value) for value in args.agility.split(",")]
    cells: dict[str, dict] = {}
    for label, source in defenders.items():
        defender = defender_controller(source)
        for agility in agilities:
            env = EnvConfig(agility=agility, formation_reward=False)
            for attacker in ATTACKERS:
                counts = OutcomeCounts.from_outcomes(play(
                    env, defender, ScriptedController(attacker), args.episodes, args.seed))
                cells[f"{label}|{agility}|{attacker}"] = counts.as_dict()
                print(f"  {label:12s} L={agility} vs {attacker:8s} {counts.success_rate:6.1%}",
                      file=sys.stderr)

    print(f"\ndefender success, {args.episodes} episodes per cell, seed {args.seed}, n = 3; "
          "each cell: success (captures / timeouts / breaches / collisions)\n")
    print("| defender | L | " + " | ".join(ATTACKERS) + " | zoo mean | zoo worst | below both "
          "0.85 and Boids - 5 |")
    print("|---|---|" + "---|" * (len(ATTACKERS) + 3))
    for label in defenders:
        for agility in agilities:
            row = {a: cells[f"{label}|{agility}|{a}"] for a in ATTACKERS}
            zoo = {a: row[a]["success_rate"] for a in ZOO}
            boids = {a: cells[f"boids|{agility}|{a}"]["success_rate"] for a in ZOO}
            weak = [a for a in ZOO if zoo[a] < 0.85 and zoo[a] < boids[a] - 0.05]
            worst = min(zoo, key=zoo.get)
            text = [f"{c['success_rate']:.3f} ({c['capture']}/{c['timeout']}/{c['breach']}/"
                    f"{c['collision']})" for c in row.values()]
            print(f"| {label} | {agility} | " + " | ".join(text) +
                  f" | {sum(zoo.values()) / len(zoo):.3f} | {zoo[worst]:.3f} ({worst}) | "
                  f"{', '.join(weak) or 'none'} |")
    if args.json:
        args.json.write_text(json.dumps(cells, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
