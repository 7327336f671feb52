sweep_run:
  run_id: simple_spread_v3-randomisation-reward0-5-seed0
  game: simple_spread_v3
  method: randomisation
  kinds: [reward]
  seed: 0
  budget: 3000000
  levels:
    reward: [0.0, 5.0]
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
  init_run: simple_spread_v3-pretrain-seed0
  selection: final
seed: 0
