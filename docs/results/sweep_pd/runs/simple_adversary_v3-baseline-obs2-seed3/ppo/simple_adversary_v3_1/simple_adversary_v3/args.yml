sweep_run:
  run_id: simple_adversary_v3-baseline-obs2-seed3
  game: simple_adversary_v3
  method: baseline
  kinds: [obs]
  seed: 3
  budget: 1500000
  levels: {obs: 2.0}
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
  init_run: simple_adversary_v3-pretrain-seed3
seed: 3
