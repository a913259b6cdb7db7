# Sized for the 2-core CPU dev box (measurements: docs/benchmarks.md, docs/results.md): the
# paper's protocol with a smaller network and batch, learning rates 3e-4, a shorter warm-up,
# one update per 4 env steps, 64 episodes advanced at once by the batched env runner, and a
# 60-minute wall-clock bound.
# - theta starts at 0.9 and is held there for 100k env steps, so that a_DRL learns as a whole
#   policy first; then it learns with its own, slower optimizer (3e-5), its gradient training
#   the adapter only. Started near 0, or released early, theta falls to 0 while a_DRL is still
#   worse than Boids, and theta = 0 absorbs: a_DRL then no longer changes what is executed.
# - The formation reward is off (the paper's ablation switch). Under Boids vs APF it is
#   negative on every step (mean -0.66), and in 39% of visited states the discounted formation
#   reward still to come is below a collision's -50 (benchmarks/reward_scale.py): colliding
#   pays. RP trained with it peaked at 76% and then lost it to collisions (11 -> 57 of 200)
#   within 40k steps.
name: quick
seed: 0
defender: arboids
opponents: {apf: 1.0}   # the frozen attacker pool (an ensemble when it has several members)
total_steps: 500000
time_limit_minutes: 60
env:
  n_defenders: 3
  formation_reward: false
model:
  hidden: 128
  theta_detached: true
  theta_init: 0.9
sac:
  actor_lr: 3.0e-4
  critic_lr: 3.0e-4
  alpha_lr: 3.0e-4
  theta_lr: 3.0e-5
  theta_delay_steps: 100000
  batch_size: 256
  buffer_size: 500000
  warmup_steps: 5000
  updates_per_step: 0.25
curriculum:
  enabled: true
evaluation:
  every_steps: 5000
  episodes: 200
  agility: 2.0
checkpoint_every_steps: 25000
runners:
  envs_per_runner: 64
  rollout_fragment_length: 1
