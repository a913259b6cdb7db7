# quick.yaml's recipe trained against the attacker zoo as well as APF: a defender meant to hold
# attackers it never met, not only the one it trained against (docs/zoo.md, docs/robustness.md).
# Everything but the opponents and the step budget is quick.yaml's; its header says why.
name: zoo
seed: 0
defender: arboids
# The frozen attacker pool, an ensemble: APF and every zoo strategy, each zoo member's
# parameters drawn per episode over its default ranges (docs/zoo.md).
opponents: {apf: 0.3, rush: 0.1, weave: 0.1, evade: 0.1, orbit: 0.1, feint: 0.1, repulse: 0.1,
            juke: 0.1}
total_steps: 300000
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
