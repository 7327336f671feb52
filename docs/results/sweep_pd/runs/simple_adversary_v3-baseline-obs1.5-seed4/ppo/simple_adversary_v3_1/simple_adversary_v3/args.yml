sweep_run:
  run_id: simple_adversary_v3-baseline-obs1.5-seed4
  game: simple_adversary_v3
  method: baseline
  kinds: [obs]
  seed: 4
  budget: 1500000
  levels: {obs: 1.5}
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
  init_run: simple_adversary_v3-pretrain-seed4
seed: 4
