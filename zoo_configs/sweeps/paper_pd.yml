# The paper's comparison on physical deception (SPEC.md section 5: bar plots only, the
# curriculum above the baseline for each kind): each kind of noise alone, 3 seeds.
# Noise acts on the good agents only (the zoo entry's `agents: default`).
# Time on the 2-core machine: docs/sweeps.md.
name: paper_pd
algo: ppo
games: [simple_adversary_v3]
seeds: [0, 1, 2]
budget: 3000000
threshold: 0.9
eval_episodes: 1000
methods:
  baseline:
    levels:
      obs: [0.0, 0.2, 0.4, 0.6, 0.8, 1.0, 1.5, 2.0]
      action: [0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0]
      reward: [0.0, 5.0, 10.0, 20.0, 30.0, 40.0]
  curriculum:
    budget: 10000000
    kinds: [obs, action, reward]
    steps: {obs: 0.05, action: 0.1, reward: 1.0}
    limits: {obs: 3.0, action: 4.0, reward: 60.0}
    skip_ahead: true
    eval_freq: 100000
    n_eval_episodes: 100
    probe_episodes: 100
    level_budget: 1000000
