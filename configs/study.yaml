# The 3-seed study of ARBoids, RP and SAC (docs/results.md, "ARBoids vs RP vs SAC"): exactly
# quick.yaml's method and settings, on a common budget of 250k env steps per run (no wall-clock
# limit) with an evaluation every 10k steps (200 fixed-seed episodes at L = 2.0). The a_DRL,
# critic_action and theta settings apply to ARBoids only; critic_layer_norm to every policy.
# The 2026-12-14 study ran the earlier theta recipe (theta from 0.9, held 100k steps, a direct
# a_DRL; CHANGELOG.md).
#   arboids study configs/study.yaml --seeds 3 --defenders arboids,rp,sac --concurrent 2
name: study
seed: 0
defender: arboids
opponents:
  apf: 1.0
total_steps: 250000
env:
  n_defenders: 3
  formation_reward: false
model:
  hidden: 128
  a_drl: residual
  critic_action: executed
  theta_detached: true
  theta_init: 0.5
  theta_min: 0.2
  critic_layer_norm: true
sac:
  actor_lr: 0.0003
  critic_lr: 0.0003
  alpha_lr: 0.0003
  theta_lr: 3.0e-05
  batch_size: 256
  buffer_size: 500000
  warmup_steps: 5000
  updates_per_step: 0.25
  eval_polyak: 0.95   # evaluate and snapshot a Polyak average of the weights (docs/results.md)
curriculum:
  enabled: true
evaluation:
  every_steps: 10000
  episodes: 200
  agility: 2.0
checkpoint_every_steps: 25000
runners:
  envs_per_runner: 64
  rollout_fragment_length: 1
  # Each trial reserves one CPU, so two trials share the 2-core box. Compiled (torch.compile,
  # the whole SAC step as one graph; docs/training.md). The eager studies of 2026-12-15 in
  # docs/results.md ran without it (compile: false); "Engine learning checks" there repeats
  # ARBoids with it, so that learning per env step is compared across the switch.
  compile: true
