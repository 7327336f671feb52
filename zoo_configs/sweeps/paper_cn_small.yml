# The paper's cooperative-navigation comparison (SPEC.md section 5) cut to what the 2-core
# machine runs in about two hours: the reduced game of `make demo` (2 agents, 2 landmarks,
# 50-step episodes; PPO masters it noise-free in ~600k agent-steps, docs/learning.md), each
# kind of noise alone, 3 seeds, levels around where the fixed baseline stops mastering
# (docs/curriculum_results.md). Results and the comparison with the paper: docs/results.md.
# The paper's own grid (3 agents, 100 steps, 9 levels per kind, pairs): paper_cn.yml (~13.5 h).
name: paper_cn_small
algo: ppo
games:
  simple_spread_v3:
    env_kwargs: {N: 2, max_cycles: 50}
    hyperparams: {batch_size: 512}   # 16 sub-envs x 128 steps = 4 minibatches
seeds: [0, 1, 2]
threshold: 0.9              # mastered: success >= 0.9 (the paper's threshold)
eval_episodes: 500          # game episodes per evaluated level
methods:
  baseline:                 # one run per kind and level, the other kinds at 0
    budget: 600000          # agent-steps per baseline run
    levels:
      obs: [0.0, 0.1, 0.2]  # level 0 (no noise) is one run, shared by every kind's table
      action: [0.25, 0.5]
      reward: [10.0, 40.0]
  curriculum:
    budget: 1200000         # agent-steps per curriculum run, all levels together
    kinds: [obs, action, reward]
    steps: {obs: 0.05, action: 0.1, reward: 1.0}   # the paper's steps
    skip_ahead: true
    eval_freq: 50000        # agent-steps between curriculum evaluations
    n_eval_episodes: 100
    probe_episodes: 100
    stage0_budget: 800000   # agent-steps to master the noise-free level before giving up
    level_budget: 250000    # agent-steps at a raised level without mastery: the kind saturates
