sweep_run:
  run_id: simple_spread_v3-baseline-obs0.2-seed1
  game: simple_spread_v3
  method: baseline
  kinds: [obs]
  seed: 1
  budget: 3000000
  levels: {obs: 0.2}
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
  init_run: simple_spread_v3-pretrain-seed1
  selection: final
seed: 1
