# Sized for the 2-core CPU dev box (see docs/benchmarks.md for the measurements): the paper's
# protocol with a smaller network and batch, learning rates 3e-4, a shorter warm-up, one update
# per 4 env steps, and a 60-minute wall-clock bound.
name: quick
seed: 0
defender: arboids
attacker: apf
total_steps: 300000
time_limit_minutes: 60
env:
  n_defenders: 3
model:
  hidden: 128
sac:
  actor_lr: 3.0e-4
  critic_lr: 3.0e-4
  alpha_lr: 3.0e-4
  batch_size: 256
  buffer_size: 300000
  warmup_steps: 5000
  updates_per_step: 0.25
curriculum:
  enabled: true
evaluation:
  every_steps: 5000
  episodes: 200
  agility: 2.0
runners:
  rollout_fragment_length: 8
  checkpoint_every_steps: 25000
