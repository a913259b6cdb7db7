"""How large the shaped formation reward is against the terminal ones, under Boids vs APF.

The formation reward (SPEC section 5) is paid every step; a collision ends the episode with
-50. If the discounted formation reward still to come is below -50, a learner is better off
colliding than carrying on. This plays Boids vs APF episodes (n = 3, L = 2.0 by default) and
prints the per-step formation reward and, over every visited state, the discounted sum of the
formation reward left in the episode.

    python benchmarks/reward_scale.py [--episodes 40] [--agility 2.0] [--gamma 0.99] [--json]
"""

from __future__ import annotations

import argparse
import json

import numpy as np
from arboids.envs import TargetDefenseEnv
from arboids.envs.observations import A_APF, A_BOIDS
from arboids.envs.rewards import COLLISION_PENALTY


def formation_rewards(episodes: int, agility: float) -> list[np.ndarray]:
    """defender_0's formation reward on each non-final step, one array per episode."""
    env = TargetDefenseEnv(n_defenders=3, agility=agility)
    out = []
    for seed in range(episodes):
        obs, _ = env.reset(seed=seed)
        rewards = []
        while env.agents:
            actions = {name: obs[name][A_BOIDS] for name in env.defenders}
            actions["attacker_0"] = obs["attacker_0"][A_APF]
            obs, reward, *_ = env.step(actions)
            if env.agents:  # before the last step the reward is the formation term alone
                rewards.append(reward["defender_0"])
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
    parser.add_argument("--episodes", type=int, default=40)
    parser.add_argument("--agility", type=float, default=2.0)
    parser.add_argument("--gamma", type=float, default=0.99)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    if args.episodes < 1 or not 0 < args.gamma <= 1:
        parser.error("--episodes must be >= 1 and --gamma in (0, 1]")
    episodes = formation_rewards(args.episodes, args.agility)
    steps = np.concatenate(episodes)
    to_go = np.concatenate([discounted_to_go(r, args.gamma) for r in episodes])
    report = {
        "episodes": args.episodes, "agility": args.agility, "gamma": args.gamma,
        "steps": int(steps.size),
        "formation_mean": float(steps.mean()),
        "formation_p10_p50_p90": [float(v) for v in np.percentile(steps, [10, 50, 90])],
        "share_of_steps_negative": float((steps < 0).mean()),
        "to_go_mean": float(to_go.mean()),
        "share_of_states_where_colliding_pays": float((to_go < COLLISION_PENALTY).mean()),
    }
    if args.json:
        print(json.dumps(report))
        return
    for key, value in report.items():
        print(f"{key:38s} {value}")


if __name__ == "__main__":
    main()
