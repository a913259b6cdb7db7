# A small league that finishes in minutes on a 2-core machine: three short alternating
# phases, a mid-phase snapshot each, and a coarse cross-play matrix.
name: quick
root: leagues
env:
  n_defenders: 3
  agility: 2.0
phases:
  - {side: defender, env_steps: 3000, snapshot_every: 1500}
  - {side: attacker, env_steps: 3000, snapshot_every: 1500}
  - {side: defender, env_steps: 3000, snapshot_every: 1500}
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
  sac: {batch_size: 256, buffer_size: 100000, warmup_steps: 500}
  model: {hidden: 64}
  evaluation: {every_steps: 1500, episodes: 20}
  runners: {checkpoint_every_steps: 1500}
