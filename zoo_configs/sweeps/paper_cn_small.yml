# The paper's cooperative-navigation comparison (its Table 1) cut to what the 2-core
# machine runs in under two hours: the reduced game of `make demo` (2 agents, 2 landmarks,
# 50-step episodes; PPO masters it noise-free in ~600k agent-steps, docs/learning.md), each
# kind of noise alone, 3 seeds, the same budget for baseline and curriculum,
# baseline levels around where it stopped mastering at 1.5M (docs/curriculum_results.md).
# What it measured, beside the paper: docs/results.md.
# The paper's own grid (3 agents, 100 steps, 8-9 levels per kind, pairs): paper_cn.yml (~23 h here).
name: paper_cn_small
algo: ppo
games:
  simple_spread_v3:
    env_kwargs: {N: 2, max_cycles: 50}
    hyperparams: {batch_size: 512}   # 16 sub-envs x 128 steps = 4 minibatches
seeds: [0, 1, 2]
budget: 800000              # agent-steps per run, baseline and curriculum alike
threshold: 0.9              # mastered: success >= 0.9 (the paper's threshold)
eval_episodes: 500          # game episodes per evaluated level
methods:
  baseline:                 # one run per kind and level, the other kinds at 0
    levels:
      obs: [0.0, 0.1, 0.15, 0.2]   # level 0 (no noise) is one run, shared by every kind's table
      action: [0.5, 0.6]
      reward: [20.0]
  curriculum:
    kinds: [obs, action, reward]
    steps: {obs: 0.05, action: 0.1, reward: 1.0}   # the paper's steps
    skip_ahead: true
    eval_freq: 50000        # agent-steps between curriculum evaluations
    n_eval_episodes: 100
    probe_episodes: 100
    stage0_budget: 800000   # the whole budget may go to mastering the noise-free level
    level_budget: 200000    # agent-steps at a raised level without mastery: the kind saturates
    # the levels the curriculum's model is evaluated at (obs 0.15, 0.2 and action 0.6 were
    # added to the baseline after these runs had finished)
    eval_levels: {obs: [0.0, 0.1], action: [0.5]}
