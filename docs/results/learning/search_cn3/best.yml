# best of 4 finished trials of study 'cn3': trial 1, success 0.220, true return -39.36 after 1,500,000 agent-steps
simple_spread_v3:
  n_envs: 64
  policy: MlpPolicy
  policy_kwargs: dict(net_arch=[128, 128])
  n_steps: 64
  batch_size: 3072
  n_epochs: 10
  learning_rate: 0.000737
  gamma: 0.95
  gae_lambda: 0.95
  ent_coef: 0.00346
  normalize: false
  env_kwargs:
    max_cycles: 100
    agent_ids: true
    success_rule: held
  noise:
    obs: 0.0
    action: 0.0
    reward: 0.0
    truncate: 2.0
    agents: default
  clip_range: 0.1
