# The paper's comparison on cooperative navigation (SPEC.md section 5): the fixed-level
# baseline against the lookahead curriculum, each kind of noise alone and the three pairs,
# 3 seeds. Game, PPO hyperparameters and success rule come from zoo_configs/ppo.yml
# (simple_spread_v3: 100-step episodes, held success). Time on the 2-core machine: docs/sweeps.md.
name: paper_cn
algo: ppo
games: [simple_spread_v3]
seeds: [0, 1, 2]
budget: 3000000             # agent-steps per baseline run (the zoo entry's n_timesteps)
threshold: 0.9              # mastered: success >= 0.9 (the paper's threshold)
eval_episodes: 1000         # game episodes per evaluated level (the paper's protocol)
grid_episodes: 200          # per cell of the (obs, action) grid (9 x 8 cells)
methods:
  baseline:                 # one run per kind and level, the other kinds at 0
    levels:
      obs: [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.7, 0.9, 1.1]
      action: [0.0, 0.5, 1.0, 1.5, 2.0, 2.2, 2.5, 3.0]
      reward: [0.0, 5.0, 9.0, 15.0, 20.0, 30.0, 40.0, 47.0]
  curriculum:
    budget: 10000000        # agent-steps per curriculum run, all levels together
    kinds: [obs, action, reward, [reward, obs], [reward, action], [obs, action]]
    steps: {obs: 0.05, action: 0.1, reward: 1.0}   # the paper's steps
    limits: {obs: 2.0, action: 4.0, reward: 60.0}
    skip_ahead: true
    eval_freq: 100000       # agent-steps between curriculum evaluations
    n_eval_episodes: 100
    probe_episodes: 100     # SkipAhead probes (the paper's code: 100 episodes)
    level_budget: 1000000   # agent-steps at one level without mastery before the kind saturates
    # evaluated at the baseline's levels (and their (obs, action) grid) for the tables
