sweep_run:
  run_id: simple_adversary_v3-baseline_scratch-obs1-seed3
  game: simple_adversary_v3
  method: baseline_scratch
  kinds: [obs]
  seed: 3
  budget: 3000000
  levels: {obs: 1.0}
  skip_ahead: null
  algo: ppo
  conf_file: null
  hyperparams: {}
  env_kwargs: {}
  curriculum: null
  eval_levels: {}
  eval_episodes: 1000
  grid_episodes: 1000
  threshold: 0.9
  init_run: null
seed: 3
