# Eight rounds of exploiters against a fine-tuning defender: how pretrained:arboids-exploiters
# was made (docs/robustness.md, "Restarted chains, and a faster defender actor"; seed 1's
# champion). A round is three exploiter chains of 10k env steps each, then a 50k-step defender
# phase; 640k env steps in all, 20-35 minutes on the 2-core box. The exploiters start from
# probe-7919, a learned attacker made from a copy of configs/league-zoo-finetune.yaml
# (ft-nolure.yaml: `name: ft-nolure`, `training.seed: 0`, the lure removed from the zoo):
#     arboids league start ft-nolure.yaml
#     arboids league exploit defender-p0-100000 --league ft-nolure --steps 80000 --seeds 2 --every 40000
#     arboids league init configs/league-rounds.yaml
#     arboids league import leagues/ft-nolure/probes/defender-p0-100000-80000/s0-80000 \
#         --name probe-7919 --league rounds
#     arboids league start configs/league-rounds.yaml
#     arboids league champion --league rounds
# - Chains 1 and 2 go on from their own last round. Chain 3 starts each round again from an
#   earlier member: a chain that goes on settles on routes the defender already holds, and a
#   fresh start finds another.
# - The defender's actor learns at 1e-4, not league-day.yaml's 3e-5: APF holds by its share of
#   the defender's episodes, and the slower actor had not learned the learned routes by round 8.
#   Once the exploiters find nothing (round 7 on), APF slips (0.91-0.94 at the final), which is
#   why the champion, not the last snapshot, is what to keep.
# - The attackers learn with `league exploit`'s probe settings (attacker_sac), so that a probe of
#   this league's champion is the same learner as its exploiters, with more steps.
name: rounds
root: ../leagues   # relative paths in a config are relative to its folder
env: {n_defenders: 3, agility: 2.0, formation_reward: false, attacker_range_weight: 0.02}
phases:
  # round 1
  - {side: attacker, learner: exploiter, env_steps: 10000, start: probe-7919}
  - {side: attacker, learner: exploiter, env_steps: 10000, start: probe-7919}
  - {side: attacker, learner: exploiter, env_steps: 10000, start: probe-7919}
  - {side: defender, env_steps: 50000, snapshot_every: 25000}
  # round 2
  - {side: attacker, learner: exploiter, env_steps: 10000, start: exploiter-p0-10000}
  - {side: attacker, learner: exploiter, env_steps: 10000, start: exploiter-p1-10000}
  - {side: attacker, learner: exploiter, env_steps: 10000, start: exploiter-p0-10000}
  - {side: defender, env_steps: 50000, snapshot_every: 25000}
  # round 3
  - {side: attacker, learner: exploiter, env_steps: 10000, start: exploiter-p4-10000}
  - {side: attacker, learner: exploiter, env_steps: 10000, start: exploiter-p5-10000}
  - {side: attacker, learner: exploiter, env_steps: 10000, start: exploiter-p1-10000}
  - {side: defender, env_steps: 50000, snapshot_every: 25000}
  # round 4
  - {side: attacker, learner: exploiter, env_steps: 10000, start: exploiter-p8-10000}
  - {side: attacker, learner: exploiter, env_steps: 10000, start: exploiter-p9-10000}
  - {side: attacker, learner: exploiter, env_steps: 10000, start: exploiter-p4-10000}
  - {side: defender, env_steps: 50000, snapshot_every: 25000}
  # round 5
  - {side: attacker, learner: exploiter, env_steps: 10000, start: exploiter-p12-10000}
  - {side: attacker, learner: exploiter, env_steps: 10000, start: exploiter-p13-10000}
  - {side: attacker, learner: exploiter, env_steps: 10000, start: exploiter-p2-10000}
  - {side: defender, env_steps: 50000, snapshot_every: 25000}
  # round 6
  - {side: attacker, learner: exploiter, env_steps: 10000, start: exploiter-p16-10000}
  - {side: attacker, learner: exploiter, env_steps: 10000, start: exploiter-p17-10000}
  - {side: attacker, learner: exploiter, env_steps: 10000, start: exploiter-p5-10000}
  - {side: defender, env_steps: 50000, snapshot_every: 25000}
  # round 7
  - {side: attacker, learner: exploiter, env_steps: 10000, start: exploiter-p20-10000}
  - {side: attacker, learner: exploiter, env_steps: 10000, start: exploiter-p21-10000}
  - {side: attacker, learner: exploiter, env_steps: 10000, start: probe-7919}
  - {side: defender, env_steps: 50000, snapshot_every: 25000}
  # round 8
  - {side: attacker, learner: exploiter, env_steps: 10000, start: exploiter-p24-10000}
  - {side: attacker, learner: exploiter, env_steps: 10000, start: exploiter-p25-10000}
  - {side: attacker, learner: exploiter, env_steps: 10000, start: exploiter-p8-10000}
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
  defender: pretrained:arboids-lure
