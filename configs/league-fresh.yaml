# How pretrained:arboids-fresh was made (docs/robustness.md, "A main attacker beside the
# exploiters"): pretrained:arboids-exploiters hardened against a main attacker that learns from
# scratch round after round, beside two exploiters a round, then twice more from copies of
# this file. Three stages, about 65 minutes in all on the 2-core box:
# 1. The start attacker: the day league's first two phases from arboids-exploiters (a copy of
#    configs/league-day.yaml with `name: dayx` and its last three phases removed, 12 minutes);
#    its attacker-p1-80000 wins 0.61 against arboids-exploiters.
#        arboids league start dayx.yaml
#        arboids league init configs/league-fresh.yaml
#        arboids league import leagues/dayx/snapshots/attacker-p1-80000 --name day-attacker --league fresh
#        arboids league start configs/league-fresh.yaml
# 2. This file: six rounds of a 20k-step main attacker (from scratch, going on from round to
#    round against the defenders' pool under PFSP), two 10k-step exploiters (one chain going
#    on, one restarting from an earlier member) and a 50k-step defender phase (25 minutes).
#    Then a probe from the last main attacker against the champion:
#        arboids league exploit defender-p15-50000 --league fresh --steps 40000 --every 20000 \
#            --start attacker-p20-20000
#    (its 40k checkpoint is `fresh-probe` below; it beats every defender here, Boids included).
# 3. fresh2, a copy with four rounds of a 30k-step main attacker, exploiters from fresh-probe
#    and the round's main attacker, and 60k-step defender phases, from
#    `init: {defender: ../leagues/fresh/snapshots/defender-p19-25000, attacker:
#    ../leagues/fresh/snapshots/attacker-p20-20000}` with day-attacker and fresh-probe imported
#    (20 minutes):
#        arboids league import \
#            leagues/fresh/probes/defender-p15-50000-40000-from-attacker-p20-20000/s0-40000 \
#            --name fresh-probe --league fresh2
#    Then focus, a copy with one 100k-step defender phase from fresh2's champion
#    (defender-p15-30000) and `shares: {apf: 0.35, fresh-probe: 0.3, lure: 0.1}` (6 minutes).
#    arboids-fresh is focus's last snapshot, defender-p0-100000.
name: fresh
root: ../leagues   # relative paths in a config are relative to its folder
env: {n_defenders: 3, agility: 2.0, formation_reward: false, attacker_range_weight: 0.02}
phases:
  # round 1
  - {side: attacker, env_steps: 20000}
  - {side: attacker, learner: exploiter, env_steps: 10000, start: day-attacker}
  - {side: attacker, learner: exploiter, env_steps: 10000, start: day-attacker}
  - {side: defender, env_steps: 50000, snapshot_every: 25000}
  # round 2
  - {side: attacker, env_steps: 20000}
  - {side: attacker, learner: exploiter, env_steps: 10000, start: exploiter-p1-10000}
  - {side: attacker, learner: exploiter, env_steps: 10000, start: exploiter-p2-10000}
  - {side: defender, env_steps: 50000, snapshot_every: 25000}
  # round 3
  - {side: attacker, env_steps: 20000}
  - {side: attacker, learner: exploiter, env_steps: 10000, start: exploiter-p5-10000}
  - {side: attacker, learner: exploiter, env_steps: 10000, start: day-attacker}
  - {side: defender, env_steps: 50000, snapshot_every: 25000}
  # round 4
  - {side: attacker, env_steps: 20000}
  - {side: attacker, learner: exploiter, env_steps: 10000, start: exploiter-p9-10000}
  - {side: attacker, learner: exploiter, env_steps: 10000, start: exploiter-p5-10000}
  - {side: defender, env_steps: 50000, snapshot_every: 25000}
  # round 5
  - {side: attacker, env_steps: 20000}
  - {side: attacker, learner: exploiter, env_steps: 10000, start: exploiter-p13-10000}
  - {side: attacker, learner: exploiter, env_steps: 10000, start: day-attacker}
  - {side: defender, env_steps: 50000, snapshot_every: 25000}
  # round 6
  - {side: attacker, env_steps: 20000}
  - {side: attacker, learner: exploiter, env_steps: 10000, start: exploiter-p17-10000}
  - {side: attacker, learner: exploiter, env_steps: 10000, start: exploiter-p9-10000}
  - {side: defender, env_steps: 50000, snapshot_every: 25000}
sampling: {mode: pfsp, weighting: hard, k: 2.0, window: 100}
# The defender's opponents: APF and the lure keep fixed shares, PFSP splits the rest over the
# zoo and the learned attackers.
defender_sampling: {mode: pfsp, weighting: hard, k: 2.0, window: 100,
                    shares: {apf: 0.4, lure: 0.1}}
zoo:
  - {kind: rush}
  - {kind: weave}
  - {kind: evade}
  - {kind: orbit}
  - {kind: feint}
  - {kind: repulse}
  - {kind: juke}
  - {kind: lure}
gauntlet:   # configs/league-day.yaml's
  - {name: g-feint-near, kind: feint, params: {offset: 12.0, commit: 40.0, side: 1.0}}
  - {name: g-feint-wide, kind: feint, params: {offset: 40.0, commit: 40.0, side: -1.0}}
  - {name: g-orbit-wide, kind: orbit, params: {radius: 35.0, direction: 1.0, cone: 0.3}}
  - {name: g-orbit-tight, kind: orbit, params: {radius: 14.0, direction: -1.0, cone: 1.5}}
  - {name: g-weave-long, kind: weave, params: {amplitude: 1.4, wavelength: 40.0, phase: 0.0}}
  - {name: g-rush-slow, kind: rush, params: {throttle: 0.5, aim_off: 0.35}}
  - {name: g-juke-early, kind: juke, params: {trigger: 13.0, angle: 1.0}}
  - {name: g-repulse-strong, kind: repulse, params: {attraction: 0.04, gain: 8000.0, reach: 15.0}}
evaluation: {episodes_per_cell: 100, seed: 0, batch: 1024, snapshot_episodes: 200}
training:
  model: {hidden: 128, a_drl: residual, critic_action: executed, theta_detached: true,
          theta_init: 0.5, theta_min: 0.2, critic_layer_norm: true}
  sac: {actor_lr: 1.0e-4, critic_lr: 3.0e-4, alpha_lr: 3.0e-4, theta_lr: 3.0e-5,
        batch_size: 256, buffer_size: 500000, warmup_steps: 5000, warmup_actions: policy,
        updates_per_step: 0.25, initial_alpha: 0.01, eval_polyak: 0.99}
  curriculum: {enabled: false}
  seed: 1
  runners: {envs_per_runner: 50, rollout_fragment_length: 1, compile: true}
attacker_sac: {actor_lr: 3.0e-4, initial_alpha: 1.0, warmup_actions: uniform, eval_polyak: 0.0}
init:
  defender: pretrained:arboids-exploiters
