# A tiny sweep that exercises every part of `sweep` and `report` in ~20 s on 2 cores (docs/sweeps.md):
# baseline at 2 levels of two kinds, the curriculum over one kind, reward, and a pair, 1 seed.
# Budgets are a few hundred agent-steps, so nothing is learnt: the numbers mean nothing.
name: smoke
algo: ppo
games: [simple_spread_v3]
seeds: [0]
budget: 300                 # agent-steps per run
threshold: 0.02             # mastered: success >= threshold (tiny: untrained policies)
eval_episodes: 50           # game episodes per evaluated level
grid_episodes: 20           # per cell of the (obs, action) grid
env_kwargs: {max_cycles: 10, N: 1, success_rule: any}
hyperparams:
  n_envs: 2
  policy_kwargs: "dict(net_arch=[8])"
  n_steps: 16
  batch_size: 32
  n_epochs: 1
methods:
  baseline:
    levels:
      obs: [0.0, 0.2]
      reward: [0.0, 5.0]
  curriculum:
    budget: 400
    kinds: [obs, reward, [obs, action]]
    steps: {obs: 0.1, action: 0.5, reward: 1.0}
    limits: {obs: 0.2, action: 0.5, reward: 2.0}
    skip_ahead: true
    eval_freq: 100          # agent-steps between curriculum evaluations
    n_eval_episodes: 50
    probe_episodes: 50
    deterministic: false    # stochastic curriculum evaluations: untrained policies do succeed
    patience: 2             # evaluations without mastery before a kind saturates
    eval_levels: {obs: [0.0, 0.2], action: [0.0, 0.5]}
