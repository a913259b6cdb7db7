# The paper's alternating schedule (SPEC section 7): five phases, 2.5M environment steps in
# all, defender first; the learner is snapshotted into the pool every 100k steps.
name: paper
root: ../leagues   # relative paths in a config are relative to its folder
env:
  n_defenders: 3
  agility: 2.0
  protocol: paper
phases:
  - {side: defender, env_steps: 500000, snapshot_every: 100000}
  - {side: attacker, env_steps: 500000, snapshot_every: 100000}
  - {side: defender, env_steps: 500000, snapshot_every: 100000}
  - {side: attacker, env_steps: 500000, snapshot_every: 100000}
  - {side: defender, env_steps: 500000, snapshot_every: 100000}
sampling:
  mode: pfsp
  weighting: hard
  k: 2.0
  window: 100
evaluation:
  episodes_per_cell: 100
  seed: 0
  batch: 1024
training:
  # 50 episodes at once: an iteration is then exactly 1,000 env steps, so that the phases and
  # snapshots end where they say (a league refuses lengths that are not whole iterations).
  runners: {envs_per_runner: 50, rollout_fragment_length: 1}
