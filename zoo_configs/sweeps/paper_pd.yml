# The paper's comparison on physical deception, like for like (issue 22's protocol,
# docs/results.md): the fixed-level baseline and domain randomisation raised until failure on
# the curriculum's own step grid, the lookahead curriculum over each kind, each pair and all
# three at once, every method returning its final model (`selection: final`). Noise acts on
# the good agents only (the zoo entry's `agents: default`).
# - every run of a seed continues from one shared noise-free model of that seed (`pretrain`,
#   1.5M agent-steps), each with 1.5M more per kind (n kinds at once: n times 1.5M);
# - the ladders start at 0 and stop two levels after the last level some seed holds under
#   either rule (`skip_after_failed_levels: 2`); `stop` is only a cap (the earlier sweep, held
#   rule: obs 0.68 at 1.5 and 0.56 at 2.0, action 0.83 at 0.5 and 0.12 at 1.0, the curricula's
#   highest reward level 15). The caps were raised from obs 2.0 and action 1.5 to 3.0 and 2.0
#   on 2026-12-18, before deception's runs, because on keep-away the any-step rule still held
#   at its first caps, where held had long failed (docs/results.md);
# - the ladders run on seeds 0-2, the curricula on 0-4: on 5 seeds the ladders alone would
#   take up to ~12 h of the 2 cores (~100 levels to the caps x 2 methods x 5 seeds x ~90 s;
#   ~7 h at the first caps), over the ~8 h a
#   game's sweep may take with everything else; the issue's rule is to cut seeds, not levels;
# - a from-scratch baseline at obs 1.0 keeps the paper's own protocol visible.
# - every curriculum also runs deciding by the paper's any-step rule (`success_rule: [held,
#   any]`, ids `...-any-seedS`), as on keep-away: a curriculum deciding by the held rule stops
#   where held fails, while the any-step columns compare it with baselines trained further.
name: paper_pd
algo: ppo
games: [simple_adversary_v3]
seeds: [0, 1, 2, 3, 4]
pretrain:
  budget: 1500000
budget: 1500000
threshold: 0.9
eval_episodes: 1000
grid_episodes: 200
selection: final
skip_after_failed_levels: 2
methods:
  baseline:
    seeds: [0, 1, 2]
    levels:
      obs: {step: 0.05, stop: 3.0}
      action: {step: 0.1, stop: 2.0}
      reward: {step: 1, stop: 20}
  baseline_scratch:
    budget: 3000000
    levels:
      obs: [1.0]
  curriculum:
    kinds: [obs, action, reward, [reward, obs], [reward, action], [obs, action], [obs, action, reward]]
    budget_per_kind: 1500000
    steps: {obs: 0.05, action: 0.1, reward: 1.0}
    limits: {obs: 3.0, action: 4.0, reward: 60.0}
    skip_ahead: true
    success_rule: [held, any]  # one curriculum deciding by each rule (held: the sweep's own)
    eval_freq: 75000
    n_eval_episodes: 100
    confirm_episodes: 500
    confirm_z: 1.96         # the 95% Wilson lower bound of the confirmation above the threshold
    probe_episodes: 100
    level_budget: 375000
    eval_levels:            # a coarser grid than the ladders' for the curricula's final models
      obs: {step: 0.1, stop: 3.0}
      action: {step: 0.1, stop: 2.0}
  randomisation:            # each top L of the ladder: levels drawn from [0, L]
    seeds: [0, 1, 2]
    levels:
      obs: {start: 0.05, step: 0.05, stop: 3.0}
      action: {start: 0.1, step: 0.1, stop: 2.0}
      reward: {start: 1, step: 1, stop: 20}
