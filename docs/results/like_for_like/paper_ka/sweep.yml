# The paper's comparison on keep-away, like for like (issue 22's protocol, docs/results.md):
# the fixed-level baseline and domain randomisation raised until failure on the curriculum's
# own step grid, the lookahead curriculum over each kind, each pair and all three at once,
# every method returning its final model (`selection: final`). Noise acts on the
# good agent only (the zoo entry's `agents: default`), as in the paper.
# - every run of a seed continues from one shared noise-free model of that seed (`pretrain`,
#   1M agent-steps: keep-away is mastered at 250k, docs/learning.md), each with 1M more per
#   kind (a curriculum over n kinds at once: n times 1M);
# - the ladders start at 0 and stop two levels after the last level some seed holds under
#   either success rule (`skip_after_failed_levels: 2`); `stop` is only a cap. The first caps
#   (obs 0.5, action 1.5) held under the held rule (obs and action fail there from 0.1 and
#   0.4) but not under the any-step rule: at obs 0.5 the baselines still succeed in 0.99 of
#   episodes, at action 1.2 in 0.98 (rows of 2026-12-17). So on 2026-12-18 they were raised
#   to obs 2.0 and action 2.5, above where the any-step rule fails (a baseline trained at obs
#   0.5: 0.85 at 1.0, 0.54 at 1.5; at action 1.2: 0.86 at 1.5, 0.55 at 2.0), and the
#   curricula's grids, which follow the ladders' levels, were extended with their final
#   models (`sweep` evaluates the added cells, docs/sweeps.md). Reward's cap 20 is above the
#   highest reward level any curriculum reached there (19), and it stays although a baseline
#   still holds at 20: a baseline's success does not fall with the reward level (pooled held
#   0.67-0.94 at 1-20, any-step >= 0.97), so a longer ladder only adds draws to the best of
#   them (docs/results.md compares one model with one at the curriculum's declared level);
# - the ladders run on seeds 0-2, the curricula on 0-4: under the any-step rule keep-away's
#   good agent reaches its goal at some step up to every cap, so the ladders run to their caps
#   (~91 levels x 5 seeds x ~190 s on the 2 cores: ~12 h before the curricula, measured on the
#   first 37 runs); the issue's rule is to cut seeds, not levels;
# - a from-scratch baseline at obs 0.1 keeps the paper's own protocol visible;
# - every curriculum also runs deciding by the paper's any-step rule (`success_rule: [held,
#   any]`, ids `...-any-seedS`), added on 2026-12-18 after seeing that the held-rule curricula
#   train at obs 0.05 while the any-step columns compare them with baselines trained up to
#   0.75 and beyond: the like-for-like run for those columns.
name: paper_ka
algo: ppo
games: [simple_push_v3]
seeds: [0, 1, 2, 3, 4]
pretrain:
  budget: 1000000
budget: 1000000
threshold: 0.9
eval_episodes: 1000
grid_episodes: 200
selection: final
skip_after_failed_levels: 2
methods:
  baseline:
    seeds: [0, 1, 2]
    levels:
      obs: {step: 0.05, stop: 2.0}
      action: {step: 0.1, stop: 2.5}
      reward: {step: 1, stop: 20}
  baseline_scratch:
    budget: 2000000
    levels:
      obs: [0.1]
  curriculum:
    kinds: [obs, action, reward, [reward, obs], [reward, action], [obs, action], [obs, action, reward]]
    budget_per_kind: 1000000
    steps: {obs: 0.05, action: 0.1, reward: 1.0}
    limits: {obs: 3.0, action: 4.0, reward: 60.0}
    skip_ahead: true
    success_rule: [held, any]  # one curriculum deciding by each rule (held: the sweep's own)
    eval_freq: 50000
    n_eval_episodes: 100
    confirm_episodes: 500
    confirm_z: 1.96         # the 95% Wilson lower bound of the confirmation above the threshold
    probe_episodes: 100
    level_budget: 250000
    # evaluated at every level of the baseline's ladders (a pair with obs and action: their grid)
  randomisation:            # each top L of the ladder: levels drawn from [0, L]
    seeds: [0, 1, 2]
    levels:
      obs: {start: 0.05, step: 0.05, stop: 2.0}
      action: {start: 0.1, step: 0.1, stop: 2.5}
      reward: {start: 1, step: 1, stop: 20}
