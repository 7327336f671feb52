# The paper's comparison on cooperative navigation at the paper's scale (3 agents, 3
# landmarks, 100-step episodes, held success: zoo_configs/ppo.yml), like for like (issue 22's
# protocol, docs/results.md): the fixed-level baseline and domain randomisation raised until
# failure on the curriculum's own step grid, the lookahead curriculum over each kind, each pair
# and all three at once, every method returning its final model (`selection: final`).
# - every run of a seed continues from one shared noise-free model of that seed (`pretrain`,
#   the entry's 10M agent-steps with the centralized critic, which masters the game on every
#   seed: docs/learning.md), each with 3M more per kind (n kinds at once: n times 3M);
# - the ladders start at 0 and stop two levels after the last level some seed holds under
#   either rule (`skip_after_failed_levels: 2`); `stop` is only a cap (the earlier sweep, with
#   15M local-critic models: held 0.36 at obs 0.3, 0.22 at action 0.75, 0.52 at reward 5);
# - the ladders run on seeds 0-2, the curricula on 0-4: on 5 seeds the ladders alone would
#   take ~8 h of the 2 cores (~21 levels x 2 methods x 5 seeds x ~220 s) before the curricula,
#   the shared models and the from-scratch baselines; the issue's rule is to cut seeds, not
#   levels;
# - a from-scratch baseline at obs 0.2 keeps the paper's own protocol visible (13M: the shared
#   model's 10M plus the others' 3M).
# - every curriculum also runs deciding by the paper's any-step rule (`success_rule: [held,
#   any]`, ids `...-any-seedS`), as on keep-away: a curriculum deciding by the held rule stops
#   where held fails, while the any-step columns compare it with baselines trained further.
name: paper_cn
algo: ppo
games: [simple_spread_v3]
seeds: [0, 1, 2, 3, 4]
pretrain:
  budget: 10000000          # the shared noise-free model of each seed (the entry's 10M)
budget: 3000000             # further agent-steps per run and kind
threshold: 0.9              # mastered: success above 0.9 (the paper's "> 90%")
eval_episodes: 1000         # final evaluations: game episodes per level (the paper's protocol)
grid_episodes: 200          # per cell of the (obs, action) grid
selection: final
skip_after_failed_levels: 2
methods:
  baseline:                 # one run per kind and level, the other kinds at 0
    seeds: [0, 1, 2]
    levels:
      obs: {step: 0.05, stop: 1.0}
      action: {step: 0.1, stop: 2.0}
      reward: {step: 1, stop: 20}
  baseline_scratch:
    budget: 13000000
    levels:
      obs: [0.2]
  curriculum:
    kinds: [obs, action, reward, [reward, obs], [reward, action], [obs, action], [obs, action, reward]]
    budget_per_kind: 3000000
    steps: {obs: 0.05, action: 0.1, reward: 1.0}   # the paper's steps
    limits: {obs: 2.0, action: 4.0, reward: 60.0}
    skip_ahead: true
    success_rule: [held, any]  # one curriculum deciding by each rule (held: the sweep's own)
    eval_freq: 100000       # agent-steps between curriculum evaluations
    n_eval_episodes: 100
    confirm_episodes: 500   # a level counts only when 500 more episodes agree:
    confirm_z: 1.96         # their success's 95% Wilson lower bound above the threshold
    probe_episodes: 100     # SkipAhead probes (the paper's code: 100 episodes)
    level_budget: 600000    # agent-steps at one level without mastery before the kind saturates
    stage0_budget: 3000000  # noise-free: keep training until it masters
    eval_levels:            # the final models on the ladders' levels up to where they end
      obs: {step: 0.05, stop: 0.6}
      action: {step: 0.1, stop: 1.2}
  randomisation:            # each top L of the ladder: levels drawn from [0, L]
    seeds: [0, 1, 2]
    levels:
      obs: {start: 0.05, step: 0.05, stop: 1.0}
      action: {start: 0.1, step: 0.1, stop: 2.0}
      reward: {start: 1, step: 1, stop: 20}
