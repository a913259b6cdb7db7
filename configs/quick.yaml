# Sized for the 2-core CPU dev box (measurements: docs/benchmarks.md, docs/results.md): the
# paper's protocol with a smaller network and batch, learning rates 3e-4, a shorter warm-up,
# one update per 4 env steps, 64 episodes advanced at once by the batched env runner, and a
# 60-minute wall-clock bound.
# - a_DRL is residual: a_Boids plus the Gaussian's sample, clipped. An untrained ARBoids then
#   plays Boids at any theta (0.52 against Boids' 0.545 at step 0, 3 seeds), so it starts at
#   its prior, as the paper's does. The paper's direct a_DRL starts as noise, and a clone of it
#   onto a_Boids falls off the prior once SAC moves it.
# - The critics score the executed thrust (critic_action: executed), so theta's gradient is
#   dQ/da * (a_DRL - a_Boids): theta rises as the residual gets better than Boids. Scoring the
#   stored (sample, theta) instead, theta wandered down to its floor.
# - theta starts at 0.5, has a floor of 0.2 and learns with its own, slower optimizer (3e-5),
#   its gradient training the adapter only. Without a floor, theta = 0 absorbs: a_DRL then no
#   longer changes what is executed. The floor costs nothing, since a_DRL = a_Boids is still
#   possible.
# - The critics normalise their two FC(H) layers (critic_layer_norm, not the paper's). Over 3
#   seeds (docs/results.md, "Critics' LayerNorm") this turned the recipe's mid-run collapse
#   into a steady climb: lowest evaluation 0.49 against 0.28 (Boids: 0.545), largest jump
#   over the last third 0.055 against 0.125, first 0.8 at 130k env steps against 190k, peak
#   0.96, area under the curve 0.70 against 0.61.
# - Evaluation, best/ and checkpoints' snapshots use a Polyak average of the weights over
#   about 20k env steps (eval_polyak), while training acts with the latest ones; it is the
#   average that stays steady (the latest weights still dip, to 0.16-0.34).
# - The recipe, of four measured over 3 seeds: a residual a_DRL, critics on the executed
#   thrust, theta from 0.5 with a floor of 0.2 (the bullets above). With the same critics and
#   3 seeds each, ARBoids leads RP and SAC on the area under the curve (0.70 / 0.64 / 0.32, no
#   overlap between the seeds' ranges) and reaches 0.8 first (130k env steps against 186k for
#   RP); SAC peaks as high but collapses mid-run.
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
  a_drl: residual
  critic_action: executed
  theta_detached: true
  theta_init: 0.5
  theta_min: 0.2
  critic_layer_norm: true   # steadier learning (see the header)
sac:
  actor_lr: 3.0e-4
  critic_lr: 3.0e-4
  alpha_lr: 3.0e-4
  theta_lr: 3.0e-5
  batch_size: 256
  buffer_size: 500000
  warmup_steps: 5000
  updates_per_step: 0.25
  eval_polyak: 0.95   # evaluate and snapshot a Polyak average of the weights (see the header)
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
  # The whole SAC step compiled (torch.compile) into one graph: 4.0x the old path end to end
  # on the last host measured (docs/benchmarks.md); the first compile on a machine takes a few
  # minutes. Learning per env step across the switch: docs/results.md.
  compile: true
