# The settings of zoo_configs/ppo.yml before the batched engine: 8 game copies, small updates,
# on the pettingzoo backend (mpe2 itself through SuperSuit). Kept so the earlier numbers of
# docs/learning.md stay reproducible:
#     sb3-robust-cl train --env simple_spread_v3 -conf zoo_configs/ppo_pettingzoo.yml
# n_envs counts game copies: each copy adds one sub-env per agent, so n_timesteps counts
# agent-steps, as SB3 does.

simple_spread_v3:  # cooperative navigation
  n_envs: 8
  n_timesteps: !!float 3e6
  policy: MlpPolicy
  policy_kwargs: "dict(net_arch=[128, 128])"
  n_steps: 128
  batch_size: 768
  n_epochs: 10
  learning_rate: !!float 7e-4
  gamma: 0.95
  gae_lambda: 0.95
  ent_coef: 0.0
  normalize: false
  env_kwargs:
    backend: pettingzoo
    max_cycles: 100
    agent_ids: true
    success_rule: held
  noise:
    obs: 0.0
    action: 0.0
    reward: 0.0
    truncate: 2.0
    agents: default
  curriculum:
    kinds:
      obs: {step: 0.05, limit: 2.0}
      action: {step: 0.1, limit: 4.0}
      reward: {step: 1.0, limit: 60.0}
    threshold: 0.9
    skip_ahead: false
    eval_freq: 100000
    n_eval_episodes: 100
    probe_episodes: 100
    patience: 10

simple_push_v3:  # keep-away
  n_envs: 8
  n_timesteps: !!float 3e6
  policy: MlpPolicy
  policy_kwargs: "dict(net_arch=[128, 128])"
  n_steps: 128
  batch_size: 512
  n_epochs: 10
  learning_rate: !!float 7e-4
  gamma: 0.95
  ent_coef: 0.0
  env_kwargs:
    backend: pettingzoo
    max_cycles: 100
    success_rule: held
  noise: {obs: 0.0, action: 0.0, reward: 0.0, truncate: 2.0, agents: default}
  curriculum:
    kinds:
      obs: {step: 0.05, limit: 3.0}
      action: {step: 0.1, limit: 4.0}
      reward: {step: 1.0, limit: 60.0}
    threshold: 0.9
    eval_freq: 100000
    n_eval_episodes: 100
    patience: 10

simple_adversary_v3:  # physical deception
  n_envs: 8
  n_timesteps: !!float 3e6
  policy: MlpPolicy
  policy_kwargs: "dict(net_arch=[128, 128])"
  n_steps: 128
  batch_size: 768
  n_epochs: 10
  learning_rate: !!float 7e-4
  gamma: 0.95
  ent_coef: 0.0
  env_kwargs:
    backend: pettingzoo
    max_cycles: 100
    agent_ids: true
    success_rule: held
  noise: {obs: 0.0, action: 0.0, reward: 0.0, truncate: 2.0, agents: default}
  curriculum:
    kinds:
      obs: {step: 0.05, limit: 3.0}
      action: {step: 0.1, limit: 4.0}
      reward: {step: 1.0, limit: 60.0}
    threshold: 0.9
    eval_freq: 100000
    n_eval_episodes: 100
    patience: 10
