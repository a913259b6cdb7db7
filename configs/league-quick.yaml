# The README's main job: a small league that finishes in about three minutes on a 2-core machine.
# Four short alternating phases (defender first), a mid-phase snapshot in each, PFSP over the
# frozen pool, then a 20-episode cross-play matrix, the ratings, and every defender snapshot
# against APF and the gauntlet with the champion they give.
# - The defender starts from the shipped defender hardened against a main attacker learning
#   from scratch and rounds of exploiters (pretrained:arboids-fresh: docs/robustness.md says
#   how it was made and what it scores) with its critics, and fine-tunes as it was trained:
#   quick.yaml's model with LayerNorm critics, alpha near where its run
#   ended (not 1.0, which would first pull the actor toward noise) and its own actions during
#   the warm-up (not uniform noise).
# - The attacker pool holds APF and the zoo (docs/zoo.md); the gauntlet is evaluation only.
name: quick
root: ../leagues   # relative paths in a config are relative to its folder
env:
  n_defenders: 3
  agility: 2.0
  formation_reward: false   # as in quick.yaml, which made the shipped defender
phases:
  - {side: defender, env_steps: 2000, snapshot_every: 1000}
  - {side: attacker, env_steps: 2000, snapshot_every: 1000}
  - {side: defender, env_steps: 2000, snapshot_every: 1000}
  - {side: attacker, env_steps: 2000, snapshot_every: 1000}
sampling:
  mode: pfsp
  weighting: hard
  k: 2.0
  window: 50
zoo:
  - {kind: rush}
  - {kind: weave}
  - {kind: evade}
  - {kind: orbit}
  - {kind: feint}
  - {kind: repulse}
  - {kind: juke}
  - {kind: lure}
gauntlet:   # configs/league-day.yaml's first three: the ones Boids loses most to
  - {name: g-feint-near, kind: feint, params: {offset: 12.0, commit: 40.0, side: 1.0}}
  - {name: g-feint-wide, kind: feint, params: {offset: 40.0, commit: 40.0, side: -1.0}}
  - {name: g-orbit-wide, kind: orbit, params: {radius: 35.0, direction: 1.0, cone: 0.3}}
evaluation:
  episodes_per_cell: 20
  seed: 0
  batch: 256
  snapshot_episodes: 100
training:
  sac: {batch_size: 256, buffer_size: 100000, warmup_steps: 500, warmup_actions: policy,
        updates_per_step: 0.25, actor_lr: 3.0e-5, critic_lr: 3.0e-4, alpha_lr: 3.0e-4,
        theta_lr: 3.0e-5, initial_alpha: 0.005}
  model: {hidden: 128, a_drl: residual, critic_action: executed, theta_detached: true,
          theta_init: 0.5, theta_min: 0.2, critic_layer_norm: true}
  curriculum: {enabled: false}
  # 50 episodes at once: an iteration is then exactly 1,000 env steps, so that the phases and
  # snapshots end where they say (a league refuses lengths that are not whole iterations).
  runners: {envs_per_runner: 50, rollout_fragment_length: 1}
init:
  defender: pretrained:arboids-fresh   # shipped with the package (policies/pretrained/)
