sweep_run:
  run_id: simple_spread_v3-curriculum-reward-seed2
  game: simple_spread_v3
  method: curriculum
  kinds: [reward]
  seed: 2
  budget: 800000
  levels: {}
  skip_ahead: null
  algo: ppo
  conf_file: null
  hyperparams: {batch_size: 512}
  env_kwargs: {N: 2, max_cycles: 50}
  curriculum:
    eval_freq: 50000
    n_eval_episodes: 100
    probe_episodes: 100
    level_budget: 200000
    stage0_budget: 800000
    kinds:
      reward: {step: 1.0}
  eval_levels: {}
  eval_episodes: 500
  grid_episodes: 500
  threshold: 0.9
seed: 2
