sweep_run:
  run_id: simple_spread_v3-baseline-obs0.2-seed2
  game: simple_spread_v3
  method: baseline
  kinds: [obs]
  seed: 2
  budget: 800000
  levels: {obs: 0.2}
  skip_ahead: null
  algo: ppo
  conf_file: null
  hyperparams: {batch_size: 512}
  env_kwargs: {N: 2, max_cycles: 50}
  curriculum: null
  eval_levels: {}
  eval_episodes: 500
  grid_episodes: 500
  threshold: 0.9
seed: 2
