# An exploit probe of the shipped zoo-trained defender (docs/robustness.md): one exploiter phase,
# a fresh attacker SAC trained against pretrained:arboids-zoo alone, snapshotted every 50k env
# steps and evaluated on the evaluation seeds against it (evaluations.csv, "frozen" rows).
#     arboids league start configs/league-probe-zoo.yaml
# The attacker's range penalty is 0.02, not the default 0.1: at 0.1 being captured ends a
# penalty that outweighs the capture, so a learned attacker is paid to be caught
# (docs/results.md, "Why learned attackers are weak"). Give another defender with init.defender.
name: probe-zoo
root: ../leagues   # relative paths in a config are relative to its folder
env: {n_defenders: 3, agility: 2.0, formation_reward: false, attacker_range_weight: 0.02}
phases:
  - {side: attacker, env_steps: 150000, learner: exploiter, snapshot_every: 50000}
evaluation: {episodes_per_cell: 200, seed: 0, batch: 256, snapshot_episodes: 200}
training:
  sac: {batch_size: 256, buffer_size: 300000, warmup_steps: 5000, updates_per_step: 0.25,
        actor_lr: 3.0e-4, critic_lr: 3.0e-4, alpha_lr: 3.0e-4, theta_lr: 3.0e-5}
  model: {hidden: 128, a_drl: residual, critic_action: executed, theta_detached: true,
          theta_init: 0.5, theta_min: 0.2, critic_layer_norm: true}
  curriculum: {enabled: false}
  # Compiled: 2x eager's env steps per second (docs/benchmarks.md), after the first compile.
  runners: {envs_per_runner: 50, rollout_fragment_length: 1, compile: true}
init:
  defender: pretrained:arboids-zoo
