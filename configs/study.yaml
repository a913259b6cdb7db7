# The 3-seed comparison of ARBoids, RP and SAC (docs/results.md, issues 8 and 12): quick.yaml's
# network, learning rates and batch, 200k env steps per run, ARBoids and RP started at the
# Boids prior by behaviour cloning (prior.clone_steps; vanilla SAC has no prior), ARBoids'
# theta learned as the paper does: through the critic, with the actor's optimizer, from 0.5.
#   arboids study configs/study.yaml --seeds 3 --defenders arboids,rp,sac --concurrent 1
name: study
seed: 0
defender: arboids
opponents: {apf: 1.0}
total_steps: 200000
env:
  n_defenders: 3
  formation_reward: false
model:
  hidden: 128
  theta_init: 0.5
prior:
  clone_steps: 2000
sac:
  actor_lr: 3.0e-4
  critic_lr: 3.0e-4
  alpha_lr: 3.0e-4
  batch_size: 256
  buffer_size: 500000
  warmup_steps: 5000
  updates_per_step: 0.25
curriculum:
  enabled: true
evaluation:
  every_steps: 10000
  episodes: 200
  agility: 2.0
checkpoint_every_steps: 50000
runners:
  envs_per_runner: 64
  rollout_fragment_length: 1
