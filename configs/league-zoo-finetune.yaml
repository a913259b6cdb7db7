# One defender phase that fine-tunes a shipped defender against APF and the whole zoo, the lure
# included, under PFSP: how pretrained:arboids-lure was made (docs/robustness.md, "How
# pretrained:arboids-lure was made"), with training.seed 2:
#     arboids league start configs/league-zoo-finetune.yaml
#     arboids league exploit defender-p0-100000 --league zoo-finetune --steps 80000 --seeds 2
# - The start is pretrained:arboids-league with its critics; the defender learns as in
#   configs/league-day.yaml (actor 3e-5, snapshots averaged over about 100k env steps), whose
#   header says why.
# - The league has no attacker phase. Its attacker settings are those of `league exploit`'s
#   probes, so that a probe of this league is a fresh learner's (attacker_sac, range weight 0.02).
name: zoo-finetune
root: ../leagues   # relative paths in a config are relative to its folder
env: {n_defenders: 3, agility: 2.0, formation_reward: false, attacker_range_weight: 0.02}
phases:
  - {side: defender, env_steps: 100000, snapshot_every: 20000}
sampling: {mode: pfsp, weighting: hard, k: 2.0, window: 100}
zoo:
  - {kind: rush}
  - {kind: weave}
  - {kind: evade}
  - {kind: orbit}
  - {kind: feint}
  - {kind: repulse}
  - {kind: juke}
  - {kind: lure}
gauntlet:   # configs/league-day.yaml's
  - {name: g-feint-near, kind: feint, params: {offset: 12.0, commit: 40.0, side: 1.0}}
  - {name: g-feint-wide, kind: feint, params: {offset: 40.0, commit: 40.0, side: -1.0}}
  - {name: g-orbit-wide, kind: orbit, params: {radius: 35.0, direction: 1.0, cone: 0.3}}
  - {name: g-orbit-tight, kind: orbit, params: {radius: 14.0, direction: -1.0, cone: 1.5}}
  - {name: g-weave-long, kind: weave, params: {amplitude: 1.4, wavelength: 40.0, phase: 0.0}}
  - {name: g-rush-slow, kind: rush, params: {throttle: 0.5, aim_off: 0.35}}
  - {name: g-juke-early, kind: juke, params: {trigger: 13.0, angle: 1.0}}
  - {name: g-repulse-strong, kind: repulse, params: {attraction: 0.04, gain: 8000.0, reach: 15.0}}
evaluation: {episodes_per_cell: 100, seed: 0, batch: 1024, snapshot_episodes: 200}
training:
  model: {hidden: 128, a_drl: residual, critic_action: executed, theta_detached: true,
          theta_init: 0.5, theta_min: 0.2, critic_layer_norm: true}
  sac: {actor_lr: 3.0e-5, critic_lr: 3.0e-4, alpha_lr: 3.0e-4, theta_lr: 3.0e-5,
        batch_size: 256, buffer_size: 500000, warmup_steps: 5000, warmup_actions: policy,
        updates_per_step: 0.25, initial_alpha: 0.01, eval_polyak: 0.99}
  curriculum: {enabled: false}
  seed: 2
  runners: {envs_per_runner: 50, rollout_fragment_length: 1, compile: true}
attacker_sac: {actor_lr: 3.0e-4, initial_alpha: 1.0, warmup_actions: uniform, eval_polyak: 0.0}
init:
  defender: pretrained:arboids-league
