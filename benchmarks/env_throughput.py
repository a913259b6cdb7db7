"""Env-steps per second: the PettingZoo env (one env) and the batched core at several batch sizes.

3 defenders, Boids defenders vs the APF attacker: both controllers are computed every step
(they are part of the observation). Batched runs auto-reset finished episodes.

    python benchmarks/env_throughput.py [--json] [--seconds 3]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
from arboids.envs import EnvConfig, TargetDefenseEnv, core
from arboids.envs.observations import A_APF, A_BOIDS


def single_env_steps_per_s(cfg: EnvConfig, seconds: float) -> float:
    env = TargetDefenseEnv(cfg=cfg)
    obs, _ = env.reset(seed=0)
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        if not env.agents:
            obs, _ = env.reset()
        actions = {name: obs[name][A_BOIDS] for name in env.defenders}
        actions["attacker_0"] = obs["attacker_0"][A_APF]
        obs, *_ = env.step(actions)
        steps += 1
    return steps / (time.perf_counter() - start)


def batched_env_steps_per_s(cfg: EnvConfig, batch: int, seconds: float) -> float:
    rng = np.random.default_rng(0)
    state, obs = core.reset(cfg, rng, batch)
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        actions = np.concatenate([obs.defender[..., A_BOIDS], obs.attacker[:, None, A_APF]], 1)
        result = core.step(cfg, state, actions, core.sample_noise(cfg, rng, batch))
        state, obs = core.reset_done(cfg, result, rng)
        steps += batch
    return steps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--seconds", type=float, default=3.0, help="time per measurement")
    args = parser.parse_args()
    cfg = EnvConfig(n_defenders=3, agility=2.0)
    batched_env_steps_per_s(cfg, 8, 0.2)  # load the compiled kernels before timing
    figures = {
        "single_env_steps_per_s": single_env_steps_per_s(cfg, args.seconds),
        "batched_env_steps_per_s": {
            str(b): batched_env_steps_per_s(cfg, b, args.seconds) for b in (1, 64, 1024, 4096)
        },
    }
    if args.json:
        print(json.dumps(figures))
        return
    print(f"PettingZoo env (one env): {figures['single_env_steps_per_s']:>12,.0f} steps/s")
    for batch, rate in figures["batched_env_steps_per_s"].items():
        print(f"batched core, batch {batch:>5}: {rate:>12,.0f} env-steps/s")


if __name__ == "__main__":
    main()
