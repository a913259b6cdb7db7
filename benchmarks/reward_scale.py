"""How large a side's shaped reward is against its terminal ones, under Boids vs APF.

Defender (default): the formation reward (SPEC section 5) is paid every step, and a collision
ends the episode with -50. If the discounted formation reward still to come is below -50, a
learner is better off colliding than carrying on.
Attacker (`--side attacker`): the release's shaping (proximity, heading, range -0.1 |x_A|) is
paid every step, and being captured ends the episode with -100. If the discounted shaping still
to come is below -100, an attacker is better off being captured than carrying on.
This plays Boids vs APF episodes (n = 3, L = 2.0 by default) and prints the per-step shaped
reward and, over every visited state, the discounted sum of the shaping left in the episode.

    python benchmarks/reward_scale.py [--side defender|attacker] [--episodes 40] [--agility 2.0]
        [--gamma 0.99] [--attacker-range-weight 0.1] [--json]
"""

from __future__ import annotations

import argparse
import json

import numpy as np
from arboids.envs import TargetDefenseEnv
from arboids.envs.observations import A_APF, A_BOIDS
from arboids.envs.rewards import COLLISION_PENALTY

# The terminal reward that ends an episode early, for each side: what shaping is weighed against.
EARLY_END = {"defender": ("colliding", COLLISION_PENALTY), "attacker": ("being captured", -100.0)}


def shaped_rewards(episodes: int, agility: float, side: str,
                   attacker_range_weight: float = 0.1) -> list[np.ndarray]:
    """The side's reward on each non-final step (the shaping alone), one array per episode:
    defender_0's formation reward, or the attacker's shaping."""
    agent = "defender_0" if side == "defender" else "attacker_0"
    env = TargetDefenseEnv(n_defenders=3, agility=agility, attacker_range_weight=attacker_range_weight)
    out = []
    for seed in range(episodes):
        obs, _ = env.reset(seed=seed)
        rewards = []
        while env.agents:
            actions = {name: obs[name][A_BOIDS] for name in env.defenders}
            actions["attacker_0"] = obs["attacker_0"][A_APF]
            obs, reward, *_ = env.step(actions)
            if env.agents:  # before the last step the reward is the shaping alone
                rewards.append(reward[agent])
        out.append(np.array(rewards))
    return out


def discounted_to_go(rewards: np.ndarray, gamma: float) -> np.ndarray:
    to_go = np.zeros_like(rewards)
    running = 0.0
    for t in range(len(rewards) - 1, -1, -1):
        running = rewards[t] + gamma * running
        to_go[t] = running
    return to_go


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--side", choices=sorted(EARLY_END), default="defender")
    parser.add_argument("--episodes", type=int, default=40)
    parser.add_argument("--agility", type=float, default=2.0)
    parser.add_argument("--gamma", type=float, default=0.99)
    parser.add_argument("--attacker-range-weight", type=float, default=0.1,
                        help="env.attacker_range_weight (release: 0.1)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    if args.episodes < 1 or not 0 < args.gamma <= 1:
        parser.error("--episodes must be >= 1 and --gamma in (0, 1]")
    if not 0 <= args.attacker_range_weight <= 1:
        parser.error("--attacker-range-weight must be in [0, 1]")
    episodes = shaped_rewards(args.episodes, args.agility, args.side, args.attacker_range_weight)
    ending, penalty = EARLY_END[args.side]
    steps = np.concatenate(episodes)
    to_go = np.concatenate([discounted_to_go(r, args.gamma) for r in episodes])
    report = {
        "side": args.side, "episodes": args.episodes, "agility": args.agility, "gamma": args.gamma,
        "steps": int(steps.size),
        "shaping_mean": float(steps.mean()),
        "shaping_p10_p50_p90": [float(v) for v in np.percentile(steps, [10, 50, 90])],
        "share_of_steps_negative": float((steps < 0).mean()),
        "to_go_mean": float(to_go.mean()),
        f"share_of_states_where_{ending.replace(' ', '_')}_pays": float((to_go < penalty).mean()),
    }
    if args.json:
        print(json.dumps(report))
        return
    for key, value in report.items():
        print(f"{key:38s} {value}")


if __name__ == "__main__":
    main()
