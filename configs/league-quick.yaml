# The README's main job: a small league that finishes in minutes on a 2-core machine.
# Four short alternating phases (defender first), a mid-phase snapshot in each, PFSP over the
# frozen pool, then a 20-episode cross-play matrix and the ratings. The defender starts from the
# shipped ARBoids (pretrained:arboids-quick: docs/results.md says how it was made and
# what it scores), so its model settings are those it was trained with: quick.yaml's, without
# the critics' LayerNorm (added after it was made).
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
evaluation:
  episodes_per_cell: 20
  seed: 0
  batch: 256
training:
  sac: {batch_size: 256, buffer_size: 100000, warmup_steps: 500, updates_per_step: 0.25,
        actor_lr: 3.0e-4, critic_lr: 3.0e-4, alpha_lr: 3.0e-4, theta_lr: 3.0e-5}
  model: {hidden: 128, a_drl: residual, critic_action: executed, theta_detached: true,
          theta_init: 0.5, theta_min: 0.2}
  curriculum: {enabled: false}
init:
  defender: pretrained:arboids-quick   # shipped with the package (policies/pretrained/)
