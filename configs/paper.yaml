# The paper's protocol (SPEC sections 1 and 6): n = 3 defenders against APF, 1M env steps of SAC
# with batch 4096, lr 1e-4, gamma 0.99, tau 0.005, 50k random warm-up steps (release),
# evaluation every 5,000 steps, release network sizes (H = 512), the agility curriculum
# (mean 2.0 rising 0.25 every quarter, draws +-0.5) and the formation reward.
name: paper
seed: 0
defender: arboids
opponents: {apf: 1.0}   # the frozen attacker pool (an ensemble when it has several members)
total_steps: 1000000
env:
  n_defenders: 3
  protocol: paper
  boids_form: release
  formation_reward: true
model:
  hidden: 512
  log_std_min: -20.0
  log_std_max: 2.0
  theta_noise: 0.1
  theta_init: 0.1
sac:
  actor_lr: 1.0e-4
  critic_lr: 1.0e-4
  alpha_lr: 1.0e-4
  gamma: 0.99
  tau: 0.005
  batch_size: 4096
  buffer_size: 1000000
  warmup_steps: 50000
  updates_per_step: 1.0
  initial_alpha: 1.0
  target_entropy: -2.0
  bootstrap_truncation: true
curriculum:
  enabled: true
  start: 2.0
  increment: 0.25
  stages: 4
  half_width: 0.5
evaluation:
  every_steps: 5000
  episodes: 200
  agility: 2.0
  seed: 12345
checkpoint_every_steps: 50000
runners:
  envs_per_runner: 64
  rollout_fragment_length: 1
  torch_threads: 1
  device: auto   # the learner runs on a GPU when torch sees one
