sweep_run:
  run_id: simple_spread_v3-curriculum-obs-skip-seed2
  game: simple_spread_v3
  method: curriculum
  kinds: [obs]
  seed: 2
  budget: 800000
  levels: {}
  skip_ahead: true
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
      obs: {step: 0.05}
  eval_levels:
    obs: [0.0, 0.1]
  eval_episodes: 500
  grid_episodes: 500
  threshold: 0.9
seed: 2
