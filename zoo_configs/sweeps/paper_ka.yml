# The paper's comparison on keep-away (SPEC.md section 5): baseline against the lookahead
# curriculum for each kind of noise alone (the paper reports no pairs for keep-away), 3 seeds.
# Noise acts on the good agent only (the zoo entry's `agents: default`), as in the paper.
# Time on the 2-core machine: docs/sweeps.md.
name: paper_ka
algo: ppo
games: [simple_push_v3]
seeds: [0, 1, 2]
budget: 3000000
threshold: 0.9
eval_episodes: 1000
methods:
  baseline:
    levels:
      obs: [0.0, 0.3, 0.6, 0.9, 1.2, 1.5, 2.0, 2.5]
      action: [0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.1, 3.5]
      reward: [0.0, 10.0, 20.0, 30.0, 40.0, 43.0, 50.0]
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
