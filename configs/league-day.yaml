# A league that fits in well under 2 hours on the 2-core box (docs/results.md, "The day league"):
# the paper's five alternating phases (defender first), warm-started from a trained quick.yaml
# ARBoids with its critics, 460k env steps in all, then a 100-episode cross-play matrix.
#
# The start is the shipped defender hardened by rounds of exploiters, with its critics
# (pretrained:arboids-exploiters, docs/robustness.md). From it, three seeds' finals hold APF at
# 0.995, 0.990 and 0.770: on seed 0 the league's fresh attacker beats the start ("Restarted
# chains, and a faster defender actor"); on seeds 1 and 2 it finds nothing, and seed 2's
# defender learns to chase and lets APF through; their champions hold 0.98 or more ("A league
# whose attackers find nothing: the defender drifts off APF"). Not pretrained:arboids-fresh:
# from it (seed 1) the second defender phase lost APF (0.615-0.90) and the final fell to 0.525
# ("A main attacker beside the exploiters"), and under a fixed mixture for the defender the
# finals of seeds 0-2 are 1.000, 0.975 and 0.855, with the lure given up (the section of seeds
# 1 and 2). The three seeds' finals of "How pretrained:arboids-lure was made" were measured from
# pretrained:arboids-lure (commit 61ea291); the three-seed figures of docs/robustness.md
# ("Averaged snapshots: the day league keeps APF") were measured from pretrained:arboids-zoo
# and without the lure in the zoo (the file as of commit e1469d5); the older ones of
# docs/results.md from a 250k-step quick.yaml run without the zoo (commit ae3e1c1). It is the
# robustness league: the zoo in the pool under PFSP, the gauntlet beside APF on every defender
# snapshot.
#     arboids league start configs/league-day.yaml
#
# Attacker phases of 80k steps: a fresh attacker SAC beats APF against a trained defender after
# 40k (docs/results.md). Defender phases of 100k: the warm-started defender keeps its critics, so
# it fine-tunes from its first update. The ensemble run of docs/results.md is this file with
# `name: day-mixture` and the defender_sampling line uncommented.
# - Snapshots are Polyak averages of the defender's weights over about 100k env steps, a whole
#   defender phase (sac.eval_polyak: 0.99), and its actor learns at 3e-5, as in the main job.
#   The raw weights cross APF's breach line and back within 20k env steps; averaged over 20k
#   (0.95), three seeds of six ended below 0.6 against APF; over 100k the snapshots hold it
#   (docs/robustness.md, "Averaged snapshots: the day league keeps APF"). alpha starts at 0.01,
#   near where a trained run ends, not at 1.0, which would first pull the warm-started actor
#   towards noise.
name: day
root: ../leagues   # relative paths in a config are relative to its folder
env:
  n_defenders: 3
  agility: 2.0
  formation_reward: false   # as in quick.yaml, where it made colliding pay
  # At the default 0.1, being captured ends a range penalty that outweighs the capture, so a
  # learned attacker is paid to be caught: this league's attackers at 0.1 won nothing, not even
  # against Boids (docs/robustness.md, "The day league on three seeds").
  attacker_range_weight: 0.02
phases:
  - {side: defender, env_steps: 100000, snapshot_every: 20000}
  - {side: attacker, env_steps: 80000, snapshot_every: 20000}
  - {side: defender, env_steps: 100000, snapshot_every: 20000}
  - {side: attacker, env_steps: 80000, snapshot_every: 20000}
  - {side: defender, env_steps: 100000, snapshot_every: 20000}
sampling:
  mode: pfsp
  weighting: hard
  k: 2.0
  window: 100
# defender_sampling: {mode: mixture, scripted_weight: 0.5}
# Every zoo strategy joins the attacker pool, its parameters drawn per episode (docs/zoo.md).
zoo:
  - {kind: rush}
  - {kind: weave}
  - {kind: evade}
  - {kind: orbit}
  - {kind: feint}
  - {kind: repulse}
  - {kind: juke}
  - {kind: lure}
# Evaluation only: each strategy with fixed parameters outside its default ranges, so that no
# learner has met them; the two feints and the wide orbit are the ones Boids loses most to
# (docs/robustness.md). Every defender snapshot plays them on the evaluation seeds.
gauntlet:
  - {name: g-feint-near, kind: feint, params: {offset: 12.0, commit: 40.0, side: 1.0}}
  - {name: g-feint-wide, kind: feint, params: {offset: 40.0, commit: 40.0, side: -1.0}}
  - {name: g-orbit-wide, kind: orbit, params: {radius: 35.0, direction: 1.0, cone: 0.3}}
  - {name: g-orbit-tight, kind: orbit, params: {radius: 14.0, direction: -1.0, cone: 1.5}}
  - {name: g-weave-long, kind: weave, params: {amplitude: 1.4, wavelength: 40.0, phase: 0.0}}
  - {name: g-rush-slow, kind: rush, params: {throttle: 0.5, aim_off: 0.35}}
  - {name: g-juke-early, kind: juke, params: {trigger: 13.0, angle: 1.0}}
  - {name: g-repulse-strong, kind: repulse, params: {attraction: 0.04, gain: 8000.0, reach: 15.0}}
evaluation:
  episodes_per_cell: 100
  seed: 0
  batch: 1024
  snapshot_episodes: 200
training:
  # quick.yaml's recipe, so that the start's weights fit and act as they were trained.
  model: {hidden: 128, a_drl: residual, critic_action: executed, theta_detached: true,
          theta_init: 0.5, theta_min: 0.2, critic_layer_norm: true}
  sac: {actor_lr: 3.0e-5, critic_lr: 3.0e-4, alpha_lr: 3.0e-4, theta_lr: 3.0e-5,
        batch_size: 256, buffer_size: 500000, warmup_steps: 5000, warmup_actions: policy,
        updates_per_step: 0.25, initial_alpha: 0.01, eval_polyak: 0.99}
  curriculum: {enabled: false}
  # 50 episodes at once: an iteration is then exactly 1,000 env steps, so that the phases and
  # snapshots end where they say (a league refuses lengths that are not whole iterations).
  # Compiled: the SAC step ran 2x as fast end to end as eager on the 2-core box
  # (docs/benchmarks.md), which pays back the first compile within the first phase.
  runners: {envs_per_runner: 50, rollout_fragment_length: 1, compile: true}
# The attacker learns as a fresh learner does (quick.yaml's learning rate, temperature 1, uniform
# warm-up actions, raw weights in its snapshots), not with the fine-tuning defender's settings,
# under which learned attackers found nothing (docs/league.md).
attacker_sac: {actor_lr: 3.0e-4, initial_alpha: 1.0, warmup_actions: uniform, eval_polyak: 0.0}
init:
  defender: pretrained:arboids-exploiters
