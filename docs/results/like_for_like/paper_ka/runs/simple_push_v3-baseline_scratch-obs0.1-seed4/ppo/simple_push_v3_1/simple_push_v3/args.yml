sweep_run:
  run_id: simple_push_v3-baseline_scratch-obs0.1-seed4
  game: simple_push_v3
  method: baseline_scratch
  kinds: [obs]
  seed: 4
  budget: 2000000
  levels: {obs: 0.1}
  skip_ahead: null
  algo: ppo
  conf_file: null
  hyperparams: {}
  env_kwargs: {}
  curriculum: null
  eval_levels: {}
  eval_episodes: 1000
  grid_episodes: 200
  threshold: 0.9
  init_run: null
  selection: final
seed: 4
