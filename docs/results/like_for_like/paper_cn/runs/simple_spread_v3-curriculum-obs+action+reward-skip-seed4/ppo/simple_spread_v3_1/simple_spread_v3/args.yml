sweep_run:
  run_id: simple_spread_v3-curriculum-obs+action+reward-skip-seed4
  game: simple_spread_v3
  method: curriculum
  kinds: [obs, action, reward]
  seed: 4
  budget: 9000000
  levels: {}
  skip_ahead: true
  algo: ppo
  conf_file: null
  hyperparams: {}
  env_kwargs: {}
  curriculum:
    eval_freq: 100000
    n_eval_episodes: 100
    probe_episodes: 100
    confirm_episodes: 500
    confirm_z: 1.96
    train_on: true
    level_budget: 600000
    stage0_budget: 3000000
    kinds:
      obs: {step: 0.05, limit: 2.0}
      action: {step: 0.1, limit: 4.0}
      reward: {step: 1.0, limit: 60.0}
  eval_levels:
    obs: [0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5, 0.55, 0.6]
    action: [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.1, 1.2]
  eval_episodes: 1000
  grid_episodes: 200
  threshold: 0.9
  init_run: simple_spread_v3-pretrain-seed4
  selection: final
seed: 4
