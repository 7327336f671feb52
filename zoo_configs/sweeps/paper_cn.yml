# The paper's comparison on cooperative navigation at the paper's own scale: 3 agents,
# 3 landmarks, 100-step episodes, held success (zoo_configs/ppo.yml), 5 seeds. Three methods
# side by side with the same further budget: the fixed-level baseline, the lookahead
# curriculum (SkipAhead on, masteries confirmed) and domain randomisation (levels drawn from
# [0, L] per copy and episode). Sized to ~6 h on the 2-core machine (docs/sweeps.md):
# - every run of a seed continues from one shared noise-free model of that seed (`pretrain`,
#   the entry's 15M agent-steps, which masters the game: docs/learning.md), each with 3M more;
# - a from-scratch baseline at obs 0.2 keeps the paper's own protocol visible (18M in all);
# - baseline levels come from a pilot (the noise-free model evaluated under fixed noise:
#   held success 0.98 at obs 0.1, 0.81 at 0.2, 0.30 at 0.3; 0.95 at action 0.5, 0.00 at 1.0),
#   not the paper's full lists; the pairs are run by the curriculum only.
name: paper_cn
algo: ppo
games: [simple_spread_v3]
seeds: [0, 1, 2, 3, 4]
pretrain:
  budget: 10000000          # the shared noise-free model of each seed (the entry's 10M)
budget: 3000000             # further agent-steps per run, every method alike
threshold: 0.9              # mastered: success above 0.9 (the paper's "> 90%")
eval_episodes: 1000         # final evaluations: game episodes per level (the paper's protocol)
grid_episodes: 200          # per cell of the (obs, action) grid
methods:
  baseline:                 # one run per kind and level, the other kinds at 0
    levels:
      obs: [0.0, 0.1, 0.2, 0.3, 0.4]
      action: [0.5, 0.75, 1.0, 1.25]
      reward: [5.0, 10.0, 20.0]
  baseline_scratch:
    budget: 13000000        # from scratch: the shared model's 10M plus the 3M of the others
    levels:
      obs: [0.2]
  curriculum:
    kinds: [obs, action, reward, [reward, obs], [reward, action], [obs, action]]
    steps: {obs: 0.05, action: 0.1, reward: 1.0}   # the paper's steps
    limits: {obs: 2.0, action: 4.0, reward: 60.0}
    skip_ahead: true
    eval_freq: 100000       # agent-steps between curriculum evaluations
    n_eval_episodes: 100
    confirm_episodes: 500   # a level counts only when 500 more episodes agree:
    confirm_z: 1.96         # their success's 95% Wilson lower bound above the threshold
    probe_episodes: 100     # SkipAhead probes (the paper's code: 100 episodes)
    level_budget: 600000    # agent-steps at one level without mastery before the kind saturates
    stage0_budget: 3000000  # noise-free: keep training until it masters (a shared model below
                            # 0.9, as seed 1's, first has to learn the game to the threshold)
    # evaluated at the baseline's levels (and their (obs, action) grid) for the tables
  randomisation:
    levels: {obs: [0.3], action: [1.0], reward: [20.0]}
